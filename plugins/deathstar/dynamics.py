"""Equations of motion of the Death Star: a time-varying double pendulum.

This is the one set of equations the whole project uses: the real-time
target plugin, batch sweeps, `platform simulate` and the model-discrepancy
fits of `platform diagnose` all run the one kernel :func:`_accel_kernel`:
on numpy arrays (:func:`accelerations`, the vectorised :func:`simulate`
path) or compiled by numba (the default :func:`simulate` path: blocks of
trials in lockstep, vectorised across trials, parallel over blocks; and
:func:`substep`, the real-time step, on scalars). A single
trial is just N = 1; batch and single runs, and both paths, agree to
round-off.

Coordinates (paper Fig. 2, shared/spec/measured-data.md): hinge pivot at the
origin, x right, y up, alpha = 2 pi / 5,

    x_st = -L2 cos(th2)              y_st = -L2 sin(th2)
    x_i  = x_st - L1 sin(phi_i)      y_i  = y_st + L1 cos(phi_i),   phi_i = th1 + (i-1) alpha

Lagrangian (paper Eqs. 4-8, derived here, not transcribed from Eq. 14):

    T = 1/2 (J_st + L1^2 P0) th1'^2 + 1/2 L2^2 (P3 + m_arm/3) th2'^2 + L1 L2 P2 th1' th2'
    V = -g L2 sin(th2) (P3 + m_arm/2) + g L1 sum_i m_i cos(phi_i)

with P0 = sum m_i, P1 = sum m_i cos(phi_i - th2), P2 = sum m_i sin(phi_i - th2),
P3 = P0 + m_st, P4 = sum m_i sin(phi_i). Using dP2/dth1 = P1 and
dP2/dth2 = -P1, Lagrange's equations reduce to

    [J_st + L1^2 P0    L1 L2 P2          ] [th1'']   [Q1 + g L1 P4 + L1 L2 P1 th2'^2                    ]
    [L1 L2 P2          L2^2 (P3+m_arm/3) ] [th2''] = [Q2 + g L2 cos(th2) (P3 + m_arm/2) - L1 L2 P1 th1'^2]

Generalised forces (paper Eq. 3 as printed, plus the spec's Coulomb term):

    Q1 = -b1 th1' - tau_c1 tanh(th1' / eps)
    Q2 = -(b1 + b2) th2' - tau_c2 tanh(th2' / eps),   eps = 0.01 rad/s

Differences from the printed Eq. 14 (full list, checked term by term in
tests/deathstar/test_eq14_discrepancies.py; see plugins/deathstar/README.md):
the inertial coupling uses P1 where it must be P2; the velocity-product
terms read +P2 where they must be -P1; Eq. 13 gives dL/dth2 a +P2 th1' th2'
term that must be -P1 th1' th2'; the damping of the two rows is swapped
relative to Eq. 3 ((b1 + b2) on th1, b2 on th2); J_st is missing from the
"1 - P1^2/(P0 P3)" factor of both rows and from the th2 row's coupling
coefficient P1/(L1^2 P0); and the th2 row carries a stray "+ dL/dth1" term.
With dL/dth1 and dL/dth2 expanded, the velocity products collapse to the
single P1 th2'^2 and -P1 th1'^2 terms above.

A plate's mass changes at its departure time (shot heard + delay). With a
finite departure ramp the mass falls linearly; the departing mass leaves with
its own velocity, so no thrust term m_dot * q' appears (the instant drop is
the ramp's zero-length limit, and keeps velocities continuous).
"""

from __future__ import annotations

import math
import threading
import types
from dataclasses import dataclass, fields, replace
from typing import Any, Iterable, Mapping

import numpy as np

ALPHA = 2.0 * math.pi / 5.0
N_PLATES = 5
COULOMB_EPS = 0.01  # rad/s, fixed by shared/spec/measured-data.md

# Paper Table 1 plus the shot-to-departure delay of Section 3.
TABLE1 = {
    "L1": 0.73,
    "L2": 0.80,
    "b1": 1.03,
    "b2": 1.03,
    "m_st": 24.45,
    "m_plate": 2.50,
    "J_st": 1.26,
    "g": 9.81,
    "shot_to_departure_s": 0.1,
}


@dataclass(frozen=True)
class StarParams:
    """Physical parameters. Any field may be a float or an array of shape (N,).

    The last four fields are the named model extensions of the spec; their
    zero values give the paper's baseline model.
    """

    L1: Any = TABLE1["L1"]  # m, star arm length
    L2: Any = TABLE1["L2"]  # m, hinge arm length
    b1: Any = TABLE1["b1"]  # N m s, star bearing damping
    b2: Any = TABLE1["b2"]  # N m s, hinge bearing damping
    m_st: Any = TABLE1["m_st"]  # kg, star mass
    m_plate: Any = TABLE1["m_plate"]  # kg, each plate
    J_st: Any = TABLE1["J_st"]  # kg m^2, star inertia about its centre
    g: Any = TABLE1["g"]  # m/s^2
    shot_to_departure_s: Any = TABLE1["shot_to_departure_s"]  # s
    tau_c1: Any = 0.0  # N m, Coulomb friction, star bearing
    tau_c2: Any = 0.0  # N m, Coulomb friction, hinge bearing
    arm_mass: Any = 0.0  # kg, hinge arm as a uniform rod
    departure_time: Any = 0.0  # s, linear mass ramp length (0 = instant)

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None, **overrides: Any) -> "StarParams":
        merged = dict(values or {})
        merged.update(overrides)
        unknown = set(merged) - set(cls.names())
        if unknown:
            raise KeyError(f"unknown Death Star parameter(s) {sorted(unknown)}; valid: {list(cls.names())}")
        return cls(**merged)

    def with_(self, **changes: Any) -> "StarParams":
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return {n: getattr(self, n) for n in self.names()}

    def broadcast(self, n: int) -> "StarParams":
        """Every field as a float array of shape (n,)."""
        return StarParams(**{k: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for k, v in self.as_dict().items()})


# ---------------------------------------------------------------------------
# Kinematics
# ---------------------------------------------------------------------------


def plate_phases(theta1: np.ndarray) -> np.ndarray:
    """phi_i = theta1 + (i-1) alpha, shape (..., 5)."""
    return np.asarray(theta1)[..., None] + ALPHA * np.arange(N_PLATES)


def positions(theta1, theta2, L1=TABLE1["L1"], L2=TABLE1["L2"]):
    """Star centre (x, y) and plate centres (x (...,5), y (...,5)) in metres."""
    theta1 = np.asarray(theta1, dtype=float)
    theta2 = np.asarray(theta2, dtype=float)
    L1 = np.asarray(L1, dtype=float)
    L2 = np.asarray(L2, dtype=float)
    x_st = -L2 * np.cos(theta2)
    y_st = -L2 * np.sin(theta2)
    phi = plate_phases(theta1)
    x_p = x_st[..., None] - L1[..., None] * np.sin(phi) if L1.ndim else x_st[..., None] - L1 * np.sin(phi)
    y_p = y_st[..., None] + L1[..., None] * np.cos(phi) if L1.ndim else y_st[..., None] + L1 * np.cos(phi)
    return (x_st, y_st), (x_p, y_p)


# ---------------------------------------------------------------------------
# Dynamics
# ---------------------------------------------------------------------------

# cos/sin of each arm's offset (i-1) alpha: the plate sums then need only the
# trigonometry of theta1 and theta1 - theta2, not one cos/sin per plate.
_COS_K = np.cos(ALPHA * np.arange(N_PLATES))
_SIN_K = np.sin(ALPHA * np.arange(N_PLATES))


def _sums(theta1, theta2, masses):
    phi = plate_phases(theta1)
    rel = phi - np.asarray(theta2)[..., None]
    P0 = masses.sum(axis=-1)
    P1 = (masses * np.cos(rel)).sum(axis=-1)
    P2 = (masses * np.sin(rel)).sum(axis=-1)
    P4 = (masses * np.sin(phi)).sum(axis=-1)
    C = (masses * np.cos(phi)).sum(axis=-1)
    return P0, P1, P2, P4, C


def viscous_torques(w1, w2, b1, b2):
    """Damping as the paper's Eq. 3 is printed: Q1 = -b1 th1', Q2 = -(b1 + b2) th2'."""
    return -b1 * w1, -(b1 + b2) * w2


def coulomb_torques(w1, w2, tau_c1, tau_c2):
    """The spec's Coulomb friction, smoothed by tanh(omega / 0.01 rad/s)."""
    return -tau_c1 * np.tanh(w1 / COULOMB_EPS), -tau_c2 * np.tanh(w2 / COULOMB_EPS)


def generalised_forces(w1, w2, b1, b2, tau_c1, tau_c2):
    """Non-conservative torques (Q1, Q2) of the bearings."""
    v1, v2 = viscous_torques(w1, w2, b1, b2)
    c1, c2 = coulomb_torques(w1, w2, tau_c1, tau_c2)
    return v1 + c1, v2 + c2


def _accel_kernel(c1, s1, cd, sd, w1, w2, P0, A, B, Q1, Q2, L1, L2, m_st, J_st, g, arm_mass):
    """THE equations of motion: (theta1'', theta2'') given the torques Q1, Q2.

    The only place the EOM are written. Pure arithmetic on floats or numpy
    arrays, so the vectorised path (:func:`accelerations`) calls it on
    arrays and the compiled path (numba) on scalars. The angles enter only
    through c1, s1 = cos, sin(th1) and cd, sd = cos, sin(d), d = th1 - th2,
    so each path computes those four with its own trigonometry (numpy, libm,
    or the compiled batch path's polynomial :func:`_sincos_poly`). The plates
    enter only through P0 = sum m_i, A = sum m_i cos((i-1) alpha),
    B = sum m_i sin((i-1) alpha): P1 = cos(d) A - sin(d) B,
    P2 = sin(d) A + cos(d) B, P4 = sin(th1) A + cos(th1) B, and
    cos(th2) = cos(th1 - d). Four trigonometric values per evaluation instead
    of fifteen.
    """
    c2 = c1 * cd + s1 * sd
    P1 = cd * A - sd * B
    P2 = sd * A + cd * B
    P4 = s1 * A + c1 * B
    P3 = P0 + m_st
    L1L2 = L1 * L2
    M11 = J_st + L1 * L1 * P0
    M12 = L1L2 * P2
    M22 = L2 * L2 * (P3 + arm_mass / 3.0)
    r1 = Q1 + g * L1 * P4 + L1L2 * P1 * w2 * w2
    r2 = Q2 + g * L2 * c2 * (P3 + arm_mass / 2.0) - L1L2 * P1 * w1 * w1
    inv_det = 1.0 / (M11 * M22 - M12 * M12)
    return (M22 * r1 - M12 * r2) * inv_det, (M11 * r2 - M12 * r1) * inv_det


def accelerations(x: np.ndarray, masses: np.ndarray, p: StarParams) -> tuple[np.ndarray, np.ndarray]:
    """(theta1'', theta2'') for states x (N,4) = [th1, th1', th2, th2'] and masses (N,5)."""
    masses = np.asarray(masses, dtype=float)
    Q1, Q2 = generalised_forces(x[..., 1], x[..., 3], p.b1, p.b2, p.tau_c1, p.tau_c2)
    th1 = x[..., 0]
    d = th1 - x[..., 2]
    return _accel_kernel(
        np.cos(th1), np.sin(th1), np.cos(d), np.sin(d), x[..., 1], x[..., 3],
        masses.sum(axis=-1), masses @ _COS_K, masses @ _SIN_K, Q1, Q2,
        p.L1, p.L2, p.m_st, p.J_st, p.g, p.arm_mass,
    )


def derivative(x: np.ndarray, masses: np.ndarray, p: StarParams) -> np.ndarray:
    """dx/dt for states x (N,4)."""
    a1, a2 = accelerations(x, masses, p)
    return np.stack([x[..., 1], a1, x[..., 3], a2], axis=-1)


def energy(x: np.ndarray, masses: np.ndarray, p: StarParams) -> np.ndarray:
    """Total mechanical energy T + V (J), zero potential at the hinge pivot height."""
    th1, w1, th2, w2 = x[..., 0], x[..., 1], x[..., 2], x[..., 3]
    P0, P1, P2, P4, C = _sums(th1, th2, masses)
    P3 = P0 + p.m_st
    T = 0.5 * (p.J_st + p.L1**2 * P0) * w1**2 + 0.5 * p.L2**2 * (P3 + p.arm_mass / 3.0) * w2**2 + p.L1 * p.L2 * P2 * w1 * w2
    V = -p.g * p.L2 * np.sin(th2) * (P3 + p.arm_mass / 2.0) + p.g * p.L1 * C
    return T + V


REST_STATE = np.array([0.0, 0.0, math.pi / 2.0, 0.0])


# ---------------------------------------------------------------------------
# Plate schedule: when each plate's mass changes
# ---------------------------------------------------------------------------


@dataclass
class PlateSchedule:
    """Departure start times (N,5) (inf = never) and ramp lengths (N,) in seconds."""

    departures: np.ndarray
    ramp: np.ndarray

    @property
    def n(self) -> int:
        return self.departures.shape[0]

    def masses(self, m_plate: np.ndarray, t_stage: np.ndarray, t_mid: np.ndarray) -> np.ndarray:
        """Plate masses (N,5). Instant drops are decided at the sub-step midpoint,
        so a sub-step that ends exactly on a departure still uses the old mass."""
        ramp = self.ramp[:, None]
        dep = self.departures
        instant = (t_mid[:, None] < dep).astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ramped = np.clip((dep + ramp - t_stage[:, None]) / np.where(ramp > 0, ramp, 1.0), 0.0, 1.0)
        frac = np.where(ramp > 0, ramped, instant)
        return m_plate[:, None] * frac

    def breakpoints(self) -> np.ndarray:
        """Sorted times (N, K) where the right-hand side changes form; inf-padded."""
        ends = np.where(self.ramp[:, None] > 0, self.departures + self.ramp[:, None], np.inf)
        bps = np.concatenate([self.departures, ends], axis=1)
        return np.sort(bps, axis=1)


def departure_times(shots: Iterable[tuple[float, int]], delay: float, first_at_zero: bool = True) -> np.ndarray:
    """Departure time of each of the 5 plates from heard shots ``(t, plate)``.

    A plate leaves ``delay`` after its shot is heard. By the measured-data
    convention the first shot (plate 4) defines t = 0: it leaves at 0
    whatever the delay. Plates never shot get ``inf``.
    """
    dep = np.full(N_PLATES, np.inf)
    shots = sorted((float(t), int(pl)) for t, pl in shots)
    for k, (t, plate) in enumerate(shots):
        if not 1 <= plate <= N_PLATES:
            raise ValueError(f"plate number {plate} outside 1..{N_PLATES}")
        when = 0.0 if (k == 0 and first_at_zero) else t + delay
        if np.isfinite(dep[plate - 1]):
            raise ValueError(f"plate {plate} is shot twice (at {dep[plate - 1]:.4f} s and again)")
        dep[plate - 1] = when
    return dep


# ---------------------------------------------------------------------------
# Integrators
# ---------------------------------------------------------------------------


def _heun(f, x, t, h):
    k1 = f(x, t)
    k2 = f(x + h[:, None] * k1, t + h)
    return x + 0.5 * h[:, None] * (k1 + k2), k1


def _rk4(f, x, t, h):
    hh = h[:, None]
    k1 = f(x, t)
    k2 = f(x + 0.5 * hh * k1, t + 0.5 * h)
    k3 = f(x + 0.5 * hh * k2, t + 0.5 * h)
    k4 = f(x + hh * k3, t + h)
    return x + hh / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4), k1


INTEGRATORS = {"rk4": _rk4, "heun": _heun}
# rk4 at 1/240 s is ~5e-10 rad RMS from the DOP853 reference over 5 s (1/60 s: ~1e-7).
DEFAULT_DT = {"rk4": 1.0 / 240.0, "heun": 1.0 / 60.0}
DEFAULT_INTEGRATOR = "rk4"


class Diverged(RuntimeError):
    """The state became non-finite: the step is too large or a parameter is unphysical."""


def _hermite(x0, f0, x1, f1, h, s):
    """Cubic Hermite interpolation at fraction s in [0,1] of a step of length h (arrays (N,))."""
    s = s[:, None]
    hh = h[:, None]
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * x0 + h10 * hh * f0 + h01 * x1 + h11 * hh * f1


# ---------------------------------------------------------------------------
# Compiled path (numba): the same kernel, one trial per loop iteration
# ---------------------------------------------------------------------------
#
# A numpy call costs ~1 us whatever its size, so the vectorised loop above is
# dominated by Python overhead for small N and by memory traffic for large N.
# numba compiles _accel_kernel itself (no second copy of the EOM) into a
# per-trial loop, parallel over trials. Without numba everything falls back
# to the numpy path, with identical results to round-off.

try:  # pragma: no cover - exercised by whichever branch is installed
    import numba as _numba

    _njit = _numba.njit(cache=True, fastmath=False)
    _njit_parallel = _numba.njit(cache=True, parallel=True)
    _prange = _numba.prange
    HAVE_NUMBA = True
except ImportError:  # pragma: no cover
    HAVE_NUMBA = False

    def _njit(fn):
        return fn

    _njit_parallel = _njit
    _prange = range

# Order of the parameter vector handed to compiled code.
PARAM_VECTOR = ("L1", "L2", "b1", "b2", "m_st", "J_st", "g", "tau_c1", "tau_c2", "arm_mass", "m_plate")
METHOD_CODES = {"rk4": 0, "heun": 1}

_kernel_c = _njit(_accel_kernel)
_viscous_c = _njit(viscous_torques)
_coulomb_c = _njit(coulomb_torques)


def param_vector(p: StarParams) -> np.ndarray:
    """Parameters as float array (..., 11) in PARAM_VECTOR order, for compiled code."""
    return np.stack(np.broadcast_arrays(*[np.asarray(getattr(p, k), dtype=float) for k in PARAM_VECTOR]), axis=-1)


@_njit
def _mass_fraction_c(t_stage, t_mid, dep, ramp):
    """Fraction of a plate's mass still on the star (departure start dep, ramp length ramp)."""
    if ramp > 0.0:
        return min(max((dep + ramp - t_stage) / ramp, 0.0), 1.0)
    return 1.0 if t_mid < dep else 0.0


@_njit
def _plate_sums_c(t_stage, t_mid, dep, ramp, m_plate):
    """(P0, A, B) of one trial with the plate masses in effect at (t_stage, t_mid)."""
    P0 = 0.0
    A = 0.0
    B = 0.0
    for i in range(N_PLATES):
        m = m_plate * _mass_fraction_c(t_stage, t_mid, dep[i], ramp)
        P0 += m
        A += m * _COS_K[i]
        B += m * _SIN_K[i]
    return P0, A, B


# Cody-Waite split of pi/2 (fdlibm's pio2_1, pio2_2, pio2_3: 33 significant bits
# each, so n * pio2_1 and n * pio2_2 are exact for |n| < 2**20) and fdlibm's
# minimax coefficients of sin and cos on [-pi/4, pi/4] (error < 1 ulp there).
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11
_SINCOS_POLY_MAX = 1.0e5  # rad; beyond (and for inf/nan) libm is used


def _sincos_poly(x):
    """(sin x, cos x) from one range reduction and two polynomials, branch-free.

    libm's sin and cos are opaque calls LLVM cannot vectorise; this plain
    arithmetic (fastmath off: no reassociation) vectorises across trials in
    the compiled batch loop. Within 2 ulp of libm for |x| < _SINCOS_POLY_MAX;
    callers use libm beyond that (inf/nan give nan, as libm does).
    """
    n = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    z = r * r
    sin_r = r + r * z * (_S1 + z * (_S2 + z * (_S3 + z * (_S4 + z * (_S5 + z * _S6)))))
    hz = 0.5 * z
    w = 1.0 - hz
    cos_r = w + (((1.0 - w) - hz) + z * z * (_C1 + z * (_C2 + z * (_C3 + z * (_C4 + z * (_C5 + z * _C6))))))
    # Quadrant q = n mod 4 picks (+-sin_r, +-cos_r). Blended with weights that are
    # exactly 0 or 1 (so no rounding) rather than branches, which would stop vectorisation.
    q = n - 4.0 * math.floor(0.25 * n)
    odd = q - 2.0 * math.floor(0.5 * q)  # 1 in quadrants 1, 3
    sign_s = 1.0 - 2.0 * math.floor(0.5 * q)  # - in quadrants 2, 3
    q1 = q + 1.0
    sign_c = 1.0 - 2.0 * math.floor(0.5 * (q1 - 4.0 * math.floor(0.25 * q1)))  # - in quadrants 1, 2
    s = sign_s * (odd * cos_r + (1.0 - odd) * sin_r)
    c = sign_c * (odd * sin_r + (1.0 - odd) * cos_r)
    return s, c


_sincos_c = _njit(_sincos_poly)


@_njit
def _f_c(x0, x1, x2, x3, P0, A, B, prm, poly_trig=False):
    """dx/dt of one trial as a 4-tuple, given its plate sums (scalars stay in registers).

    ``poly_trig``: the batch path's polynomial sin/cos instead of libm's (same to ~1 ulp).
    """
    Q1, Q2 = _viscous_c(x1, x3, prm[2], prm[3])
    if prm[7] != 0.0 or prm[8] != 0.0:  # tanh is a third of the cost: skip it when unused
        c1, c2 = _coulomb_c(x1, x3, prm[7], prm[8])
        Q1 += c1
        Q2 += c2
    d = x0 - x2
    if poly_trig and abs(x0) < _SINCOS_POLY_MAX and abs(d) < _SINCOS_POLY_MAX:
        s1, c1 = _sincos_c(x0)
        sd, cd = _sincos_c(d)
    else:
        s1, c1 = math.sin(x0), math.cos(x0)
        sd, cd = math.sin(d), math.cos(d)
    a1, a2 = _kernel_c(c1, s1, cd, sd, x1, x3, P0, A, B, Q1, Q2, prm[0], prm[1], prm[4], prm[5], prm[6], prm[9])
    return x1, a1, x3, a2


@_njit
def _step_c(x0, x1, x2, x3, t, h, dep, ramp, prm, method, poly_trig=False):
    """One integrator step of length h from (t, x): returns (x_new 4-tuple, f(t, x) 4-tuple).

    Masses of instant departures are decided at the step midpoint (a step
    that ends exactly on a departure uses the old mass), as in the numpy path;
    they are then constant over the step, so the plate sums are formed once.
    """
    t_mid = t + 0.5 * h
    P0, A, B = _plate_sums_c(t, t_mid, dep, ramp, prm[10])
    if ramp > 0.0:
        P0m, Am, Bm = _plate_sums_c(t_mid, t_mid, dep, ramp, prm[10])
        P0e, Ae, Be = _plate_sums_c(t + h, t_mid, dep, ramp, prm[10])
    else:
        P0m, Am, Bm = P0, A, B
        P0e, Ae, Be = P0, A, B
    k10, k11, k12, k13 = _f_c(x0, x1, x2, x3, P0, A, B, prm, poly_trig)
    if method == 0:
        hh = 0.5 * h
        k20, k21, k22, k23 = _f_c(x0 + hh * k10, x1 + hh * k11, x2 + hh * k12, x3 + hh * k13, P0m, Am, Bm, prm, poly_trig)
        k30, k31, k32, k33 = _f_c(x0 + hh * k20, x1 + hh * k21, x2 + hh * k22, x3 + hh * k23, P0m, Am, Bm, prm, poly_trig)
        k40, k41, k42, k43 = _f_c(x0 + h * k30, x1 + h * k31, x2 + h * k32, x3 + h * k33, P0e, Ae, Be, prm, poly_trig)
        h6 = h / 6.0
        n0 = x0 + h6 * (k10 + 2.0 * k20 + 2.0 * k30 + k40)
        n1 = x1 + h6 * (k11 + 2.0 * k21 + 2.0 * k31 + k41)
        n2 = x2 + h6 * (k12 + 2.0 * k22 + 2.0 * k32 + k42)
        n3 = x3 + h6 * (k13 + 2.0 * k23 + 2.0 * k33 + k43)
    else:
        k20, k21, k22, k23 = _f_c(x0 + h * k10, x1 + h * k11, x2 + h * k12, x3 + h * k13, P0e, Ae, Be, prm, poly_trig)
        hh = 0.5 * h
        n0 = x0 + hh * (k10 + k20)
        n1 = x1 + hh * (k11 + k21)
        n2 = x2 + hh * (k12 + k22)
        n3 = x3 + hh * (k13 + k23)
    return (n0, n1, n2, n3), (k10, k11, k12, k13)


@_njit
def _trial_c(t_out, dep, ramp, x0, prm, method, dt, out, poly_trig):
    """Integrate one trial on the grid k*dt, splitting steps at mass-change times.

    Fills out (M,4); returns False if the state became non-finite (the rest
    of ``out`` is then NaN).
    """
    bps = np.empty(2 * N_PLATES)
    for i in range(N_PLATES):
        bps[i] = dep[i]
        bps[N_PLATES + i] = dep[i] + ramp if ramp > 0.0 else np.inf
    bps.sort()
    nb = bps.size
    ptr = 0
    while ptr < nb and bps[ptr] <= 0.0:
        ptr += 1
    y0, y1, y2, y3 = x0[0], x0[1], x0[2], x0[3]
    m = t_out.size
    j = 0
    while j < m and t_out[j] <= 0.0:
        out[j, 0], out[j, 1], out[j, 2], out[j, 3] = y0, y1, y2, y3
        j += 1
    n_steps = int(math.ceil(t_out[m - 1] / dt - 1e-9))
    t = 0.0
    for k in range(n_steps):
        t_next = (k + 1) * dt
        while True:
            bp = bps[ptr] if ptr < nb else np.inf
            stop = min(bp, t_next)
            h = stop - t
            if not h > 0.0:
                break
            (n0, n1, n2, n3), (f00, f01, f02, f03) = _step_c(y0, y1, y2, y3, t, h, dep, ramp, prm, method, poly_trig)
            have_f1 = False
            f10 = f11 = f12 = f13 = 0.0
            while j < m and t_out[j] <= stop + 1e-12:
                if abs(stop - t_out[j]) <= 1e-12:
                    out[j, 0], out[j, 1], out[j, 2], out[j, 3] = n0, n1, n2, n3
                else:
                    if not have_f1:
                        P0, A, B = _plate_sums_c(stop, t + 0.5 * h, dep, ramp, prm[10])
                        f10, f11, f12, f13 = _f_c(n0, n1, n2, n3, P0, A, B, prm, poly_trig)
                        have_f1 = True
                    s = min(max((t_out[j] - t) / h, 0.0), 1.0)
                    h00 = 2 * s**3 - 3 * s**2 + 1
                    h10 = (s**3 - 2 * s**2 + s) * h
                    h01 = -2 * s**3 + 3 * s**2
                    h11 = (s**3 - s**2) * h
                    out[j, 0] = h00 * y0 + h10 * f00 + h01 * n0 + h11 * f10
                    out[j, 1] = h00 * y1 + h10 * f01 + h01 * n1 + h11 * f11
                    out[j, 2] = h00 * y2 + h10 * f02 + h01 * n2 + h11 * f12
                    out[j, 3] = h00 * y3 + h10 * f03 + h01 * n3 + h11 * f13
                j += 1
            y0, y1, y2, y3 = n0, n1, n2, n3
            t = stop
            while ptr < nb and bps[ptr] <= t:
                ptr += 1
            if t >= t_next:
                break
        if not (math.isfinite(y0) and math.isfinite(y1) and math.isfinite(y2) and math.isfinite(y3)):
            out[j:, :] = np.nan
            return False
        if j >= m:
            break
    return True


@_njit_parallel
def _batch_c(t_out, deps, ramps, x0, prms, method, dt, out, ok, poly_trig):
    for n in _prange(deps.shape[0]):
        ok[n] = _trial_c(t_out, deps[n], ramps[n], x0[n], prms[n], method, dt, out[n], poly_trig)


@_njit
def _batch_serial_c(t_out, deps, ramps, x0, prms, method, dt, out, ok, poly_trig):
    for n in range(deps.shape[0]):
        ok[n] = _trial_c(t_out, deps[n], ramps[n], x0[n], prms[n], method, dt, out[n], poly_trig)


# Batch path, structure of arrays: a block of trials advances in lockstep on
# the shared step grid, each taking exactly the sub-steps (split at its own
# departures) that _trial_c would take, so results match it to round-off. The
# RK stages are loops over the block's trials with no calls in them (polynomial
# sin/cos), which LLVM vectorises; libm's sin/cos cannot be.
_BLOCK = 64
# numba's default error model checks every division for zero (to raise
# ZeroDivisionError), and that branch stops vectorisation; the numpy model
# gives inf/nan instead, which the divergence check then reports.
_njit_vec = _numba.njit(cache=True, fastmath=False, error_model="numpy") if HAVE_NUMBA else _njit


def _renamed(fn, name):
    """The same code object under another name. numba's cache files are keyed by
    function name (not by compile options), so compiling _accel_kernel itself with
    a second error model would load whichever variant was cached first."""
    twin = types.FunctionType(fn.__code__, fn.__globals__, name, fn.__defaults__, fn.__closure__)
    twin.__qualname__ = name
    return twin


_kernel_vec_c = _njit_vec(_renamed(_accel_kernel, "_accel_kernel_vec"))
_sincos_vec_c = _njit_vec(_renamed(_sincos_poly, "_sincos_poly_vec"))
_viscous_vec_c = _njit_vec(_renamed(viscous_torques, "viscous_torques_vec"))
_coulomb_vec_c = _njit_vec(_renamed(coulomb_torques, "coulomb_torques_vec"))


@(_numba.njit(cache=True, fastmath=False, error_model="numpy", inline="always") if HAVE_NUMBA else _njit)
def _accel_one(x0, x1, x2, x3, P0, A, B, L1, L2, b1, b2, m_st, J_st, g, tau_c1, tau_c2, arm_mass, poly, coulomb):
    """(theta1'', theta2'') of one trial on scalars only (arrays here would bring
    reference counting into the loop and stop vectorisation)."""
    d = x0 - x2
    if poly:
        s1, c1 = _sincos_vec_c(x0)
        sd, cd = _sincos_vec_c(d)
    else:
        s1, c1 = math.sin(x0), math.cos(x0)
        sd, cd = math.sin(d), math.cos(d)
    Q1, Q2 = _viscous_vec_c(x1, x3, b1, b2)
    if coulomb:
        q1, q2 = _coulomb_vec_c(x1, x3, tau_c1, tau_c2)
        Q1 += q1
        Q2 += q2
    return _kernel_vec_c(c1, s1, cd, sd, x1, x3, P0, A, B, Q1, Q2, L1, L2, m_st, J_st, g, arm_mass)


@_njit_vec
def _stage_poly(Y, Kp, frac, h, S, P, Kout):
    """Kout = f(Y + frac * h * Kp) for every trial of a block: polynomial trig, no
    Coulomb term, the common case, in a loop with no calls that LLVM vectorises.

    Arrays (4, W); S (3, W) plate sums (P0, A, B), P (11, W) parameters.
    """
    for i in range(Y.shape[1]):
        c = frac * h[i]
        x1 = Y[1, i] + c * Kp[1, i]
        x3 = Y[3, i] + c * Kp[3, i]
        a1, a2 = _accel_one(Y[0, i] + c * Kp[0, i], x1, Y[2, i] + c * Kp[2, i], x3, S[0, i], S[1, i], S[2, i],
                            P[0, i], P[1, i], P[2, i], P[3, i], P[4, i], P[5, i], P[6, i], P[7, i], P[8, i], P[9, i], True, False)
        Kout[0, i] = x1
        Kout[1, i] = a1
        Kout[2, i] = x3
        Kout[3, i] = a2


@_njit_vec
def _stage_general(Y, Kp, frac, h, S, P, Kout, poly, coulomb):
    """As :func:`_stage_poly`, with libm trig (``poly`` False) and/or the Coulomb term.

    A separate function: inside one loop these flags would be if-converted
    and every lane would pay for libm and tanh as well.
    """
    for i in range(Y.shape[1]):
        c = frac * h[i]
        x1 = Y[1, i] + c * Kp[1, i]
        x3 = Y[3, i] + c * Kp[3, i]
        a1, a2 = _accel_one(Y[0, i] + c * Kp[0, i], x1, Y[2, i] + c * Kp[2, i], x3, S[0, i], S[1, i], S[2, i],
                            P[0, i], P[1, i], P[2, i], P[3, i], P[4, i], P[5, i], P[6, i], P[7, i], P[8, i], P[9, i], poly, coulomb)
        Kout[0, i] = x1
        Kout[1, i] = a1
        Kout[2, i] = x3
        Kout[3, i] = a2


@_njit
def _stage_soa(Y, Kp, frac, h, S, P, Kout, poly, coulomb):
    if poly and not coulomb:
        _stage_poly(Y, Kp, frac, h, S, P, Kout)
    else:
        _stage_general(Y, Kp, frac, h, S, P, Kout, poly, coulomb)


@_njit
def _plate_sums_row_c(t_stage, t_mid, deps, row, ramp, m_plate):
    """:func:`_plate_sums_c` for trial ``row`` of deps (N, 5), without making a row view
    (a view costs an allocation and reference counting on every call)."""
    P0 = 0.0
    A = 0.0
    B = 0.0
    for i in range(N_PLATES):
        m = m_plate * _mass_fraction_c(t_stage, t_mid, deps[row, i], ramp)
        P0 += m
        A += m * _COS_K[i]
        B += m * _SIN_K[i]
    return P0, A, B


@_njit
def _block_c(t_out, deps, ramps, x0, prms, method, dt, out, ok, poly_trig):
    """Integrate the trials of one block (leading axis W) in lockstep; fills out (W, M, 4) and ok (W,)."""
    W = deps.shape[0]
    m = t_out.size
    nb = 2 * N_PLATES
    P = np.ascontiguousarray(prms.T)
    coulomb = False
    for i in range(W):
        if prms[i, 7] != 0.0 or prms[i, 8] != 0.0:
            coulomb = True
    bps = np.empty((W, nb))
    ptr = np.zeros(W, dtype=np.int64)
    jj = np.zeros(W, dtype=np.int64)
    alive = np.ones(W, dtype=np.bool_)
    Y = np.empty((4, W))
    for i in range(W):
        for q in range(N_PLATES):
            bps[i, q] = deps[i, q]
            bps[i, N_PLATES + q] = deps[i, q] + ramps[i] if ramps[i] > 0.0 else np.inf
        bps[i].sort()
        while ptr[i] < nb and bps[i, ptr[i]] <= 0.0:
            ptr[i] += 1
        for c in range(4):
            Y[c, i] = x0[i, c]
        while jj[i] < m and t_out[jj[i]] <= 0.0:
            for c in range(4):
                out[i, jj[i], c] = Y[c, i]
            jj[i] += 1
    t = np.zeros(W)
    h = np.zeros(W)
    S1 = np.empty((3, W))
    Sm = np.empty((3, W))
    Se = np.empty((3, W))
    Z = np.zeros((4, W))
    K1 = np.empty((4, W))
    K2 = np.empty((4, W))
    K3 = np.empty((4, W))
    K4 = np.empty((4, W))
    Yn = np.empty((4, W))
    n_steps = int(math.ceil(t_out[m - 1] / dt - 1e-9))
    for k in range(n_steps):
        t_next = (k + 1) * dt
        # Polynomial trig for the whole block unless an angle has left its range.
        poly = poly_trig
        for i in range(W):
            if not (abs(Y[0, i]) < _SINCOS_POLY_MAX and abs(Y[0, i] - Y[2, i]) < _SINCOS_POLY_MAX):
                if alive[i]:
                    poly = False
        while True:
            active = False
            for i in range(W):
                h[i] = 0.0
                if alive[i]:
                    bp = bps[i, ptr[i]] if ptr[i] < nb else np.inf
                    hi = min(bp, t_next) - t[i]
                    if hi > 0.0:
                        h[i] = hi
                        active = True
            if not active:
                break
            for i in range(W):
                t_mid = t[i] + 0.5 * h[i]
                S1[0, i], S1[1, i], S1[2, i] = _plate_sums_row_c(t[i], t_mid, deps, i, ramps[i], P[10, i])
                if ramps[i] > 0.0:
                    Sm[0, i], Sm[1, i], Sm[2, i] = _plate_sums_row_c(t_mid, t_mid, deps, i, ramps[i], P[10, i])
                    Se[0, i], Se[1, i], Se[2, i] = _plate_sums_row_c(t[i] + h[i], t_mid, deps, i, ramps[i], P[10, i])
                else:
                    for c in range(3):
                        Sm[c, i] = S1[c, i]
                        Se[c, i] = S1[c, i]
            _stage_soa(Y, Z, 0.0, h, S1, P, K1, poly, coulomb)
            if method == 0:
                _stage_soa(Y, K1, 0.5, h, Sm, P, K2, poly, coulomb)
                _stage_soa(Y, K2, 0.5, h, Sm, P, K3, poly, coulomb)
                _stage_soa(Y, K3, 1.0, h, Se, P, K4, poly, coulomb)
                for c in range(4):
                    for i in range(W):
                        Yn[c, i] = Y[c, i] + h[i] / 6.0 * (K1[c, i] + 2.0 * K2[c, i] + 2.0 * K3[c, i] + K4[c, i])
            else:
                _stage_soa(Y, K1, 1.0, h, Se, P, K2, poly, coulomb)
                for c in range(4):
                    for i in range(W):
                        Yn[c, i] = Y[c, i] + 0.5 * h[i] * (K1[c, i] + K2[c, i])
            for i in range(W):
                if not h[i] > 0.0:
                    continue
                stop = t[i] + h[i]
                hi = h[i]
                j = jj[i]
                have_f1 = False
                f10 = f11 = f12 = f13 = 0.0
                while j < m and t_out[j] <= stop + 1e-12:
                    if abs(stop - t_out[j]) <= 1e-12:
                        for c in range(4):
                            out[i, j, c] = Yn[c, i]
                    else:
                        if not have_f1:
                            P0, A, B = _plate_sums_row_c(stop, t[i] + 0.5 * hi, deps, i, ramps[i], P[10, i])
                            f10, f12 = Yn[1, i], Yn[3, i]
                            f11, f13 = _accel_one(Yn[0, i], Yn[1, i], Yn[2, i], Yn[3, i], P0, A, B, P[0, i], P[1, i], P[2, i], P[3, i],
                                                  P[4, i], P[5, i], P[6, i], P[7, i], P[8, i], P[9, i], poly, coulomb)
                            have_f1 = True
                        s = min(max((t_out[j] - t[i]) / hi, 0.0), 1.0)
                        h00 = 2 * s**3 - 3 * s**2 + 1
                        h10 = (s**3 - 2 * s**2 + s) * hi
                        h01 = -2 * s**3 + 3 * s**2
                        h11 = (s**3 - s**2) * hi
                        out[i, j, 0] = h00 * Y[0, i] + h10 * K1[0, i] + h01 * Yn[0, i] + h11 * f10
                        out[i, j, 1] = h00 * Y[1, i] + h10 * K1[1, i] + h01 * Yn[1, i] + h11 * f11
                        out[i, j, 2] = h00 * Y[2, i] + h10 * K1[2, i] + h01 * Yn[2, i] + h11 * f12
                        out[i, j, 3] = h00 * Y[3, i] + h10 * K1[3, i] + h01 * Yn[3, i] + h11 * f13
                    j += 1
                jj[i] = j
                for c in range(4):
                    Y[c, i] = Yn[c, i]
                t[i] = stop
                while ptr[i] < nb and bps[i, ptr[i]] <= t[i]:
                    ptr[i] += 1
        done = True
        for i in range(W):
            if alive[i]:
                if not (math.isfinite(Y[0, i]) and math.isfinite(Y[1, i]) and math.isfinite(Y[2, i]) and math.isfinite(Y[3, i])):
                    out[i, jj[i]:, :] = np.nan
                    ok[i] = False
                    alive[i] = False
                elif jj[i] < m:
                    done = False
        if done:
            break


@_njit_parallel
def _batch_soa_c(t_out, deps, ramps, x0, prms, method, dt, out, ok, poly_trig):
    n = deps.shape[0]
    n_blocks = (n + _BLOCK - 1) // _BLOCK
    for b in _prange(n_blocks):
        lo = b * _BLOCK
        hi = min(lo + _BLOCK, n)
        _block_c(t_out, deps[lo:hi], ramps[lo:hi], x0[lo:hi], prms[lo:hi], method, dt, out[lo:hi], ok[lo:hi], poly_trig)


# numba's default (workqueue) thread pool must not be entered from two threads at
# once; the host, sensors and analysis may all simulate, so parallel calls queue here.
_PARALLEL_LOCK = threading.Lock()
_PARALLEL_MIN_TRIALS = 4  # below this, starting the thread pool costs more than it saves


def substep(x: np.ndarray, t: float, h: float, departures: np.ndarray, ramp: float, prm: np.ndarray, method: str = "rk4") -> np.ndarray:
    """One compiled integrator step of a single trial (the real-time fast path).

    ``x`` (4,), ``departures`` (5,) departure start times (inf = on the star),
    ``prm`` from :func:`param_vector`. Returns the new state; the step must not
    straddle a departure (split it there, as :func:`simulate` does).
    """
    new, _ = _step_c(float(x[0]), float(x[1]), float(x[2]), float(x[3]), float(t), float(h), departures, float(ramp), prm, METHOD_CODES[method])
    return np.array(new)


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
    step = INTEGRATORS[method]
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
    if backend == "compiled" or (backend == "auto" and HAVE_NUMBA):
        return _simulate_compiled(t_out, schedule, p, x, METHOD_CODES[method], dt, on_diverge)

    def rhs(t_mid):
        """dx/dt within one sub-step: instant drops are decided at its midpoint."""
        return lambda xs, t_stage: derivative(xs, schedule.masses(p.m_plate, t_stage, t_mid), p)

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
        j1 = int(np.searchsorted(t_out, t_next + 1e-12, side="right"))  # samples in (t_k, t_next]
        while True:
            bp_next = bps[rows, ptr]
            stop = np.minimum(bp_next, t_next)
            h = stop - t
            if not np.any(h > 0):
                break
            f = rhs(t + 0.5 * h)
            x_new, f0 = step(f, x, t, h)
            f1 = None
            for j in range(j0, j1):
                s_time = t_out[j]
                inside = (t < s_time - 1e-12) & (s_time <= stop + 1e-12)
                if not inside.any():
                    continue
                on_end = np.abs(stop - s_time) <= 1e-12
                if np.all(on_end[inside]):
                    out[inside, j] = x_new[inside]
                    continue
                if f1 is None:
                    f1 = f(x_new, stop)
                frac = np.clip((s_time - t) / np.where(h > 0, h, 1.0), 0.0, 1.0)
                val = np.where(on_end[:, None], x_new, _hermite(x, f0, x_new, f1, h, frac))
                out[inside, j] = val[inside]
            x = x_new
            t = stop
            reached = (bps[rows, ptr] <= t) & np.isfinite(bps[rows, ptr])
            while np.any(reached):
                ptr = ptr + reached
                reached = (bps[rows, ptr] <= t) & np.isfinite(bps[rows, ptr])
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


def _simulate_compiled(t_out, schedule, p, x, method_code, dt, on_diverge, lockstep=True):
    """``lockstep``: blocks of trials in lockstep with polynomial trig (vectorised, the
    default for N >= 4); False: one trial per iteration with libm (the benchmark's baseline)."""
    n = schedule.n
    out = np.empty((n, t_out.size, 4))
    ok = np.ones(n, dtype=np.bool_)
    deps = np.ascontiguousarray(schedule.departures, dtype=float)
    ramps = np.ascontiguousarray(np.broadcast_to(schedule.ramp, (n,)), dtype=float)
    args = (t_out, deps, ramps, np.ascontiguousarray(x), np.ascontiguousarray(param_vector(p)), method_code, dt, out, ok)
    if n < _PARALLEL_MIN_TRIALS:
        _batch_serial_c(*args, False)
    else:
        with _PARALLEL_LOCK:
            if lockstep:
                _batch_soa_c(*args, True)
            else:
                _batch_c(*args, False)
    if not ok.all() and on_diverge == "raise":
        raise Diverged(
            f"state became non-finite (trial(s) {np.flatnonzero(~ok)[:5].tolist()}); "
            f"try a smaller step than dt = {dt:g} s or check the parameters"
        )
    return out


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
