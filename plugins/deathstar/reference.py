"""Tight-tolerance reference solutions, to measure the fixed-step integrators against.

scipy's DOP853 (rtol 1e-11, atol 1e-13 by default) integrates the same
right-hand side (:func:`deathstar.dynamics.derivative`) piecewise between
mass-change times, so every departure is exact and no step straddles a
discontinuity. This checks the *integration*; the EOM themselves are
checked against a symbolic derivation in tests/deathstar.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from . import dynamics


def solve_reference(
    t_out: np.ndarray,
    departures: np.ndarray,
    params: dynamics.StarParams | None = None,
    x0: np.ndarray | None = None,
    rtol: float = 1e-11,
    atol: float = 1e-13,
) -> np.ndarray:
    """States (M, 4) at t_out for one trial with instant departures (5,) (inf = never)."""
    params = params or dynamics.StarParams()
    if float(params.departure_time) != 0.0:
        raise ValueError("solve_reference handles instant departures only (departure_time = 0)")
    t_out = np.asarray(t_out, dtype=float)
    departures = np.asarray(departures, dtype=float)
    x = (dynamics.REST_STATE if x0 is None else np.asarray(x0, dtype=float)).copy()
    cuts = sorted({float(d) for d in departures if 0.0 < d < t_out[-1]})
    edges = [0.0, *cuts, float(t_out[-1])]
    out = np.empty((t_out.size, 4))
    out[t_out <= 0.0] = x
    m_plate = float(params.m_plate)
    for a, b in zip(edges[:-1], edges[1:]):
        if b <= a:
            continue
        masses = np.where(departures > 0.5 * (a + b), m_plate, 0.0)[None, :]

        def f(_t, y, masses=masses):
            return dynamics.derivative(y[None, :], masses, params)[0]

        inside = (t_out > a) & (t_out <= b)
        t_eval = np.unique(np.append(t_out[inside], b))  # always end on b to carry the state on
        sol = solve_ivp(f, (a, b), x, method="DOP853", rtol=rtol, atol=atol, t_eval=t_eval)
        if not sol.success:
            raise RuntimeError(f"reference integration failed on [{a}, {b}]: {sol.message}")
        if inside.any():
            out[inside] = sol.y.T[np.searchsorted(t_eval, t_out[inside])]
        x = sol.y[:, -1].copy()
    return out


def rms(a: np.ndarray, b: np.ndarray) -> float:
    """RMS over theta1 and theta2 (columns 0 and 2 of states (M, 4)), pooled."""
    d = np.asarray(a)[..., [0, 2]] - np.asarray(b)[..., [0, 2]]
    return float(np.sqrt(np.mean(d**2)))
