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


def accuracy_table(
    sequences: dict[str, list[tuple[float, int]]] | None = None,
    rates_hz: tuple[float, ...] = (60.0, 120.0, 240.0, 600.0),
    t_end: float = 5.0,
    fps_out: float = 100.0,
) -> list[dict[str, object]]:
    """RMS error (rad, theta1 and theta2 pooled) of each integrator, step and event timing
    against :func:`solve_reference`, over [0, t_end] sampled at fps_out."""
    from .sweeps import FIG11_KNIFE_EDGE_SHOTS, outcomes

    if sequences is None:
        sequences = {
            "reference 4,1,5,2,3": [(-0.1, 4), (0.38, 1), (0.8, 5), (1.27, 2), (1.71, 3)],
            "Fig. 11 knife edge 4,3,2": list(FIG11_KNIFE_EDGE_SHOTS),
        }
    params = dynamics.StarParams()
    t = np.arange(int(round(t_end * fps_out)) + 1) / fps_out
    rows = []
    for name, shots in sequences.items():
        dep = dynamics.departure_times(shots, float(params.shot_to_departure_s))
        ref = solve_reference(t, dep, params)
        turns_ref = int(outcomes(ref[None], t, dep[None])["turns_over_top"][0])
        for method in ("heun", "rk4"):
            for hz in rates_hz:
                for timing in ("exact", "frame"):
                    sched = dynamics.PlateSchedule(dep[None], np.zeros(1))
                    x = dynamics.simulate(t, sched, params, method=method, dt=1.0 / hz, event_timing=timing, on_diverge="nan")[0]
                    turns = int(outcomes(x[None], t, dep[None])["turns_over_top"][0])
                    rows.append({"sequence": name, "method": method, "rate_hz": hz, "timing": timing,
                                 "rms_rad": rms(x, ref), "same_outcome": turns == turns_ref})
    return rows


if __name__ == "__main__":  # python -m deathstar.reference: print the README's accuracy table
    rows = accuracy_table()
    for seq in dict.fromkeys(r["sequence"] for r in rows):
        print(f"\n{seq} (RMS rad over 5 s vs DOP853 rtol 1e-11; * = outcome differs from the reference)")
        print("| method | timing | " + " | ".join(f"{int(h)} Hz" for h in (60, 120, 240, 600)) + " |")
        print("|---|---|" + "---|" * 4)
        for method in ("heun", "rk4"):
            for timing in ("exact", "frame"):
                cells = [r for r in rows if r["sequence"] == seq and r["method"] == method and r["timing"] == timing]
                print(f"| {method} | {timing} | " + " | ".join(f"{r['rms_rad']:.1e}{'' if r['same_outcome'] else ' *'}" for r in cells) + " |")
