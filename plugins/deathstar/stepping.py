"""Integration schemes and the one interpolation rule, shared by every integrator.

The numpy reference integrator (deathstar.integrate) uses :func:`rk4` and
:func:`heun` on (N, 4) arrays; the compiled paths (deathstar.compiled) write
the same two schemes on scalars, because numba cannot take the closures
these take (see the note there). Samples between step boundaries are cubic
Hermite interpolations with :func:`hermite_weights`, everywhere: the numpy
and compiled integrators and the real-time state history (deathstar.live).
"""

from __future__ import annotations

METHOD_CODES = {"rk4": 0, "heun": 1}  # the compiled paths take the method as this code
# rk4 at 1/240 s is ~5e-10 rad RMS from the DOP853 reference over 5 s (1/60 s: ~1e-7).
DEFAULT_DT = {"rk4": 1.0 / 240.0, "heun": 1.0 / 60.0}
DEFAULT_INTEGRATOR = "rk4"
EPS_T = 1e-12  # s: times closer than this are the same instant (a sample on a step end)


class Diverged(RuntimeError):
    """The state became non-finite: the step is too large or a parameter is unphysical."""


def heun(f, x, t, h):
    """One Heun step (paper Eq. 17) of f(x, t) for states x (N, 4), steps h (N,); returns (x_new, f(x, t))."""
    k1 = f(x, t)
    k2 = f(x + h[:, None] * k1, t + h)
    return x + 0.5 * h[:, None] * (k1 + k2), k1


def rk4(f, x, t, h):
    """One classical Runge-Kutta step, as :func:`heun`."""
    hh = h[:, None]
    k1 = f(x, t)
    k2 = f(x + 0.5 * hh * k1, t + 0.5 * h)
    k3 = f(x + 0.5 * hh * k2, t + 0.5 * h)
    k4 = f(x + hh * k3, t + h)
    return x + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), k1


INTEGRATORS = {"rk4": rk4, "heun": heun}


def hermite_weights(s, h):
    """Cubic Hermite weights (w0, w0', w1, w1') at fraction s of an interval of length h.

    The value at s is ``w0 x0 + w0' x0' + w1 x1 + w1' x1'`` from the values
    and derivatives at both ends (the derivative weights include h). Plain
    arithmetic: floats in compiled code, arrays on the numpy path.
    """
    s2 = s * s
    s3 = s2 * s
    return 2 * s3 - 3 * s2 + 1, (s3 - 2 * s2 + s) * h, -2 * s3 + 3 * s2, (s3 - s2) * h
