"""What the shooter faced: the Death Star's state at the first shot and at plate 4's hit.

The activator delay matters only through what the target does meanwhile.
Before motion start (trial time 0) the star is held still in its reset pose
(hanging, or raised by ``initial_hinge_deg``) and released at 0; a shot in
the delay (negative trial time) therefore meets the held pose with zero
rates, a later one the swinging star as logged on ``/target/state``
(interpolated linearly between display frames).

Angles are reported as the hinge's deflection from hanging,
``hinge_deg = theta2 - 90 deg`` (positive: star to the right of the pivot),
and rates in deg/s.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from deathstar.dynamics import start_state  # the target's own start-pose convention

from .loader import STATE, SessionData
from .summary import shot_table, trial_summary

KEYS = ["session", "participant", "trial_index", "attempt", "part"]
LABELS = ["block", "condition", "practice", "activator_delay_s"]


def _held_pose(trial: pd.Series, rows: pd.DataFrame) -> tuple[float, float]:
    """(theta1, theta2) in rad the target holds before motion: its logged start pose parameters,
    else (older logs) its first logged state."""
    hinge, star = trial.get("param_initial_hinge_deg"), trial.get("param_initial_star_deg")
    if pd.notna(hinge) or pd.notna(star):
        x0 = start_state(float(star) if pd.notna(star) else 0.0, float(hinge) if pd.notna(hinge) else 0.0)
        return float(x0[0]), float(x0[2])
    if rows.empty:
        return np.nan, np.nan
    return float(rows["theta1"].iloc[0]), float(rows["theta2"].iloc[0])


def state_at(rows: pd.DataFrame, held: tuple[float, float], t: float) -> dict[str, float]:
    """The star's state at trial time ``t``: the held pose (rates 0) before 0, else interpolated."""
    if not np.isfinite(t):
        return {"held": np.nan, "hinge_deg": np.nan, "hinge_rate_dps": np.nan, "star_rate_dps": np.nan}
    if t < 0 or rows.empty:
        theta2, omega2, omega1 = held[1], 0.0, 0.0
        held_now = True
    else:
        tt = rows["t_trial"].to_numpy(float)
        theta2 = float(np.interp(t, tt, rows["theta2"].to_numpy(float)))
        omega2 = float(np.interp(t, tt, rows["omega2"].to_numpy(float)))
        omega1 = float(np.interp(t, tt, rows["omega1"].to_numpy(float)))
        held_now = False
    return {"held": held_now, "hinge_deg": float(np.degrees(theta2 - np.pi / 2)),
            "hinge_rate_dps": float(np.degrees(omega2)), "star_rate_dps": float(np.degrees(omega1))}


def star_at_shots(data: SessionData, trials: pd.DataFrame | None = None,
                  shots: pd.DataFrame | None = None) -> pd.DataFrame:
    """One row per trial with shots: its labels and the star's state at the first shot and at
    plate 4's hit (columns ``first_shot_*``, ``plate4_*``; ``*_held``: before the release)."""
    trials = trial_summary(data) if trials is None else trials
    shots = shot_table(data) if shots is None else shots
    state = data[STATE]
    if trials.empty or shots.empty or state.empty or not {"theta2", "omega2", "omega1"} <= set(state.columns):
        return pd.DataFrame(columns=KEYS + LABELS)
    by_trial = {k: g.sort_values("t_trial", kind="stable") for k, g in state.groupby(["session", "part", "trial_index"])}
    by_shots = {k: g.sort_values("shot") for k, g in shots.groupby(["session", "part", "trial_index", "attempt"])}
    rows = []
    for trial in trials.itertuples(index=False):
        trial = pd.Series(trial._asdict())
        mine = by_shots.get((trial["session"], trial["part"], trial["trial_index"], trial["attempt"]))
        if mine is None or mine.empty:
            continue
        motion = by_trial.get((trial["session"], trial["part"], trial["trial_index"]), pd.DataFrame())
        held = _held_pose(trial, motion)
        row = {k: trial.get(k) for k in KEYS + LABELS}
        first_t = float(mine["t_trial"].iloc[0])
        four = mine[mine["target_id"] == "plate4"]
        four_t = float(four["t_trial"].iloc[0]) if len(four) else np.nan
        for prefix, t in (("first_shot", first_t), ("plate4", four_t)):
            row[f"{prefix}_t"] = t
            row.update({f"{prefix}_{k}": v for k, v in state_at(motion, held, t).items()})
        rows.append(row)
    return pd.DataFrame(rows)


def by_condition(per_trial: pd.DataFrame) -> pd.DataFrame:
    """Per (practice, condition): trials, share of first shots at the held star, and the mean
    (SD) hinge angle, hinge rate and first-shot time; practice rows apart from the experiment's."""
    if per_trial.empty:
        return pd.DataFrame(columns=["practice", "condition", "n_trials"])
    out = []
    for (practice, condition), g in per_trial.groupby([per_trial["practice"].fillna(False).astype(bool),
                                                      per_trial["condition"].fillna("(none)")], sort=True):
        out.append({
            "practice": practice, "condition": condition, "n_trials": len(g),
            "activator_delay_s": float(g["activator_delay_s"].mean()),
            "first_shot_t_mean": float(g["first_shot_t"].mean()),
            "first_shot_held_share": float(g["first_shot_held"].astype(float).mean()),
            "first_shot_hinge_deg_mean": float(g["first_shot_hinge_deg"].mean()),
            "first_shot_hinge_deg_sd": float(g["first_shot_hinge_deg"].std(ddof=1)) if len(g) > 1 else np.nan,
            "first_shot_abs_hinge_rate_dps_mean": float(g["first_shot_hinge_rate_dps"].abs().mean()),
            "plate4_held_share": float(g["plate4_held"].astype(float).mean()),
            "plate4_abs_hinge_rate_dps_mean": float(g["plate4_hinge_rate_dps"].abs().mean()),
        })
    table = pd.DataFrame(out)
    return table.sort_values(["practice", "activator_delay_s", "condition"], kind="stable").reset_index(drop=True)
