"""Minimum-jerk point-to-point movements (Flash & Hogan 1985).

The position along a straight swing of amplitude A and duration T is

    x(t) = x0 + A s(tau),   s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5,   tau = t / T

which has zero velocity and acceleration at both ends and a bell-shaped
speed profile whose peak, at tau = 1/2, is 1.875 A / T. Vectorised over t.
"""

from __future__ import annotations

import numpy as np

PEAK_SPEED_FACTOR = 1.875  # peak speed = 1.875 * amplitude / duration


def _tau(t, duration: float) -> np.ndarray:
    if not duration > 0:
        raise ValueError(f"minimum-jerk duration must be > 0 s, got {duration!r}")
    return np.clip(np.asarray(t, dtype=float) / duration, 0.0, 1.0)


def progress(t, duration: float) -> np.ndarray:
    """Fraction s(tau) of the swing completed at time t (0 before, 1 after)."""
    tau = _tau(t, duration)
    return tau**3 * (10.0 + tau * (-15.0 + 6.0 * tau))


def speed_factor(t, duration: float) -> np.ndarray:
    """ds/dt: multiply by the amplitude to get the speed (0 outside the swing)."""
    tau = _tau(t, duration)
    return 30.0 * tau**2 * (1.0 - tau) ** 2 / duration


def point(start, end, t, duration: float) -> np.ndarray:
    """Position(s) between 2-D points ``start`` and ``end`` at time(s) ``t``: shape (..., 2)."""
    start = np.asarray(start, dtype=float)
    end = np.asarray(end, dtype=float)
    s = progress(t, duration)
    return start + np.multiply.outer(s, end - start)
