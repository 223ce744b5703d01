"""Trial summaries: one row per trial, one row per shot, and aggregates.

Definitions (shooting-sport conventions, as in the paper's Section 4):

- the *activator* is the element whose hit starts the trial; its time is the
  ``activator_hit`` event's ``t_ns`` (the hit's own time);
- a *shot* is every resolved hit of the motion phase, on a plate or a miss;
  shots at the activator before it fell are counted as ``activator_misses``;
- a shot's *split* is the time since the previous shot, and for the first
  shot the time since the activator hit;
- *total time* runs from the activator hit to the last shot, so it is the
  sum of the splits (the timer of a stage stops at the last shot).

A trial is ``completed`` when it logged ``end``, ``aborted`` (with the
logged reason) when it logged ``aborted``, and ``incomplete`` when neither
(a torn log). A trial prepared twice in one log (a retried trial) gives one
row per ``attempt``.
"""

from __future__ import annotations

import re
from typing import Sequence

import numpy as np
import pandas as pd

from .loader import HITS, TRIAL, SessionData

NS_PER_S = 1_000_000_000
TRIAL_KEYS = ["session", "participant", "trial_index", "attempt", "part"]
LABEL_FIELDS = ["trial_key", "block", "block_index", "condition", "practice", "repetition", "seed"]
DEFAULT_GROUPS = ("participant", "block", "condition")


def _attempts(trials: pd.DataFrame) -> pd.DataFrame:
    """Number each trial's attempts: a new attempt starts at every ``prepare``.

    Parts of a resumed session restart the session clock, so order is (part, log time).
    """
    trials = trials.sort_values(["session", "part", "log_time_ns"], kind="stable").copy()
    is_prepare = (trials["event"] == "prepare").astype(int)
    trials["attempt"] = is_prepare.groupby([trials["session"], trials["trial_index"]]).cumsum().clip(lower=1)
    return trials


def _event_time_ns(trials: pd.DataFrame) -> pd.Series:
    """Session ns of each trial event: its ``t_ns`` field, else its log time."""
    if "t_ns" in trials.columns:
        return trials["t_ns"].where(trials["t_ns"].notna(), trials["log_time_ns"]).astype("int64")
    return trials["log_time_ns"].astype("int64")


def _plate_number(target_id) -> float:
    """'plate4' -> 4.0; anything else (a miss, the activator, another element) -> NaN."""
    if isinstance(target_id, str):
        m = re.fullmatch(r"plate(\d+)", target_id)
        if m:
            return float(m.group(1))
    return np.nan


def shot_table(data: SessionData) -> pd.DataFrame:
    """One row per shot of the motion phase, with its plate, split and time since the activator."""
    trials, hits = data[TRIAL], data[HITS]
    columns = TRIAL_KEYS + ["shot", "t_ns", "t_trial", "target_id", "plate", "hit", "split_s", "since_activator_s",
                            "x", "y", "miss_distance_px", "nearest_id", "condition", "block", "practice"]
    if trials.empty or "event" not in trials.columns or hits.empty:
        return pd.DataFrame(columns=columns)
    trials = _attempts(trials)
    trials["_t_ns"] = _event_time_ns(trials)
    rows = []
    for (session, index, attempt), events in trials.groupby(["session", "trial_index", "attempt"], sort=False):
        labels = _labels(events)
        part = events["part"].iloc[0]
        start_ns = int(events["_t_ns"].min())
        t_activator = _first_time(events, "activator_hit")
        later = trials[(trials["session"] == session) & (trials["part"] == part) & (trials["trial_index"] == index)
                       & (trials["attempt"] > attempt)]
        stop_ns = int(later["_t_ns"].min()) if not later.empty else None
        mine = hits[(hits["session"] == session) & (hits["part"] == part) & (hits["trial_index"] == index)
                    & (hits["t_ns"] >= start_ns)]
        if stop_ns is not None:
            mine = mine[mine["t_ns"] < stop_ns]
        shots = _motion_shots(mine, t_activator).sort_values("t_ns", kind="stable")
        previous = t_activator
        for k, shot in enumerate(shots.itertuples(index=False), start=1):
            t_ns = int(shot.t_ns)
            rows.append({
                "session": session, "participant": labels.get("participant", shot.participant),
                "trial_index": int(index), "attempt": int(attempt), "part": part, "shot": k, "t_ns": t_ns,
                "t_trial": float(shot.t_trial), "target_id": shot.target_id if isinstance(shot.target_id, str) else None,
                "plate": _plate_number(shot.target_id), "hit": isinstance(shot.target_id, str),
                "split_s": (t_ns - previous) / NS_PER_S if previous is not None else np.nan,
                "since_activator_s": (t_ns - t_activator) / NS_PER_S if t_activator is not None else np.nan,
                "x": float(shot.x), "y": float(shot.y), "miss_distance_px": getattr(shot, "miss_distance_px", np.nan),
                "nearest_id": getattr(shot, "nearest_id", None), "condition": labels.get("condition"),
                "block": labels.get("block"), "practice": labels.get("practice"),
            })
            previous = t_ns
    return pd.DataFrame(rows, columns=columns)


def _motion_shots(hits: pd.DataFrame, t_activator: int | None) -> pd.DataFrame:
    if "phase" in hits.columns and hits["phase"].notna().any():
        return hits[hits["phase"] == "motion"]
    # Logs without a phase field: shots are what came after the activator fell.
    after = hits[hits["target_id"].ne("activator")]
    return after[after["t_ns"] > t_activator] if t_activator is not None else after


def _activator_misses(hits: pd.DataFrame) -> int:
    if "phase" in hits.columns and hits["phase"].notna().any():
        at = hits[hits["phase"] == "activator"]
    else:
        at = hits[hits["nearest_id"].eq("activator")] if "nearest_id" in hits.columns else hits.iloc[0:0]
    return int(at["target_id"].isna().sum())


def _first_time(events: pd.DataFrame, name: str) -> int | None:
    rows = events[events["event"] == name]
    return int(rows["_t_ns"].iloc[0]) if not rows.empty else None


def _labels(events: pd.DataFrame) -> dict:
    out = {}
    for col in ["participant"] + LABEL_FIELDS:
        if col in events.columns:
            values = events[col].dropna()
            if not values.empty:
                out[col] = values.iloc[0]
    return out


def _params(events: pd.DataFrame) -> dict:
    """The prepare event's scalar parameters as ``param_<name>`` (target parameters unprefixed)."""
    prepare = events[events["event"] == "prepare"]
    if prepare.empty:
        return {}
    row = prepare.iloc[0]
    out = {}
    for col in prepare.columns:
        if not col.startswith("params_"):
            continue
        if isinstance(row[col], (list, dict)):
            continue  # nested settings (e.g. the sensors') stay in the /trial table: one scalar per cell here
        if pd.isna(row[col]):
            continue
        name = col[len("params_"):]
        name = name[len("target_params_"):] if name.startswith("target_params_") else name
        out[f"param_{name}"] = row[col]
    return out


def trial_summary(data: SessionData, shots: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per trial (attempt): labels, parameters, activator, shots, splits, outcome."""
    trials = data[TRIAL]
    if trials.empty or "event" not in trials.columns:
        return pd.DataFrame(columns=TRIAL_KEYS + LABEL_FIELDS + ["status"])
    shots = shot_table(data) if shots is None else shots
    trials = _attempts(trials)
    trials["_t_ns"] = _event_time_ns(trials)
    hits = data[HITS]
    rows = []
    for (session, index, attempt), events in trials.groupby(["session", "trial_index", "attempt"], sort=False):
        labels = _labels(events)
        part = events["part"].iloc[0]
        row: dict = {"session": session, "participant": labels.pop("participant", None),
                     "trial_index": int(index), "attempt": int(attempt), "part": part, **labels, **_params(events)}
        t_prepare = _first_time(events, "prepare")
        t_activator = _first_time(events, "activator_hit")
        t_motion = _first_time(events, "motion_start")
        t_end = _first_time(events, "end")
        t_abort = _first_time(events, "aborted")
        row["t_prepare_s"] = t_prepare / NS_PER_S if t_prepare is not None else np.nan
        row["t_activator_s"] = t_activator / NS_PER_S if t_activator is not None else np.nan
        row["activator_reaction_s"] = (t_activator - t_prepare) / NS_PER_S if None not in (t_activator, t_prepare) else np.nan
        row["activator_delay_s"] = (t_motion - t_activator) / NS_PER_S if None not in (t_motion, t_activator) else np.nan
        if not hits.empty:
            mine = hits[(hits["session"] == session) & (hits["part"] == part) & (hits["trial_index"] == index)]
            mine = mine[mine["t_ns"] >= (t_prepare if t_prepare is not None else 0)]
            if t_activator is not None:
                mine = mine[mine["t_ns"] <= t_activator]
            row["activator_misses"] = _activator_misses(mine)
        else:
            row["activator_misses"] = 0
        s = shots[(shots["session"] == session) & (shots["trial_index"] == index) & (shots["attempt"] == attempt)]
        s = s.sort_values("shot")
        row["n_shots"] = len(s)
        row["n_hits"] = int(s["hit"].sum())
        row["n_misses"] = int((~s["hit"].astype(bool)).sum())
        row["plate_order"] = "-".join(str(int(p)) for p in s["plate"].dropna())
        row["first_shot_s"] = float(s["since_activator_s"].iloc[0]) if len(s) else np.nan
        row["total_time_s"] = float(s["since_activator_s"].iloc[-1]) if len(s) else np.nan
        row["mean_split_s"] = float(s["split_s"].mean()) if len(s) else np.nan
        for shot in s.itertuples(index=False):
            k = int(shot.shot)
            row[f"shot{k}_t"] = shot.t_trial
            row[f"shot{k}_target"] = shot.target_id if isinstance(shot.target_id, str) else "miss"
            row[f"shot{k}_split_s"] = shot.split_s
        end_time = t_end if t_end is not None else t_abort
        row["duration_s"] = (end_time - t_motion) / NS_PER_S if None not in (end_time, t_motion) else np.nan
        if t_end is not None:
            row["status"] = "completed"
        elif t_abort is not None:
            row["status"] = "aborted"
        else:
            row["status"] = "incomplete"
        end = events[events["event"] == "end"]
        for col in [c for c in events.columns if c.startswith("outcome_")]:
            row[col] = end[col].iloc[0] if not end.empty else np.nan
        aborted = events[events["event"] == "aborted"]
        row["abort_reason"] = aborted["reason"].iloc[0] if (not aborted.empty and "reason" in aborted.columns) else None
        rows.append(row)
    table = pd.DataFrame(rows)
    return _order_shot_columns(table)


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
            "completion_rate": len(done) / len(g),
            "n_shots": n_shots,
            "n_hits": int(g["n_hits"].sum()),
            "n_misses": int(g["n_misses"].sum()),
            "hit_rate": g["n_hits"].sum() / n_shots if n_shots else np.nan,
            "mean_total_time_s": done["total_time_s"].mean(),
            "median_total_time_s": done["total_time_s"].median(),
            "sd_total_time_s": done["total_time_s"].std(ddof=1),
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
