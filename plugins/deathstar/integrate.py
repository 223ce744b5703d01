"""simulate(): N Death Star trials on one step grid, compiled or as the numpy reference.

Both paths take the same steps: the grid k*dt from t = 0, each step split
at every mass-change time of its trial (deathstar.schedule), the schemes of
deathstar.stepping, samples between step ends by Hermite interpolation. The
numpy loop below is the reference (vectorised across trials, one numpy call
per operation); deathstar.compiled is the same loop compiled (blocks of
trials in lockstep). The two are separate code because numba compiles
scalar loops, not these whole-array operations, and the numpy loop run as
Python per trial would be ~1000x slower: they agree to round-off
(tests/deathstar/test_physics.py, test_batch_lockstep.py).
"""

from __future__ import annotations

import math
from typing import Iterable

import numpy as np

from . import compiled
from .eom import REST_STATE, derivative
from .params import StarParams
from .schedule import PlateSchedule, departure_times
from .stepping import DEFAULT_DT, DEFAULT_INTEGRATOR, EPS_T, INTEGRATORS, METHOD_CODES, Diverged, hermite_weights


def simulate(
    t_out: np.ndarray,
    schedule: PlateSchedule,
    params: StarParams,
    x0: np.ndarray | None = None,
    method: str = DEFAULT_INTEGRATOR,
    dt: float | None = None,
    event_timing: str = "exact",
    on_diverge: str = "raise",
    backend: str = "auto",
) -> np.ndarray:
    """Integrate N trials from x0 (N,4) (default: rest) and sample at t_out (M,).

    The step grid is k*dt from t = 0; a step that contains a departure (or a
    ramp end) is split there, so mass changes land exactly on their times
    ("exact"). ``event_timing="frame"`` instead moves each change to the next
    grid point, as the paper's 60 Hz simulator did. Samples between grid
    points use cubic Hermite interpolation within the sub-step, which leaves
    the integration scheme itself untouched.

    Returns states (N, M, 4). Non-finite states raise :class:`Diverged`
    (``on_diverge="raise"``) or are left as NaN for that trial ("nan").

    ``backend``: "compiled" (numba, parallel over trials), "numpy" (the
    vectorised loop) or "auto" (compiled when numba is installed). Both run
    the same kernel and the same step grid; they agree to round-off.
    """
    if method not in INTEGRATORS:
        raise ValueError(f"unknown integrator {method!r}; valid: {sorted(INTEGRATORS)}")
    dt = float(DEFAULT_DT[method] if dt is None else dt)
    if not (dt > 0 and math.isfinite(dt)):
        raise ValueError(f"step dt must be a positive finite number of seconds, got {dt!r}")
    t_out = np.ascontiguousarray(t_out, dtype=float)
    if t_out.ndim != 1 or t_out.size == 0 or np.any(np.diff(t_out) < 0) or t_out[0] < 0:
        raise ValueError("t_out must be a non-empty, non-decreasing array of times >= 0")
    n = schedule.n
    p = params.broadcast(n)
    x = np.tile(REST_STATE, (n, 1)) if x0 is None else np.array(np.broadcast_to(x0, (n, 4)), dtype=float)
    if event_timing == "frame":
        dep = np.where(np.isfinite(schedule.departures), np.ceil(schedule.departures / dt - 1e-9) * dt, np.inf)
        schedule = PlateSchedule(dep, schedule.ramp)
    elif event_timing != "exact":
        raise ValueError(f"event_timing must be 'exact' or 'frame', got {event_timing!r}")
    if backend not in ("auto", "compiled", "numpy"):
        raise ValueError(f"backend must be 'auto', 'compiled' or 'numpy', got {backend!r}")
    if backend == "compiled" or (backend == "auto" and compiled.HAVE_NUMBA):
        out, ok = compiled.simulate_compiled(t_out, schedule, p, x, METHOD_CODES[method], dt)
        if not ok.all() and on_diverge == "raise":
            raise Diverged(
                f"state became non-finite (trial(s) {np.flatnonzero(~ok)[:5].tolist()}); "
                f"try a smaller step than dt = {dt:g} s or check the parameters"
            )
        return out
    return _simulate_numpy(t_out, schedule, p, x, method, dt, on_diverge)


def _simulate_numpy(t_out, schedule, p, x, method, dt, on_diverge):
    """The reference loop: every trial at once, one numpy operation at a time."""
    n = schedule.n
    bps = schedule.breakpoints()
    ptr = (bps <= 0.0).sum(axis=1)  # breakpoints at or before t = 0 have happened
    bps = np.concatenate([bps, np.full((n, 1), np.inf)], axis=1)
    rows = np.arange(n)
    out = np.full((n, t_out.size, 4), np.nan)
    j0 = int(np.searchsorted(t_out, 0.0, side="right"))  # samples at t = 0 are the initial state
    out[:, :j0] = x[:, None, :]
    n_steps = int(math.ceil(float(t_out[-1]) / dt - 1e-9))
    t = np.zeros(n)
    for k in range(n_steps):
        t_next = (k + 1) * dt
        j1 = int(np.searchsorted(t_out, t_next + EPS_T, side="right"))  # samples in (t_k, t_next]
        while True:
            stop = np.minimum(bps[rows, ptr], t_next)
            h = stop - t
            if not np.any(h > 0):
                break
            f = _rhs(schedule, p, t + 0.5 * h)
            x_new, f0 = INTEGRATORS[method](f, x, t, h)
            _sample_substep(out, t_out[j0:j1], j0, t, stop, x, f0, x_new, f)
            x, t = x_new, stop
            while np.any(reached := (bps[rows, ptr] <= t) & np.isfinite(bps[rows, ptr])):
                ptr = ptr + reached
            if np.all(t >= t_next):
                break
        j0 = j1
        if not np.all(np.isfinite(x)):
            bad = ~np.all(np.isfinite(x), axis=1)
            if on_diverge == "raise":
                raise Diverged(
                    f"state became non-finite by t = {t_next:.4f} s (trial(s) {np.flatnonzero(bad)[:5].tolist()}); "
                    f"try a smaller step than dt = {dt:g} s or check the parameters"
                )
            x[bad] = np.nan
        if j0 >= t_out.size:
            break
    return out


def _rhs(schedule, p, t_mid):
    """dx/dt within one sub-step: instant drops are decided at its midpoint t_mid."""
    return lambda xs, t_stage: derivative(xs, schedule.masses(p.m_plate, t_stage, t_mid), p)


def _sample_substep(out, t_samples, j0, t, stop, x, f0, x_new, f):
    """Fill out[:, j0 + j] for the samples that fall in each trial's sub-step (t, stop]."""
    f1 = None
    h = stop - t
    for j, s_time in enumerate(t_samples, start=j0):
        inside = (t < s_time - EPS_T) & (s_time <= stop + EPS_T)
        if not inside.any():
            continue
        on_end = np.abs(stop - s_time) <= EPS_T
        if np.all(on_end[inside]):
            out[inside, j] = x_new[inside]
            continue
        if f1 is None:
            f1 = f(x_new, stop)
        frac = np.clip((s_time - t) / np.where(h > 0, h, 1.0), 0.0, 1.0)
        w0, w0d, w1, w1d = hermite_weights(frac[:, None], h[:, None])
        val = np.where(on_end[:, None], x_new, w0 * x + w0d * f0 + w1 * x_new + w1d * f1)
        out[inside, j] = val[inside]


def simulate_events(
    shots: Iterable[tuple[float, int]],
    t_out: np.ndarray,
    params: StarParams | None = None,
    method: str = DEFAULT_INTEGRATOR,
    dt: float | None = None,
    event_timing: str = "exact",
) -> np.ndarray:
    """One trial from heard shots ``(t, plate)`` (measured-data convention). Returns (M, 4)."""
    params = params or StarParams()
    dep = departure_times(shots, float(params.shot_to_departure_s))
    sched = PlateSchedule(dep[None, :], np.array([float(params.departure_time)]))
    return simulate(t_out, sched, params, method=method, dt=dt, event_timing=event_timing)[0]
