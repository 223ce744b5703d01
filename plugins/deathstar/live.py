"""One Death Star trial integrated incrementally, as the real-time target needs it.

:class:`LiveStar` advances on exactly the step grid of
:func:`deathstar.integrate.simulate` (steps of ``dt`` from t = 0, each split at
a mass-change time) with the compiled single-trial step
(:func:`deathstar.compiled.step_c`, the step the batch loop takes too), so a live trial and an offline
simulation of the same departures agree to round-off. Departures may be
scheduled while the trial runs: the integrator runs at most one step ahead
of the last time shown, and a departure that falls inside that look-ahead
rewinds to the sub-step before it and re-integrates, so it still lands
exactly on its time.

Every sub-step boundary is kept in a ring buffer (the state history); a
state at any past time is a cubic Hermite interpolation of the angles
(their derivatives, the angular velocities, are part of the state) between
the bracketing boundaries. This is what latency-compensated hit tests use.

The sub-step loop here is Python, not the compiled batch loop: the live
trial advances a few steps per frame and can rewind when a departure is
scheduled, so it keeps every boundary in the history; one compiled step
from Python (compiled.step_live) costs ~2 us, a 60 Hz frame ~15 us, 0.1 % of
its budget (bench_dynamics --baseline).
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import step_live
from .eom import N_PLATES, REST_STATE
from .params import StarParams, param_vector
from .schedule import PlateSchedule, mass_fraction
from .stepping import DEFAULT_DT, DEFAULT_INTEGRATOR, EPS_T, METHOD_CODES, Diverged, hermite_weights


class LiveStar:
    def __init__(
        self,
        params: StarParams,
        x0: np.ndarray | None = None,
        method: str = DEFAULT_INTEGRATOR,
        dt: float | None = None,
        history_s: float = 5.0,
    ) -> None:
        if method not in METHOD_CODES:
            raise ValueError(f"unknown integrator {method!r}; valid: {sorted(METHOD_CODES)}")
        self.method = method
        self.dt = float(DEFAULT_DT[method] if dt is None else dt)
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"step dt must be a positive finite number of seconds, got {dt!r}")
        self.params = params
        self.prm = np.ascontiguousarray(param_vector(params).reshape(-1, 1))  # one trial's column, as compiled.step_live takes it
        self.m_plate = float(params.m_plate)
        self.ramp = float(params.departure_time)
        self._schedule = PlateSchedule(np.full((1, N_PLATES), np.inf), np.array([self.ramp]))
        self.departures = self._schedule.departures[0]  # a view: (5,) departure start times
        self._bps: list[float] = []
        x0 = REST_STATE if x0 is None else np.asarray(x0, dtype=float)
        # Ring buffer of sub-step boundaries: time, state, index k of the grid step
        # the next sub-step belongs to (its end is at most (k + 1) dt).
        self._cap = max(64, int(2 * history_s / min(self.dt, 1.0 / 60.0)) + 64)
        self._T = np.empty(self._cap)
        self._X = np.empty((self._cap, 4))
        self._K = np.empty(self._cap, dtype=np.int64)
        self._n = 0
        self._push(0.0, x0, 0)
        self.t_shown = 0.0  # latest time handed to advance(); the past is fixed before it

    # -- history -------------------------------------------------------------
    def _push(self, t: float, x: np.ndarray, k: int) -> None:
        if self._n == self._cap:  # drop the older half; amortised O(1)
            keep = self._cap // 2
            self._T[:keep] = self._T[self._n - keep : self._n]
            self._X[:keep] = self._X[self._n - keep : self._n]
            self._K[:keep] = self._K[self._n - keep : self._n]
            self._n = keep
        self._T[self._n] = t
        self._X[self._n] = x
        self._K[self._n] = k
        self._n += 1

    @property
    def t_int(self) -> float:
        """Time the integrator has reached (at most one step past ``t_shown``)."""
        return float(self._T[self._n - 1])

    @property
    def oldest_t(self) -> float:
        return float(self._T[0])

    # -- integration -----------------------------------------------------------
    def _update_breakpoints(self) -> None:
        self._bps = [float(b) for b in self._schedule.breakpoints()[0] if math.isfinite(b)]

    def _next_breakpoint(self, t: float) -> float:
        for b in self._bps:  # at most 10, sorted
            if b > t:
                return b
        return math.inf

    def _integrate_to(self, t_target: float) -> None:
        """Sub-step until the integrator reaches or passes t_target (on the grid)."""
        code = METHOD_CODES[self.method]
        while self.t_int < t_target - EPS_T:
            i = self._n - 1
            t, k = float(self._T[i]), int(self._K[i])
            t_next = (k + 1) * self.dt
            stop = min(self._next_breakpoint(t), t_next)
            x = self._X[i]
            new = step_live(float(x[0]), float(x[1]), float(x[2]), float(x[3]), t, stop - t, self._schedule.departures, self.ramp, self.prm, code)
            if not all(map(math.isfinite, new)):
                raise Diverged(
                    f"Death Star state became non-finite at t = {stop:.4f} s; "
                    f"use a smaller step than dt = {self.dt:g} s or check the parameters"
                )
            self._push(stop, new, k + 1 if stop >= t_next else k)

    def advance(self, t: float) -> None:
        """Make the state at time ``t`` (non-decreasing) available."""
        t = float(t)
        if t < self.t_shown - EPS_T:
            raise ValueError(f"time went backwards: advance({t}) after advance({self.t_shown})")
        self._integrate_to(t)
        self.t_shown = max(self.t_shown, t)

    def schedule_departure(self, plate: int, t_dep: float) -> float:
        """Plate ``plate`` (1..5) starts leaving at ``max(t_dep, t_shown)``; returns that time.

        The past already shown cannot change; a departure in the integrator's
        look-ahead rewinds it to the last sub-step boundary before the departure.
        """
        if not 1 <= plate <= N_PLATES:
            raise ValueError(f"plate number {plate} outside 1..{N_PLATES}")
        if math.isfinite(self.departures[plate - 1]):
            return float(self.departures[plate - 1])
        when = max(float(t_dep), self.t_shown, 0.0)
        if when < self.t_int:
            keep = int(np.searchsorted(self._T[: self._n], when, side="right"))  # boundaries <= when stay
            self._n = max(keep, 1)
        self.departures[plate - 1] = when
        self._update_breakpoints()
        self._integrate_to(self.t_shown)
        return when

    # -- queries -------------------------------------------------------------
    def state_at(self, t: float) -> np.ndarray:
        """State (4,) at time t, interpolated from the history.

        Times before the oldest kept boundary give the oldest state; times after
        the integrator give its newest state.
        """
        n = self._n
        T = self._T[:n]
        if t <= T[0]:
            return self._X[0].copy()
        if t >= T[n - 1]:
            return self._X[n - 1].copy()
        j = int(np.searchsorted(T, t, side="right"))  # T[j-1] <= t < T[j]
        t0, t1 = T[j - 1], T[j]
        x0, x1 = self._X[j - 1], self._X[j]
        h = t1 - t0
        if h <= 0:
            return x1.copy()
        s = (t - t0) / h
        w0, w0d, w1, w1d = hermite_weights(s, h)
        out = np.empty(4)
        for a, w in ((0, 1), (2, 3)):  # angle with its exact derivative at both ends
            out[a] = w0 * x0[a] + w0d * x0[w] + w1 * x1[a] + w1d * x1[w]
        out[1] = x0[1] + s * (x1[1] - x0[1])
        out[3] = x0[3] + s * (x1[3] - x0[3])
        return out

    def masses_at(self, t: float) -> np.ndarray:
        """Plate masses (5,) at time t (a departure at t has already happened).

        The scalar rule (schedule.mass_fraction) per plate: the same floats as
        PlateSchedule.masses, without its ~20 us of array set-up, called three times a frame.
        """
        t = float(t)
        m, ramp = self.m_plate, self.ramp
        return np.array([m * mass_fraction(t, t, float(d), ramp) for d in self.departures])
