"""Equations of motion of the Death Star: a time-varying double pendulum.

This is the one set of equations the whole project uses: the real-time
target plugin, batch sweeps, `platform simulate` and the model-discrepancy
fits of `platform diagnose` all run :func:`accel_kernel`, on numpy arrays
(:func:`accelerations`, the numpy reference integrator) or compiled by numba
on scalars (deathstar.compiled). Nothing else may re-implement them; a new
force term goes into :func:`generalised_forces` (and its two parts below).

Coordinates (paper Fig. 2, docs/spec/measured-data.md): hinge pivot at the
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

Generalised forces (paper Eq. 3 as printed, plus the spec's Coulomb term
and the library terms of its "Beyond the named list", zero by default):

    Q1 = -b1 th1' - tau_c1 tanh(th1' / eps) - drag1 th1' |th1'| - B(w)
    Q2 = -(b1 + b2) th2' - tau_c2 tanh(th2' / eps) - drag2 th2' |th2'| + B(w),   eps = 0.01 rad/s
    B(w) = bearing_b w + bearing_tau_c tanh(w / eps) + bearing_drag w |w|,   w = th1' - th2'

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

A plate's mass changes at its departure time (shot heard + delay; see
deathstar.schedule). With a finite departure ramp the mass falls linearly;
the departing mass leaves with its own velocity, so no thrust term
m_dot * q' appears (the instant drop is the ramp's zero-length limit, and
keeps velocities continuous).

Parameters ``p`` below are read by field name (``p.L1``, ``p.b1``, ...): a
:class:`~deathstar.params.StarParams` (floats or (N,) arrays) on the numpy
path, a :class:`~deathstar.params.StarConsts` named tuple in compiled code.
"""

from __future__ import annotations

import math

import numpy as np

from .params import TABLE1, StarParams

ALPHA = 2.0 * math.pi / 5.0
N_PLATES = 5
COULOMB_EPS = 0.01  # rad/s, fixed by docs/spec/measured-data.md
REST_STATE = np.array([0.0, 0.0, math.pi / 2.0, 0.0])  # [th1, th1', th2, th2']: star below the hinge, plate 1 up


def start_state(star_deg: float = 0.0, hinge_deg: float = 0.0) -> np.ndarray:
    """The state a trial starts from: at rest, the star turned ``star_deg`` and the hinge
    raised ``hinge_deg`` from hanging (the target's ``initial_star_deg``/``initial_hinge_deg``)."""
    return np.array([math.radians(star_deg), 0.0, math.pi / 2.0 + math.radians(hinge_deg), 0.0])

# cos/sin of each arm's offset (i-1) alpha: the plate sums then need only the
# trigonometry of theta1 and theta1 - theta2, not one cos/sin per plate.
ARM_COS = np.cos(ALPHA * np.arange(N_PLATES))
ARM_SIN = np.sin(ALPHA * np.arange(N_PLATES))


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


def _sums(theta1, theta2, masses):
    phi = plate_phases(theta1)
    rel = phi - np.asarray(theta2)[..., None]
    P0 = masses.sum(axis=-1)
    P1 = (masses * np.cos(rel)).sum(axis=-1)
    P2 = (masses * np.sin(rel)).sum(axis=-1)
    P4 = (masses * np.sin(phi)).sum(axis=-1)
    C = (masses * np.cos(phi)).sum(axis=-1)
    return P0, P1, P2, P4, C


def plate_sums(masses: np.ndarray):
    """(P0, A, B) = (sum m_i, sum m_i cos((i-1) alpha), sum m_i sin((i-1) alpha)) of masses (..., 5)."""
    return masses.sum(axis=-1), masses @ ARM_COS, masses @ ARM_SIN


# ---------------------------------------------------------------------------
# Forces
# ---------------------------------------------------------------------------


def viscous_torques(w1, w2, p):
    """Damping as the paper's Eq. 3 is printed: Q1 = -b1 th1', Q2 = -(b1 + b2) th2'."""
    return -p.b1 * w1, -(p.b1 + p.b2) * w2


def extra_torques(w1, w2, p):
    """Every torque beyond Eq. 3's viscous damping, zero in the baseline model (so the compiled
    paths skip it when all its fields are 0):

    * the spec's Coulomb friction, smoothed by tanh(omega / 0.01 rad/s): -tau_c_k tanh(th_k' / eps);
    * quadratic (air) drag on each coordinate, a library term: -drag_k th_k' |th_k'|;
    * the star bearing between star and arm resisting the rate it actually sees, w = th1' - th2'
      (library terms: viscous, Coulomb, quadratic in w): it turns the star back, the arm forward.

    Plain arithmetic in one function: numba compiles it as it stands (no calls to Python helpers)."""
    w = w1 - w2
    bearing = p.bearing_b * w + p.bearing_tau_c * np.tanh(w / COULOMB_EPS) + p.bearing_drag * w * abs(w)
    q1 = -p.tau_c1 * np.tanh(w1 / COULOMB_EPS) - p.drag1 * w1 * abs(w1) - bearing
    q2 = -p.tau_c2 * np.tanh(w2 / COULOMB_EPS) - p.drag2 * w2 * abs(w2) + bearing
    return q1, q2


def generalised_forces(w1, w2, p):
    """Non-conservative torques (Q1, Q2) of the bearings."""
    v1, v2 = viscous_torques(w1, w2, p)
    e1, e2 = extra_torques(w1, w2, p)
    return v1 + e1, v2 + e2


# ---------------------------------------------------------------------------
# The equations of motion
# ---------------------------------------------------------------------------


def accel_kernel(trig, w1, w2, sums, torques, p):
    """THE equations of motion: (theta1'', theta2'') given the torques (Q1, Q2).

    The only place the EOM are written. Pure arithmetic on floats or numpy
    arrays, so the numpy path (:func:`accelerations`) calls it on arrays and
    the compiled path (numba) on scalars. The angles enter only through
    ``trig = (c1, s1, cd, sd)``: cos, sin of th1 and of d = th1 - th2, so each
    path computes those four with its own trigonometry (numpy, libm, or the
    compiled batch path's polynomial deathstar.sincos). The plates enter only
    through ``sums = (P0, A, B)`` (:func:`plate_sums`): P1 = cos(d) A - sin(d) B,
    P2 = sin(d) A + cos(d) B, P4 = sin(th1) A + cos(th1) B, and
    cos(th2) = cos(th1 - d). Four trigonometric values per evaluation
    instead of fifteen.
    """
    c1, s1, cd, sd = trig
    P0, A, B = sums
    Q1, Q2 = torques
    c2 = c1 * cd + s1 * sd
    P1 = cd * A - sd * B
    P2 = sd * A + cd * B
    P4 = s1 * A + c1 * B
    P3 = P0 + p.m_st
    L1L2 = p.L1 * p.L2
    M11 = p.J_st + p.L1 * p.L1 * P0
    M12 = L1L2 * P2
    M22 = p.L2 * p.L2 * (P3 + p.arm_mass / 3.0)
    r1 = Q1 + p.g * p.L1 * P4 + L1L2 * P1 * w2 * w2
    r2 = Q2 + p.g * p.L2 * c2 * (P3 + p.arm_mass / 2.0) - L1L2 * P1 * w1 * w1
    inv_det = 1.0 / (M11 * M22 - M12 * M12)
    return (M22 * r1 - M12 * r2) * inv_det, (M11 * r2 - M12 * r1) * inv_det


def accelerations(x: np.ndarray, masses: np.ndarray, p: StarParams) -> tuple[np.ndarray, np.ndarray]:
    """(theta1'', theta2'') for states x (N,4) = [th1, th1', th2, th2'] and masses (N,5)."""
    masses = np.asarray(masses, dtype=float)
    w1, w2 = x[..., 1], x[..., 3]
    th1 = x[..., 0]
    d = th1 - x[..., 2]
    trig = (np.cos(th1), np.sin(th1), np.cos(d), np.sin(d))
    return accel_kernel(trig, w1, w2, plate_sums(masses), generalised_forces(w1, w2, p), p)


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
