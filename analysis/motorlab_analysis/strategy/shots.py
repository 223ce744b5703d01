"""The shots of a set of session logs, with what the shooter model says about each.

For every trial of every log (``platform run``'s ``/trial`` prepare event:
the target's parameters and the simulated rig's settings) this reads the
motion-phase shots from ``/hits`` (a hit names the plate it struck, a miss
the plate nearest to it) and reconstructs what the shooter model
(plugins/sensors/simrig/shooter.py, the model `platform strategy` simulates)
would have seen and aimed at: the star's motion from the trial's departures
(the logged ``departure_s`` of each hit, the target's own rule) on the batch
integrator, sampled as the strategy engagement samples it; the decision and
the swing it commits to; the last look ``correction_s`` before
the shot (or the decision, if the swing was shorter); the lead point
extrapolated from two looks 50 ms apart, seen ``display_lag_s`` late; the
swing amplitude from where the previous shot left the gun. These are the
inputs of :mod:`.fit`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motorlab.errors import BadInput

from .engagement import VELOCITY_BASELINE_S, _fitts, _integrate, _Samples
from .scenario import DEFAULT_PROJECTOR, Scenario, plate_px, scenario

PLATE_IDS = tuple(f"plate{i}" for i in range(1, 6))


@dataclass
class TrialShots:
    log: str
    trial_index: int
    key: str
    sc: Scenario
    t: np.ndarray  # (k,) shot times, s from motion start (the hit's t_trial)
    xy: np.ndarray  # (k, 2) where each shot landed, projector px
    plate: np.ndarray  # (k,) plate index 0..4 the shot was at (struck, or nearest for a miss); -1: none
    hit: np.ndarray  # (k,) bool
    departures: np.ndarray  # (5,) departure times (inf: never left)
    # Trial time the shooter first saw the plates when that was before motion: the activator's hit, after
    # which the rig shows the held star (its plates can be shot in the activator delay). None: at motion
    # start, display_lag_s late.
    t_visible: float | None = None


@dataclass
class ShotModel:
    """Per shot, what the model had: swing amplitude, lead point, the plate's centre at the shot."""

    trial: TrialShots
    amp: np.ndarray  # (k,) px, from the previous aim to the lead point
    lead: np.ndarray  # (k, 2) px, the noiseless aim point
    centre: np.ndarray  # (k, 2) px, the plate's centre when the shot broke


def _projector(meta: dict[str, str] | None) -> tuple[int, int]:
    try:
        w, h = json.loads((meta or {}).get("projector_size", "null")) or DEFAULT_PROJECTOR
        return int(w), int(h)
    except (TypeError, ValueError):
        return DEFAULT_PROJECTOR


def _rig_settings(params: dict) -> dict:
    rigs = [s for s in params.get("sensors") or [] if s.get("name") == "simulated_rig"]
    return dict(rigs[0].get("settings") or {}) if rigs else {}


def read_log(path: str | Path) -> list[TrialShots]:
    """The trials of one session log that have motion shots; BadInput for a file that is not a session log."""
    from motorlab.logging.reader import salvage

    path = str(path)
    try:
        s = salvage(path)
    except (OSError, ValueError) as exc:
        raise BadInput(f"{path}: not a readable session log ({exc}); give .mcap files written by `platform run`") from None
    prepares, shots, events = {}, {}, {}
    for topic, _, d in s.decoded():
        if topic == "/trial" and d.get("event") == "prepare":
            prepares[d["trial_index"]] = d
        elif topic == "/trial" and d.get("event") in ("activator_hit", "motion_start"):
            events.setdefault(d["trial_index"], {})[d["event"]] = int(d["t_ns"])
        elif topic == "/hits" and d.get("phase") in ("delay", "motion") and d.get("trial_index") in prepares:
            shots.setdefault(d["trial_index"], []).append(d)  # shots in the activator delay are shots too
    if not prepares:
        raise BadInput(f"{path}: no trial in it (no /trial prepare event); give session logs written by `platform run`")
    size = _projector(s.metadata_dict("session"))
    out = []
    for idx, msgs in sorted(shots.items()):
        p = prepares[idx]["params"]
        if p.get("target") != "deathstar":
            raise BadInput(f"{path}: trial {idx} ran target {p.get('target')!r}; shooter fits read deathstar sessions")
        sc = scenario(p.get("target_params") or {}, _rig_settings(p), float(p.get("timeout_s", 8.0)), size)
        tr = _trial(path, idx, prepares[idx].get("trial_key", ""), sc, msgs)
        ev = events.get(idx, {})
        if {"activator_hit", "motion_start"} <= set(ev):
            tr.t_visible = (ev["activator_hit"] - ev["motion_start"]) / 1e9
        out.append(tr)
    return out


def _trial(path: str, idx: int, key: str, sc: Scenario, msgs: list[dict]) -> TrialShots:
    dep = np.full(5, np.inf)
    if sc.plate4_at_zero:
        dep[3] = 0.0
    plate, hit = [], []
    for m in msgs:
        struck = m.get("target_id")
        name = struck if struck in PLATE_IDS else m.get("nearest_id")
        plate.append(PLATE_IDS.index(name) if name in PLATE_IDS else -1)
        hit.append(struck in PLATE_IDS)
        if struck in PLATE_IDS and m.get("departure_s") is not None:
            dep[PLATE_IDS.index(struck)] = min(dep[PLATE_IDS.index(struck)], float(m["departure_s"]))
        elif struck in PLATE_IDS:  # an older log without departure_s: the target's rule from the hit time
            dep[PLATE_IDS.index(struck)] = min(dep[PLATE_IDS.index(struck)], float(m["t_trial"]) + sc.delay_s)
    return TrialShots(path, idx, key, sc, np.array([float(m["t_trial"]) for m in msgs]),
                      np.array([[float(m["x"]), float(m["y"])] for m in msgs]), np.array(plate, int), np.array(hit, bool), dep)


def read_logs(paths: list[str | Path]) -> list[TrialShots]:
    """The trials of every log (a folder stands for the .mcap files under it)."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            found = sorted(p.rglob("*.mcap"))
            if not found:
                raise BadInput(f"{p}: a folder with no .mcap session log under it")
            files += found
        elif p.suffix in (".yaml", ".yml"):
            raise BadInput(f"--shooter-logs {p}: a protocol, not a session log; give PROTOCOL.yaml before --shooter-logs "
                           "(which takes every file after it)")
        elif not p.is_file():
            raise BadInput(f"{p}: no such session log; give .mcap files written by `platform run` (or folders of them)")
        else:
            files.append(p)
    return [t for f in files for t in read_log(f)]


def _group_key(tr: TrialShots) -> str:
    return json.dumps([tr.sc.target_params, tr.sc.rig_settings, tr.sc.timeout_s, tr.sc.origin_px], sort_keys=True, default=str)


class _Looks:
    """Plate centres (px) as the star was at per-shot times, for the shots of trials that share a scenario:
    one batch integration of all their trials on the step grid (engagement's own sampling)."""

    def __init__(self, trials: list[TrialShots]):
        sc = self.sc = trials[0].sc
        n = len(trials)
        until = np.array([max(float(tr.t.max()), 0.0) + 0.1 for tr in trials])
        seg = _integrate(sc, np.zeros(n), np.tile(np.asarray(sc.x0, float), (n, 1)), np.stack([tr.departures for tr in trials]), until)
        row = np.concatenate([np.full(len(tr.t), i) for i, tr in enumerate(trials)])
        self.samples = _Samples(np.zeros(row.size), seg.dt, seg.x[row])
        self.plate = np.concatenate([np.where(tr.plate >= 0, tr.plate, 0) for tr in trials])
        # Where the held star was on the screen before motion, its pose at 0 is the earlier look.
        self.held = np.concatenate([np.full(len(tr.t), tr.t_visible is not None) for tr in trials])

    def centre(self, t: np.ndarray) -> np.ndarray:
        x = self.samples.at(np.maximum(t, 0.0))
        px, py = plate_px(self.sc, x[:, 0], x[:, 2])
        rows = np.arange(len(t))
        return np.stack([px[rows, self.plate], py[rows, self.plate]], 1)

    def seen(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the shooter sees the plate at t (``display_lag_s`` late) and its velocity from the look 50 ms before."""
        seen = t - self.sc.display_lag_s
        now, before = self.centre(seen), self.centre(seen - VELOCITY_BASELINE_S)
        known = self.held | (seen - VELOCITY_BASELINE_S >= 0.0)
        v = np.where(known[:, None], (now - before) / VELOCITY_BASELINE_S, 0.0)
        return now, v


def _model_group(trials: list[TrialShots]) -> list[ShotModel]:
    """The shooter's rules backwards from each shot time t: the decision at t_ready = t - swing - trigger
    predicted the lead point the swing went to (its amplitude sets the swing: a fixed point), and the
    last look at max(t_ready, t - correction_s) re-predicted it."""
    looks = _Looks(trials)
    sc, cfg = looks.sc, looks.sc.shooter
    t = np.concatenate([tr.t for tr in trials])
    xy = np.concatenate([tr.xy for tr in trials])
    aim_before = np.concatenate([np.vstack([np.asarray(sc.start_aim_px, float)[None], tr.xy[:-1] - [0.0, cfg.recoil_px]])
                                 for tr in trials])
    amp = np.hypot(*(xy - aim_before).T)
    for _ in range(4):
        t_ready = t - (_fitts(sc, amp) + cfg.trigger_s)
        pos, v = looks.seen(t_ready)
        amp = np.hypot(*(pos + v * (t - t_ready)[:, None] - aim_before).T)
    t_look = np.maximum(t_ready, t - cfg.correction_s)
    pos, v = looks.seen(t_look)
    lead, centre = pos + v * (t - t_look)[:, None], looks.centre(t)
    out, i = [], 0
    for tr in trials:
        j = slice(i, i + len(tr.t))
        lead[j][tr.plate < 0] = centre[j][tr.plate < 0] = np.nan
        out.append(ShotModel(tr, amp[j], lead[j], centre[j]))
        i += len(tr.t)
    return out


def model_shots(trials: list[TrialShots]) -> list[ShotModel]:
    """The model's swing amplitude, lead point and the plate's centre for every shot (trials with shots)."""
    groups: dict[str, list[TrialShots]] = {}
    for tr in trials:
        if len(tr.t):
            groups.setdefault(_group_key(tr), []).append(tr)
    return [m for g in groups.values() for m in _model_group(g)]
