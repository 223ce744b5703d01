"""A scripted session with known hits and misses, written by the platform's logger.

The script is the ground truth the analysis tests check against: every
shot's time, plate, offset from the plate centre and every trial's outcome
are chosen here, the target's motion comes from the one Death Star EOM
(deathstar.dynamics), and the log is written by ``motorlab.logging.SessionLog``
in the documented topics and schemas, so a test reads back what was logged.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from deathstar import dynamics
from motorlab.logging import SessionLog

NS = 1_000_000_000
SCALE_PX_PER_M = 300.0  # projector px per metre of target geometry
PIVOT_PX = (960.0, 300.0)  # hinge pivot in projector px (y down)
PLATE_RADIUS_PX = 40.0
STATE_HZ = 120
FRAME_HZ = 60


@dataclass
class Shot:
    t_trial: float  # trial seconds (0 = motion start; negative: in the activator delay, logged as phase "delay")
    plate: int | None  # 1..5, or None for a miss
    dx: float = 0.0  # hit offset from the plate centre, px
    dy: float = 0.0


@dataclass
class ScriptedTrial:
    index: int
    block: str
    condition: str
    practice: bool
    b1: float  # a target parameter that differs by condition
    t_prepare_s: float  # session seconds
    activator_after_s: float  # prepare -> activator hit
    activator_delay_s: float  # activator hit -> motion start
    shots: list[Shot]
    aborted_reason: str | None = None  # aborted after its shots, if set
    duration_s: float = 3.0  # motion start -> end
    pre_activator_misses: int = 0  # shots at the activator that missed it
    incomplete: bool = False  # the program died during this trial: no end/aborted event

    @property
    def key(self) -> str:
        return f"{self.block}-{self.index}"

    @property
    def t_activator_s(self) -> float:
        return self.t_prepare_s + self.activator_after_s

    @property
    def t_motion_s(self) -> float:
        return self.t_activator_s + self.activator_delay_s


@dataclass
class ScriptedSession:
    participant: str
    trials: list[ScriptedTrial]
    wall_time_of_zero_ns: int = 1_765_000_000_000_000_000
    study: str = "scripted"
    part: int = 1  # 2.. for the log of a resumed session (<name>.partN.mcap)
    logged: dict = field(default_factory=dict)  # topic -> list of messages as written


def default_trials(seed: int = 0) -> list[ScriptedTrial]:
    """Four trials: practice, two conditions, a miss-heavy trial and an aborted one."""
    rng = np.random.default_rng(seed)
    jitter = lambda: float(rng.uniform(-0.02, 0.02))  # noqa: E731  (keeps shot times off the frame grid)
    return [
        ScriptedTrial(0, "practice", "baseline", True, 1.03, 1.0, 0.8, 0.5,
                      [Shot(0.31 + jitter(), 4, 3, -2), Shot(0.9, None), Shot(1.22 + jitter(), 1, -5, 4)]),
        ScriptedTrial(1, "main", "low_damping", False, 0.5, 6.0, 1.1, 0.6,
                      [Shot(0.27 + jitter(), 4, 1, 1), Shot(0.61 + jitter(), 1, -2, 6), Shot(0.95, None),
                       Shot(1.33 + jitter(), 5, 7, -3), Shot(1.71 + jitter(), 2, 0, -8), Shot(2.05 + jitter(), 3, 4, 4)],
                      pre_activator_misses=1),
        ScriptedTrial(2, "main", "high_damping", False, 2.0, 11.0, 0.9, 0.4,
                      [Shot(0.35 + jitter(), 4, -3, -3), Shot(0.72, None), Shot(1.05, None),
                       Shot(1.40 + jitter(), 5, 2, 9), Shot(1.81 + jitter(), 3, -6, 0), Shot(2.2 + jitter(), 2, 5, 5),
                       Shot(2.6 + jitter(), 1, -1, -7)]),
        ScriptedTrial(3, "main", "low_damping", False, 0.5, 16.0, 1.0, 0.5,
                      [Shot(0.4 + jitter(), 4, 2, 2), Shot(0.8, None)], aborted_reason="operator pressed escape"),
    ]


def plate_pixels(theta1, theta2):
    """Plate centres in projector px (x right, y down) for state arrays of shape (M,)."""
    _, (xp, yp) = dynamics.positions(theta1, theta2)
    return PIVOT_PX[0] + SCALE_PX_PER_M * xp, PIVOT_PX[1] - SCALE_PX_PER_M * yp


def write_session(path: Path, session: ScriptedSession) -> ScriptedSession:
    """Write the scripted session to ``path`` with SessionLog; records what was logged."""
    logged: dict[str, list] = {}
    log = SessionLog(path, flush_interval_s=3600.0)

    def put(topic: str, msg: dict, t_s: float) -> None:
        t_ns = int(round(t_s * NS))
        log.write(topic, msg, t_ns)
        logged.setdefault(topic, []).append((t_ns, msg))

    log.metadata("session", {
        "participant": session.participant,
        "study": session.study,
        "wall_time_of_zero_ns": session.wall_time_of_zero_ns,
        "seeds": {"session": 7},
        "versions": {"motorlab": "0.1.0", "deathstar": "0.1.0"},
        "git_revision": "0123abc",
        "part": str(session.part),
    })
    log.metadata("protocol", {"name": "scripted-pilot", "json": json.dumps({"name": "scripted-pilot", "blocks": 2})})
    log.attach("protocol.yaml", "application/yaml", b"name: scripted-pilot\n")
    put("/session", {"event": "start" if session.part == 1 else "resume", "participant": session.participant,
                     "part": session.part,
                     "planned_trials": len(session.trials), "study": session.study}, 0.0)
    for trial in session.trials:
        _write_trial(put, session.participant, trial)
        log.checkpoint()
    last = session.trials[-1]
    put("/session", {"event": "end", "participant": session.participant, "part": session.part, "reason": "completed"},
        last.t_motion_s + last.duration_s + 0.5)
    log.close()
    session.logged = logged
    return session


def _trial_fields(participant: str, trial: ScriptedTrial) -> dict:
    return {"trial_index": trial.index, "trial_key": trial.key, "participant": participant, "block": trial.block,
            "block_index": 0 if trial.practice else 1, "condition": trial.condition, "practice": trial.practice,
            "repetition": 0, "seed": 100 + trial.index}


def _write_trial(put, participant: str, trial: ScriptedTrial) -> None:
    base = _trial_fields(participant, trial)
    params = {"target": "deathstar", "target_params": {"b1": trial.b1, "b2": 1.03},
              "activator_delay_s": trial.activator_delay_s, "timeout_s": 10.0}
    put("/trial", {**base, "event": "prepare", "t_ns": int(round(trial.t_prepare_s * NS)), "params": params},
        trial.t_prepare_s)
    _write_activator_phase(put, base, trial)
    hits = [(s.t_trial, s.plate) for s in trial.shots if s.plate is not None]
    _write_motion(put, trial, hits)
    if not trial.incomplete:
        _write_end(put, base, trial, hits)


def _write_activator_phase(put, base: dict, trial: ScriptedTrial) -> None:
    """Misses at the activator first, then its hit, then the start of motion."""
    act_x, act_y = 400.0, 900.0
    for k in range(trial.pre_activator_misses):
        t = trial.t_prepare_s + 0.3 + 0.1 * k
        put("/hits", {"trial_index": trial.index, "phase": "activator", "t_ns": int(round(t * NS)),
                      "t_trial": t - trial.t_motion_s, "x": act_x + 80, "y": act_y, "target_id": None,
                      "miss_distance_px": 40.0, "nearest_id": "activator", "sensor": "simulated_rig", "latency_s": 0.01},
            t + 0.01)
    t_act = trial.t_activator_s
    put("/hits", {"trial_index": trial.index, "phase": "activator", "t_ns": int(round(t_act * NS)),
                  "t_trial": -trial.activator_delay_s, "x": act_x, "y": act_y, "target_id": "activator",
                  "miss_distance_px": -30.0, "nearest_id": "activator", "sensor": "simulated_rig", "latency_s": 0.01},
        t_act + 0.01)
    put("/trial", {**base, "event": "activator_hit", "t_ns": int(round(t_act * NS))}, t_act + 0.01)
    put("/trial", {**base, "event": "motion_start", "t_ns": int(round(trial.t_motion_s * NS))}, trial.t_motion_s)


def _write_motion(put, trial: ScriptedTrial, hits: list[tuple[float, int]]) -> None:
    """Motion from the one EOM (plates leave after their hits): states, frames and shots in time order."""
    params_ = dynamics.StarParams(b1=trial.b1)
    t_state = np.arange(0.0, trial.duration_s, 1.0 / STATE_HZ)
    t_frames = np.arange(0.0, trial.duration_s, 1.0 / FRAME_HZ)
    t_shots = np.maximum([s.t_trial for s in trial.shots], 0.0)  # a delay shot (t < 0) meets the held star
    grid = np.unique(np.concatenate([t_state, t_frames, t_shots]))
    x = dynamics.simulate_events(hits, grid, params_)
    at = {float(t): x[i] for i, t in enumerate(grid)}
    departure = {p: max(t + float(params_.shot_to_departure_s), 0.0) for t, p in hits}

    def masses(t: float) -> list[float]:
        return [0.0 if (i in departure and t >= departure[i]) else float(params_.m_plate) for i in range(1, 6)]

    events = [("state", float(t)) for t in t_state] + [("frame", float(t)) for t in t_frames]
    events += [("shot", k) for k in range(len(trial.shots))]
    events.sort(key=lambda e: e[1] if e[0] != "shot" else trial.shots[e[1]].t_trial)
    for kind, v in events:
        if kind == "state":
            s = at[v]
            put("/target/state", {"trial_index": trial.index, "t": v,
                                  "state": {"theta1": float(s[0]), "omega1": float(s[1]), "theta2": float(s[2]),
                                            "omega2": float(s[3]), "masses": masses(v)}},
                trial.t_motion_s + v)
        elif kind == "frame":
            _write_frame(put, trial, v, at[v], {p for tp, p in hits if tp <= v})
        else:
            shot = trial.shots[v]
            _write_shot(put, trial, shot, at[max(shot.t_trial, 0.0)], departure)


def _write_frame(put, trial: ScriptedTrial, v: float, s, gone: set[int]) -> None:
    px, py = plate_pixels(np.array([s[0]]), np.array([s[2]]))
    shapes = [{"id": f"plate{i}", "x": float(px[0, i - 1]), "y": float(py[0, i - 1]),
               "radius": PLATE_RADIUS_PX, "active": i not in gone} for i in range(1, 6)]
    put("/target/shapes", {"trial_index": trial.index, "t": v, "shapes": shapes}, trial.t_motion_s + v)
    frame = int(round((trial.t_motion_s + v) * FRAME_HZ))
    late = frame % 45 == 44  # a scripted dropped frame now and then: two periods long
    flip_ns = int(round((trial.t_motion_s + v) * NS))
    put("/render/frames", {"frame": frame, "t_flip_ns": flip_ns, "t_deadline_ns": flip_ns - 100_000,
                           "interval_ns": int(NS / FRAME_HZ) * (2 if late else 1), "dropped": late,
                           "trial_index": trial.index}, trial.t_motion_s + v)


def _write_shot(put, trial: ScriptedTrial, shot, s, departure: dict[int, float]) -> None:
    px, py = plate_pixels(np.array([s[0]]), np.array([s[2]]))
    target = 4 if shot.plate is None else shot.plate
    cx, cy = float(px[0, target - 1]), float(py[0, target - 1])
    if shot.plate is None:  # a clear miss: well outside the nearest plate
        hx, hy, tid, dist = cx + 2.5 * PLATE_RADIUS_PX, cy, None, 1.5 * PLATE_RADIUS_PX
    else:
        hx, hy, tid = cx + shot.dx, cy + shot.dy, f"plate{shot.plate}"
        dist = float(np.hypot(shot.dx, shot.dy)) - PLATE_RADIUS_PX
    t_ns = int(round((trial.t_motion_s + shot.t_trial) * NS))
    applied = {"departure_s": departure[shot.plate], "late_by_s": 0.0} if shot.plate is not None else {}
    put("/hits", {"trial_index": trial.index, "phase": "delay" if shot.t_trial < 0 else "motion", "t_ns": t_ns,
                  "t_trial": shot.t_trial, "x": hx, "y": hy, "target_id": tid, "miss_distance_px": dist,
                  "nearest_id": f"plate{target}", "sensor": "simulated_rig", "latency_s": 0.012, **applied},
        t_ns / NS + 0.012)


def _write_end(put, base: dict, trial: ScriptedTrial, hits: list[tuple[float, int]]) -> None:
    t_end = trial.t_motion_s + (trial.shots[-1].t_trial + 0.1 if trial.aborted_reason else trial.duration_s)
    n_hits = len(hits)
    if trial.aborted_reason:
        put("/trial", {**base, "event": "aborted", "t_ns": int(round(t_end * NS)), "reason": trial.aborted_reason}, t_end)
    else:
        outcome = {"end_reason": "all_down" if n_hits == 5 else "timeout", "duration_s": trial.duration_s,
                   "hits": n_hits, "misses": len(trial.shots) - n_hits,
                   "elements_down": [f"plate{p}" for _, p in hits], "all_down": n_hits == 5,
                   "first_hit_s": trial.shots[0].t_trial}
        put("/trial", {**base, "event": "end", "t_ns": int(round(t_end * NS)), "outcome": outcome}, t_end)


def scripted_session(path: Path, participant: str = "P01", seed: int = 0) -> ScriptedSession:
    return write_session(Path(path), ScriptedSession(participant=participant, trials=default_trials(seed)))
