"""Test-only generator of measured datasets with hidden effects, independent of the fitting code.

Its own equations and its own integration: the Death Star is written here as
point masses (star centre, five plates) plus the star's own inertia and the
optional hinge-arm rod, M(q) q'' = Q - sum_j m_j J_j^T (dJ_j/dt q') - dV/dq,
with each body's Jacobian J_j of its position written out by hand. This is
a different route to the paper's Lagrangian than deathstar.dynamics' plate
sums (P0..P4); it is the one sanctioned independent copy, for verification
only. scipy's DOP853 (rtol 1e-9) integrates it piecewise between mass-change
times. Hidden effects follow docs/spec/measured-data.md literally: the
named causes' definitions, the library terms' forms, and the observation
terms applied to the measurement.

    truth = make_dataset(tmp / "ds", effects={"tau_c1": 0.4, ("quadratic_drag", "theta1"): 0.05}, seed=3)
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping

import numpy as np
import yaml
from scipy.integrate import solve_ivp

TABLE1 = {"L1": 0.73, "L2": 0.80, "b1": 1.03, "b2": 1.03, "m_st": 24.45, "m_plate": 2.50, "J_st": 1.26, "g": 9.81}
NOMINAL_DELAY = 0.1
ALPHA = 2 * math.pi / 5
EPS = 0.01  # rad/s, the spec's Coulomb smoothing
NAMED = {"tau_c1", "tau_c2", "departure_time", "arm_mass", "delay", "b1", "b2"}


def _force_terms(w1: float, w2: float, terms: Mapping[tuple[str, str], float]) -> tuple[float, float]:
    """Library force terms of the spec's table, literally."""
    q1 = q2 = 0.0
    w = w1 - w2
    for (form, coord), c in terms.items():
        if form == "viscous":
            f = c * (w1 if coord == "theta1" else w2)
        elif form == "coulomb":
            f = c * math.tanh((w1 if coord == "theta1" else w2) / EPS)
        elif form == "quadratic_drag":
            v = w1 if coord == "theta1" else w2
            f = c * v * abs(v)
        elif form.startswith("bearing_"):
            f = c * {"bearing_viscous": w, "bearing_coulomb": math.tanh(w / EPS), "bearing_quadratic_drag": w * abs(w)}[form]
            q1, q2 = q1 - f, q2 + f
            continue
        else:
            continue  # observation terms act on the measurement
        if coord == "theta1":
            q1 -= f
        else:
            q2 -= f
    return q1, q2


def rhs(t: float, x: np.ndarray, p: Mapping[str, float], masses_at, terms) -> list[float]:
    th1, w1, th2, w2 = x
    L1, L2, g = p["L1"], p["L2"], p["g"]
    m_arm = p.get("arm_mass", 0.0)
    s2, c2 = math.sin(th2), math.cos(th2)
    # star centre: position (-L2 c2, -L2 s2); columns d/dth1, d/dth2; velocity-product acceleration
    J_s = np.array([[0.0, L2 * s2], [0.0, -L2 * c2]])
    h_s = np.array([L2 * c2 * w2 * w2, L2 * s2 * w2 * w2])
    M = np.array([[p["J_st"], 0.0], [0.0, m_arm * L2 * L2 / 3.0]]) + p["m_st"] * J_s.T @ J_s
    F = -p["m_st"] * J_s.T @ h_s
    dVdq = np.array([0.0, -p["m_st"] * g * L2 * c2 - m_arm * g * (L2 / 2.0) * c2])
    for i, m in enumerate(masses_at(t)):
        if m <= 0.0:
            continue
        phi = th1 + i * ALPHA
        sp, cp = math.sin(phi), math.cos(phi)
        J = np.array([[-L1 * cp, L2 * s2], [-L1 * sp, -L2 * c2]])  # plate at star + L1 (-sin phi, cos phi)
        h = h_s + np.array([L1 * sp * w1 * w1, -L1 * cp * w1 * w1])
        M += m * J.T @ J
        F -= m * J.T @ h
        dVdq += m * g * J[1]  # dV/dq = m g dy/dq
    eq1, eq2 = _force_terms(w1, w2, terms)
    Q1 = -p["b1"] * w1 - p.get("tau_c1", 0.0) * math.tanh(w1 / EPS) + eq1
    Q2 = -(p["b1"] + p["b2"]) * w2 - p.get("tau_c2", 0.0) * math.tanh(w2 / EPS) + eq2
    a = np.linalg.solve(M, F - dVdq + np.array([Q1, Q2]))
    return [w1, a[0], w2, a[1]]


def integrate(departures: np.ndarray, ramp: float, p: Mapping[str, float], terms, t_eval: np.ndarray) -> np.ndarray:
    """(theta1, theta2) at sorted t_eval (rest before t = 0), piecewise DOP853 between mass changes."""
    m0 = p["m_plate"]

    def masses_at(t):
        if ramp > 0:
            return [m0 * min(max((d + ramp - t) / ramp, 0.0), 1.0) if math.isfinite(d) else m0 for d in departures]
        return [0.0 if t >= d else m0 for d in departures]

    out = np.tile([0.0, math.pi / 2], (t_eval.size, 1))
    x = np.array([0.0, 0.0, math.pi / 2, 0.0])
    cuts = sorted({float(c) for d in departures if math.isfinite(d) for c in ([d, d + ramp] if ramp > 0 else [d]) if 0 < c < t_eval[-1]})
    edges = [0.0, *cuts, float(max(t_eval[-1], 0.0))]
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        frozen = masses_at(0.5 * (a + b))
        seg_masses = masses_at if ramp > 0 else (lambda t, _m=frozen: _m)  # instant drops: constant within a piece
        sol = solve_ivp(rhs, (a, b), x, method="DOP853", rtol=1e-9, atol=1e-11, dense_output=True, args=(p, seg_masses, terms))
        if not sol.success:
            raise RuntimeError(f"reference integration failed on [{a}, {b}]: {sol.message}")
        inside = (t_eval >= a) & (t_eval <= b)
        if inside.any():
            out[inside] = sol.sol(t_eval[inside])[[0, 2]].T
        x = sol.y[:, -1]
    return out


def _shots(rng: np.random.Generator) -> list[tuple[float, int]]:
    """Plate 4 first (heard at -0.1 s by the convention), the others 0.35-0.75 s apart, random order."""
    order = [int(x) for x in rng.permutation([1, 2, 3, 5])]
    t, out = -NOMINAL_DELAY, [(-NOMINAL_DELAY, 4)]
    for plate in order:
        t += float(rng.uniform(0.35, 0.75))
        out.append((t, plate))
    return out


def make_dataset(path: str | Path, effects: Mapping[Any, float] | None = None, n_trials: int = 4, duration: float = 8.0, fps: float = 60.0,
                 noise: float = 0.01, outliers: float = 0.015, gaps: float = 0.02, jitter_s: float = 0.004, seed: int = 0) -> dict:
    """Write a dataset (spec format) with the hidden ``effects``; return the truth (keep it away from the fit).

    ``effects``: named-cause parameters by name (tau_c1, departure_time, delay, b1, ...) and library
    terms by (form, coordinate) -> coefficient, e.g. ("angle_offset", "theta1"), ("time_offset", "")."""
    effects = dict(effects or {})
    rng = np.random.default_rng(seed)
    p = dict(TABLE1)
    named = {k: v for k, v in effects.items() if isinstance(k, str)}
    unknown = set(named) - NAMED
    if unknown:
        raise ValueError(f"unknown effect(s) {sorted(unknown)}; valid: {sorted(NAMED)} or (form, coordinate) terms")
    p.update({k: v for k, v in named.items() if k not in ("delay", "departure_time")})
    terms = {k: v for k, v in effects.items() if isinstance(k, tuple)}
    delay = named.get("delay", NOMINAL_DELAY)
    ramp = named.get("departure_time", 0.0)
    off1, off2 = terms.get(("angle_offset", "theta1"), 0.0), terms.get(("angle_offset", "theta2"), 0.0)
    t_off = terms.get(("time_offset", ""), 0.0)
    path = Path(path)
    path.mkdir(parents=True, exist_ok=True)
    names = []
    n = int(math.floor(duration * fps)) + 1
    t = np.arange(n) / fps
    for k in range(n_trials):
        shots = _shots(rng)
        dep = np.full(5, np.inf)
        for j, (th, plate) in enumerate(shots):
            dep[plate - 1] = 0.0 if j == 0 else th + delay
        angles = integrate(dep, ramp, p, terms, t - t_off)  # measured theta(t) = model theta(t - c), rest before the start
        y = angles + np.array([off1, off2]) + rng.normal(0.0, noise, angles.shape)
        bad = rng.random(y.shape) < outliers
        y[bad] += rng.choice([-1, 1], bad.sum()) * rng.uniform(0.2, 1.0, bad.sum())
        for _ in range(int(gaps * n / 3)):
            a = int(rng.integers(0, n - 3))
            y[a : a + int(rng.integers(1, 4)), int(rng.integers(0, 2))] = np.nan
        name = f"trial{k + 1:02d}"
        names.append(name)
        with (path / f"{name}.csv").open("w") as fh:
            fh.write("t,theta1,theta2\n")
            for ti, (a1, a2) in zip(t, y):
                fh.write(f"{ti:.6f},{'' if np.isnan(a1) else f'{a1:.6f}'},{'' if np.isnan(a2) else f'{a2:.6f}'}\n")
        heard = [(th if j == 0 else th + float(rng.normal(0.0, jitter_s)), plate) for j, (th, plate) in enumerate(shots)]
        with (path / f"{name}.events.csv").open("w") as fh:
            fh.write("t,plate\n" + "".join(f"{th:.6f},{plate}\n" for th, plate in heard))
    (path / "dataset.yaml").write_text(yaml.safe_dump({"fps": float(fps), "shot_to_departure_s": NOMINAL_DELAY, "parameters": dict(TABLE1), "trials": names}))
    return {"effects": effects, "noise": noise, "fps": fps, "n_trials": n_trials}
