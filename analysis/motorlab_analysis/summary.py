"""Trial summaries: one row per trial, one row per shot, and aggregates.

Definitions (shooting-sport conventions, as in the paper's Section 4):

- the *activator* is the element whose hit starts the trial; its time is the
  ``activator_hit`` event's ``t_ns`` (the hit's own time);
- a *shot* is every resolved hit after the activator hit, on a plate or a
  miss: in the activator delay (phase ``delay``: the target held still, hits
  count, trial times negative) and in the motion phase; shots at the
  activator before it fell are counted as ``activator_misses``;
- a shot's *split* is the time since the previous shot, and for the first
  shot the time since the activator hit;
- *total time* runs from the activator hit to the last shot, so it is the
  sum of the splits (the timer of a stage stops at the last shot). It
  includes the activator delay: compare it only between trials with the
  same delay;
- *motion time* runs from the start of motion (activator hit + delay) to
  the last shot: the measure to compare across delay conditions;
- *departure time* runs from the first plate's departure (the measured-data
  convention's t = 0: the star starts from rest when plate 4 leaves) to the
  last shot, when the target logged departures (the Death Star does).

A trial is ``completed`` when it logged ``end``, ``aborted`` (with the
logged reason) when it logged ``aborted``, ``not_started`` (with the reason)
when no activator hit came within ``activator_timeout_s``, and
``incomplete`` when none of these (a torn log). A trial prepared twice in one log (a retried trial) gives one
row per ``attempt``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pandas as pd

from .loader import HITS, TRIAL, SessionData

NS_PER_S = 1_000_000_000
TRIAL_KEYS = ["session", "participant", "trial_index", "attempt", "part"]
LABEL_FIELDS = ["trial_key", "block", "block_index", "condition", "practice", "repetition", "seed"]
DEFAULT_GROUPS = ("participant", "block", "condition")


@dataclass
class Attempt:
    """One run of a trial: its /trial events and the hits logged between its prepare and the next one."""

    session: str
    part: int
    trial_index: int
    attempt: int
    events: list[dict] = field(default_factory=list)  # in log order
    hits: list[dict] = field(default_factory=list)  # in t_ns order

    def time_of(self, event: str) -> int | None:
        """Session ns of the first ``event`` (its ``t_ns`` field, else its log time)."""
        for e in self.events:
            if e["event"] == event:
                return _event_ns(e)
        return None

    def first(self, event: str) -> dict | None:
        return next((e for e in self.events if e["event"] == event), None)

    def label(self, name: str):
        for e in self.events:
            value = e.get(name)
            if not _missing(value):
                return value
        return None


def _missing(value) -> bool:
    return value is None or (isinstance(value, float) and np.isnan(value))


def _event_ns(event: dict) -> int:
    t = event.get("t_ns")
    return int(event["log_time_ns"] if _missing(t) else t)


def attempts(data: SessionData) -> list[Attempt]:
    """Every trial attempt of every log, in (session, part, log time) order.

    A new attempt starts at every ``prepare``; parts of a resumed session
    restart the session clock, so hits are matched within their own part.
    """
    trials = data[TRIAL]
    if trials.empty or "event" not in trials.columns:
        return []
    trials = trials.sort_values(["session", "part", "log_time_ns"], kind="stable")
    out: list[Attempt] = []
    current: dict[tuple, Attempt] = {}
    count: dict[tuple, int] = {}
    for e in trials.to_dict("records"):
        key = (e["session"], e["part"], int(e["trial_index"]))
        if e["event"] == "prepare" or key not in current:
            trial_key = (e["session"], int(e["trial_index"]))
            count[trial_key] = count.get(trial_key, 0) + 1
            current[key] = Attempt(e["session"], e["part"], int(e["trial_index"]), count[trial_key])
            out.append(current[key])
        current[key].events.append(e)
    hits = data[HITS]
    if hits.empty:
        return out
    by_key: dict[tuple, list[dict]] = {}
    for h in hits.sort_values("t_ns", kind="stable").to_dict("records"):
        by_key.setdefault((h["session"], h["part"], int(h["trial_index"])), []).append(h)
    runs: dict[tuple, list[Attempt]] = {}
    for a in out:
        runs.setdefault((a.session, a.part, a.trial_index), []).append(a)
    for key, these in runs.items():
        starts = [min(_event_ns(e) for e in a.events) for a in these] + [None]
        for a, start, stop in zip(these, starts, starts[1:]):
            a.hits = [h for h in by_key.get(key, []) if h["t_ns"] >= start and (stop is None or h["t_ns"] < stop)]
    return out


def _plate_number(target_id) -> float:
    """'plate4' -> 4.0; anything else (a miss, the activator, another element) -> NaN."""
    if isinstance(target_id, str):
        m = re.fullmatch(r"plate(\d+)", target_id)
        if m:
            return float(m.group(1))
    return np.nan


def _has_phase(hits: list[dict]) -> bool:
    return any(isinstance(h.get("phase"), str) for h in hits)


SHOT_PHASES = ("delay", "motion")  # after the activator hit; "delay" hits act on the held target


def _motion_shots(a: Attempt) -> list[dict]:
    if _has_phase(a.hits):
        return [h for h in a.hits if h.get("phase") in SHOT_PHASES]
    # Logs without a phase field: shots are what came after the activator fell.
    t_act = a.time_of("activator_hit")
    return [h for h in a.hits if h.get("target_id") != "activator" and (t_act is None or h["t_ns"] > t_act)]


def _activator_misses(a: Attempt) -> int:
    if _has_phase(a.hits):
        tries = [h for h in a.hits if h.get("phase") == "activator"]
    else:
        t_act = a.time_of("activator_hit")
        tries = [h for h in a.hits if h.get("nearest_id") == "activator" and (t_act is None or h["t_ns"] <= t_act)]
    return sum(1 for h in tries if not isinstance(h.get("target_id"), str))


def _shot_rows(a: Attempt) -> list[dict]:
    t_activator = a.time_of("activator_hit")
    previous = t_activator
    rows = []
    for k, h in enumerate(_motion_shots(a), start=1):
        t_ns = int(h["t_ns"])
        target = h.get("target_id") if isinstance(h.get("target_id"), str) else None
        rows.append({
            "session": a.session, "participant": a.label("participant") or h.get("participant"),
            "trial_index": a.trial_index, "attempt": a.attempt, "part": a.part, "shot": k, "t_ns": t_ns,
            "t_trial": float(h["t_trial"]), "target_id": target, "plate": _plate_number(target), "hit": target is not None,
            "split_s": (t_ns - previous) / NS_PER_S if previous is not None else np.nan,
            "since_activator_s": (t_ns - t_activator) / NS_PER_S if t_activator is not None else np.nan,
            "x": float(h["x"]), "y": float(h["y"]), "miss_distance_px": h.get("miss_distance_px", np.nan),
            "nearest_id": h.get("nearest_id"), "condition": a.label("condition"), "block": a.label("block"),
            "practice": a.label("practice"),
        })
        previous = t_ns
    return rows


SHOT_COLUMNS = TRIAL_KEYS + ["shot", "t_ns", "t_trial", "target_id", "plate", "hit", "split_s", "since_activator_s",
                             "x", "y", "miss_distance_px", "nearest_id", "condition", "block", "practice"]


def shot_table(data: SessionData) -> pd.DataFrame:
    """One row per shot after the activator hit (delay and motion), with its plate, split and time since the activator."""
    rows = [r for a in attempts(data) for r in _shot_rows(a)]
    return pd.DataFrame(rows, columns=SHOT_COLUMNS)


def _params(a: Attempt) -> dict:
    """The prepare event's scalar parameters as ``param_<name>`` (target parameters unprefixed)."""
    prepare = a.first("prepare")
    out = {}
    for col, value in (prepare or {}).items():
        if not col.startswith("params_"):
            continue
        if isinstance(value, (list, dict)):
            continue  # nested settings (e.g. the sensors') stay in the /trial table: one scalar per cell here
        if _missing(value):
            continue
        name = col[len("params_"):]
        name = name[len("target_params_"):] if name.startswith("target_params_") else name
        out[f"param_{name}"] = value
    return out


def _seconds(later: int | None, earlier: int | None) -> float:
    return (later - earlier) / NS_PER_S if later is not None and earlier is not None else np.nan


def trial_summary(data: SessionData) -> pd.DataFrame:
    """One row per trial (attempt): labels, parameters, activator, shots, splits, outcome."""
    rows = []
    runs = attempts(data)
    outcome_columns = sorted({c for a in runs for e in a.events for c in e if c.startswith("outcome_")})
    for a in runs:
        row: dict = {"session": a.session, "participant": a.label("participant"), "trial_index": a.trial_index,
                     "attempt": a.attempt, "part": a.part}
        for name in LABEL_FIELDS:
            row[name] = a.label(name)
        row.update(_params(a))
        t_prepare, t_activator = a.time_of("prepare"), a.time_of("activator_hit")
        t_motion, t_end, t_abort = a.time_of("motion_start"), a.time_of("end"), a.time_of("aborted")
        row["t_prepare_s"] = t_prepare / NS_PER_S if t_prepare is not None else np.nan
        row["t_activator_s"] = t_activator / NS_PER_S if t_activator is not None else np.nan
        row["activator_reaction_s"] = _seconds(t_activator, t_prepare)
        row["activator_delay_s"] = _seconds(t_motion, t_activator)
        row["activator_misses"] = _activator_misses(a)
        s = _shot_rows(a)
        row["n_shots"] = len(s)
        row["n_hits"] = sum(r["hit"] for r in s)
        row["n_misses"] = len(s) - row["n_hits"]
        row["plate_order"] = "-".join(str(int(r["plate"])) for r in s if not np.isnan(r["plate"]))
        row["first_shot_s"] = s[0]["since_activator_s"] if s else np.nan
        row["total_time_s"] = s[-1]["since_activator_s"] if s else np.nan
        row["motion_time_s"] = _seconds(s[-1]["t_ns"], t_motion) if s else np.nan
        departures = [float(h["departure_s"]) for h in _motion_shots(a) if not _missing(h.get("departure_s"))]
        row["departure_time_s"] = s[-1]["t_trial"] - min(departures) if s and departures else np.nan
        row["mean_split_s"] = float(np.mean([r["split_s"] for r in s])) if s else np.nan
        for r in s:
            k = r["shot"]
            row[f"shot{k}_t"] = r["t_trial"]
            row[f"shot{k}_target"] = r["target_id"] or "miss"
            row[f"shot{k}_split_s"] = r["split_s"]
        row["duration_s"] = _seconds(t_end if t_end is not None else t_abort, t_motion)
        t_unstarted = a.time_of("not_started")
        row["status"] = ("completed" if t_end is not None else "aborted" if t_abort is not None
                         else "not_started" if t_unstarted is not None else "incomplete")
        stopped = a.first("aborted") or a.first("not_started")
        row["abort_reason"] = stopped.get("reason") if stopped else None  # why aborted or not started
        end = a.first("end") or {}
        for col in outcome_columns:
            row[col] = end.get(col, np.nan)
        rows.append(row)
    if not rows:
        return pd.DataFrame(columns=TRIAL_KEYS + LABEL_FIELDS + ["status"])
    return _order_shot_columns(pd.DataFrame(rows))


def _order_shot_columns(table: pd.DataFrame) -> pd.DataFrame:
    """Keep shot columns in shot order (shot1_t, shot1_target, shot1_split_s, shot2_t, ...)."""
    shot_cols = [c for c in table.columns if re.fullmatch(r"shot\d+_\w+", c)]
    shot_cols.sort(key=lambda c: (int(re.match(r"shot(\d+)_", c).group(1)), ["t", "target", "split_s"].index(c.split("_", 1)[1])))
    other = [c for c in table.columns if c not in shot_cols]
    tail = [c for c in ("duration_s", "status", "abort_reason") if c in other]
    outcome = [c for c in other if c.startswith("outcome_")]
    head = [c for c in other if c not in tail and c not in outcome]
    return table[head + shot_cols + tail + outcome]


def aggregate(summary: pd.DataFrame, by: Sequence[str] = DEFAULT_GROUPS) -> pd.DataFrame:
    """Per group: trials, completion, hit rate, total time and splits.

    Total-time statistics use completed trials only (an aborted trial has no
    score); the mean split pools every shot of the group, which is the sum
    of the trials' total times over the number of shots.
    """
    by = [c for c in by if c in summary.columns]
    if summary.empty:
        return pd.DataFrame(columns=list(by) + ["n_trials"])
    rows = []
    for key, g in summary.groupby(by, sort=True, dropna=False):
        key = key if isinstance(key, tuple) else (key,)
        done = g[g["status"] == "completed"]
        with_shots = g[g["n_shots"] > 0]
        n_shots = int(g["n_shots"].sum())
        rows.append({
            **dict(zip(by, key)),
            "practice": bool(g["practice"].all()) if "practice" in g.columns else np.nan,
            "n_trials": len(g),
            "n_completed": len(done),
            "n_aborted": int((g["status"] == "aborted").sum()),
            "n_not_started": int((g["status"] == "not_started").sum()),
            "completion_rate": len(done) / len(g),
            "n_shots": n_shots,
            "n_hits": int(g["n_hits"].sum()),
            "n_misses": int(g["n_misses"].sum()),
            "hit_rate": g["n_hits"].sum() / n_shots if n_shots else np.nan,
            "mean_total_time_s": done["total_time_s"].mean(),
            "median_total_time_s": done["total_time_s"].median(),
            "sd_total_time_s": done["total_time_s"].std(ddof=1),
            "mean_motion_time_s": done["motion_time_s"].mean(),
            "mean_departure_time_s": done["departure_time_s"].mean(),
            "mean_first_shot_s": with_shots["first_shot_s"].mean(),
            "mean_split_s": with_shots["total_time_s"].sum() / with_shots["n_shots"].sum() if len(with_shots) else np.nan,
        })
    return pd.DataFrame(rows)


def hit_offsets(data: SessionData, shots: pd.DataFrame | None = None) -> pd.DataFrame:
    """Each shot relative to the centre of its plate as drawn at the shot's trial time.

    The plate is the one hit, or for a miss the nearest one. Its centre is
    interpolated linearly between the logged frames (``/target/shapes``), so
    the offset is against the target as it was when the shot landed, which
    is what the hit resolver tests. ``dx_px, dy_px`` are in projector axes
    (y down); ``r_over_radius`` <= 1 means inside the plate.
    """
    shots = shot_table(data) if shots is None else shots
    shapes = data["/target/shapes"]
    columns = list(shots.columns) + ["plate_id", "cx", "cy", "radius", "dx_px", "dy_px", "r_px", "r_over_radius"]
    if shots.empty or shapes.empty:
        return pd.DataFrame(columns=columns)
    by_trial = {key: g for key, g in shapes.groupby(["session", "part", "trial_index"], sort=False)}
    rows = []
    for shot in shots.to_dict("records"):
        plate_id = shot["target_id"] if isinstance(shot["target_id"], str) else shot["nearest_id"]
        frames = by_trial.get((shot["session"], shot["part"], shot["trial_index"]))
        if frames is None or not isinstance(plate_id, str):
            continue
        track = frames[frames["id"] == plate_id].sort_values("t_trial")
        if track.empty:
            continue
        t = track["t_trial"].to_numpy(float)
        cx = float(np.interp(shot["t_trial"], t, track["x"].to_numpy(float)))
        cy = float(np.interp(shot["t_trial"], t, track["y"].to_numpy(float)))
        radius = float(np.interp(shot["t_trial"], t, track["radius"].to_numpy(float)))
        dx, dy = shot["x"] - cx, shot["y"] - cy
        r = float(np.hypot(dx, dy))
        rows.append({**shot, "plate_id": plate_id, "cx": cx, "cy": cy, "radius": radius, "dx_px": dx, "dy_px": dy,
                     "r_px": r, "r_over_radius": r / radius if radius > 0 else np.nan})
    return pd.DataFrame(rows, columns=columns)
