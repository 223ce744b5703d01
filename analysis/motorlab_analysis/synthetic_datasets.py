"""Synthetic measured datasets with a chosen hidden effect, for tests and demos.

Kept apart from the fitting path on purpose: trajectories come from scipy's
DOP853 (rtol 1e-9) on :func:`deathstar.dynamics.derivative` with this
module's own plate-mass schedule, not from ``dynamics.simulate``; the hidden
effects are set here directly from the spec's definitions (not through the
extension plugins); and the dataset goes to disk in the spec's format, to
be read back by the reader like any real one.

Typical use::

    truth = make_dataset(tmp / "ds", cause="arm_inertia", seed=3)   # magnitude drawn at random
    truth["values"]   # {"arm_mass": 3.7}  (keep it away from the fit!)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from scipy.integrate import solve_ivp

from deathstar import dynamics

NOMINAL = {k: v for k, v in dynamics.TABLE1.items() if k != "shot_to_departure_s"}
CAUSES = ("none", "coulomb_friction", "plate_departure", "arm_inertia", "shot_delay", "viscous_damping")


def realistic_effect(cause: str, rng: np.random.Generator) -> dict[str, float]:
    """A plausible magnitude for a real target, drawn at random."""
    if cause == "none":
        return {}
    if cause == "coulomb_friction":
        return {"tau_c1": float(rng.uniform(0.25, 0.8)), "tau_c2": float(rng.uniform(0.25, 0.8))}
    if cause == "plate_departure":
        return {"departure_time": float(rng.uniform(0.05, 0.12))}
    if cause == "arm_inertia":
        return {"arm_mass": float(rng.uniform(2.5, 5.0))}
    if cause == "shot_delay":
        return {"delay": float(rng.choice([-1, 1]) * rng.uniform(0.04, 0.08) + 0.1)}
    if cause == "viscous_damping":
        return {"b1": float(1.03 * rng.uniform(1.6, 2.6)), "b2": float(1.03 * rng.uniform(0.6, 1.6))}
    raise ValueError(f"unknown cause {cause!r}; valid: {list(CAUSES)}")


def _true_params(cause: str, values: Mapping[str, float], nominal: Mapping[str, float], delay: float) -> tuple[dynamics.StarParams, float, float]:
    """(StarParams, true shot-to-departure delay, ramp length) straight from the spec's definitions."""
    p = dict(nominal)
    true_delay, ramp = delay, 0.0
    if cause == "coulomb_friction":
        p["tau_c1"], p["tau_c2"] = values["tau_c1"], values["tau_c2"]
    elif cause == "plate_departure":
        ramp = values["departure_time"]
    elif cause == "arm_inertia":
        p["arm_mass"] = values["arm_mass"]
    elif cause == "shot_delay":
        true_delay = values["delay"]
    elif cause == "viscous_damping":
        p["b1"], p["b2"] = values["b1"], values["b2"]
    elif cause != "none":
        raise ValueError(f"unknown cause {cause!r}; valid: {list(CAUSES)}")
    return dynamics.StarParams(**p), true_delay, ramp


def integrate_trial(departures: np.ndarray, ramp: float, params: dynamics.StarParams, t_eval: np.ndarray) -> np.ndarray:
    """Reference trajectory (M, 4) with DOP853, restarted at every departure/ramp end (mass kinks)."""
    m_plate = float(params.m_plate)

    def masses(t: float) -> np.ndarray:
        if ramp > 0:
            frac = np.clip((departures + ramp - t) / ramp, 0.0, 1.0)
        else:
            frac = (t < departures).astype(float)
        return (m_plate * frac)[None, :]

    def rhs(t, x):
        return dynamics.derivative(x[None, :], masses(t), params)[0]

    bps = sorted({float(b) for b in np.concatenate([departures, departures + ramp]) if 0 < b < t_eval[-1]})
    edges = [0.0] + bps + [float(t_eval[-1])]
    x = dynamics.REST_STATE.copy()
    out = np.full((t_eval.size, 4), np.nan)
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        # A plate that leaves at exactly t = 0 is gone for the whole first segment: evaluate masses at the midpoint side.
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-9, atol=1e-9, dense_output=True)
        inside = (t_eval >= a) & (t_eval <= b)
        out[inside] = sol.sol(t_eval[inside]).T
        x = sol.y[:, -1]
    return out


def make_dataset(
    folder: str | Path,
    cause: str = "none",
    values: Mapping[str, float] | None = None,
    n_trials: int = 4,
    duration_s: float = 6.0,
    fps: float = 60.0,
    noise_rad: float = 0.008,
    outlier_fraction: float = 0.0,
    gap_fraction: float = 0.0,
    jitter_s: float = 0.004,
    shot_to_departure_s: float = 0.1,
    nominal: Mapping[str, float] | None = None,
    seed: int = 0,
) -> dict[str, Any]:
    """Write a dataset folder; return the ground truth {cause, values, ...} (for the test, not the fit)."""
    rng = np.random.default_rng(seed)
    nominal = dict(NOMINAL if nominal is None else nominal)
    values = dict(realistic_effect(cause, rng) if values is None else values)
    params, true_delay, ramp = _true_params(cause, values, nominal, shot_to_departure_s)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    names = []
    outlier_rows: dict[str, list[int]] = {}
    n_frames = int(math.floor(duration_s * fps + 1e-9)) + 1
    t = np.arange(n_frames) / fps
    for k in range(n_trials):
        name = f"trial{k + 1:02d}"
        names.append(name)
        order = [4] + [int(p) for p in rng.permutation([1, 2, 3, 5])]
        gaps = rng.uniform(0.35, 1.0, size=4)
        dep_after_first = np.cumsum(gaps)
        departures = np.full(5, np.inf)
        departures[3] = 0.0
        heard = [(-shot_to_departure_s, 4)]
        for plate, dep in zip(order[1:], dep_after_first):
            departures[plate - 1] = dep
            heard.append((dep - true_delay + rng.uniform(-jitter_s, jitter_s), plate))
        x = integrate_trial(departures, ramp, params, t)
        angles = x[:, [0, 2]] + rng.normal(0.0, noise_rad, size=(n_frames, 2))
        n_out = int(round(outlier_fraction * n_frames))
        outlier_rows[name] = []
        if n_out:
            rows = rng.choice(n_frames, size=n_out, replace=False)
            angles[rows] += rng.choice([-1, 1], size=(n_out, 2)) * rng.uniform(0.15, 0.8, size=(n_out, 2))
            outlier_rows[name] = sorted(int(r) for r in rows)
        n_gap = int(round(gap_fraction * n_frames))
        while n_gap > 0:
            length = int(min(n_gap, rng.integers(2, 9)))
            start = int(rng.integers(1, n_frames - length))
            angles[start : start + length] = np.nan
            n_gap -= length
        with open(folder / f"{name}.csv", "w") as fh:
            fh.write("t,theta1,theta2\n")
            for ti, (a1, a2) in zip(t, angles):
                fh.write(f"{ti:.6f},{'' if np.isnan(a1) else f'{a1:.6f}'},{'' if np.isnan(a2) else f'{a2:.6f}'}\n")
        with open(folder / f"{name}.events.csv", "w") as fh:
            fh.write("t,plate\n")
            for th, plate in heard:
                fh.write(f"{th:.4f},{plate}\n")
    meta = {"fps": float(fps), "shot_to_departure_s": float(shot_to_departure_s), "parameters": nominal, "trials": names}
    (folder / "dataset.yaml").write_text(yaml.safe_dump(meta, sort_keys=False))
    return {"cause": cause, "values": values, "seed": seed, "fps": fps, "noise_rad": noise_rad, "outlier_rows": outlier_rows}
