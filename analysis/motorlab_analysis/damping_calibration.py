"""The paper's damping calibration (Section 3, Eqs. 18-20) and a check of its numbers.

The paper linearises the balanced, swinging star as a point-mass pendulum of
length L2 (Eq. 18),

    theta2'' = -b2 / (m_st L2^2) theta2' - g / L2 theta2,

reads the damping ratio zeta off successive peaks by the logarithmic
decrement (Eq. 20) and turns it into b2 with Eq. 19: b2 = 2 zeta omega_n m_st L2^2.

What the numbers say (docs/diagnose.md):

* zeta = 0.0083 and omega_n = 3.43 rad/s give b2 = 0.89 N m s, not Table 1's 1.03;
* Eq. 18's own natural frequency is sqrt(g/L2) = 3.50 rad/s, not the 3.43 measured;
* the simulation model damps the hinge with Q2 = -(b1 + b2) theta2' (Eq. 3
  as printed), so with Table 1 (b1 = b2 = 1.03) its hinge damping ratio is
  (b1 + b2) / (2 m L2^2 sqrt(g/L2)) = 0.0188 with no plates (m = m_st) and
  0.0124 with all five on (m = m_st + 5 m_plate): 2.3x and 1.5x the 0.0083
  the paper measured. Eq. 19 calibrates b1 + b2, not b2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

PAPER_ZETA = 0.0083
PAPER_OMEGA_N = 3.43  # rad/s


def log_decrement_zeta(peaks: np.ndarray) -> float:
    """Eq. 20: zeta from n successive peak amplitudes y_1..y_n of a free decay."""
    y = np.asarray(peaks, dtype=float)
    if y.size < 2 or np.any(y <= 0):
        raise ValueError("need at least two positive successive peak amplitudes")
    delta = math.log(y[0] / y[-1]) / (y.size - 1)
    return delta / math.sqrt(4.0 * math.pi**2 + delta**2)


def b2_from_eq19(zeta: float, omega_n: float, m_st: float, L2: float) -> float:
    """Eq. 19: b2 / (m_st L2^2) = 2 zeta omega_n."""
    return 2.0 * zeta * omega_n * m_st * L2 * L2


def pendulum_omega_n(g: float, L2: float) -> float:
    """Natural frequency of Eq. 18's point-mass pendulum: sqrt(g / L2)."""
    return math.sqrt(g / L2)


def model_hinge_zeta(b1: float, b2: float, m_st: float, L2: float, g: float, m_plate: float = 2.5, plates_on: int = 0, arm_mass: float = 0.0) -> float:
    """Damping ratio of the simulation model's hinge in a balanced state (0 or 5 plates).

    Balanced, the plate sums P1 = P2 = 0 decouple theta2 from the star's spin
    (J_st drops out): (m L2^2 + arm_mass L2^2/3) th2'' = -(b1 + b2) th2' - (m + arm_mass/2) g L2 dth2.
    """
    if plates_on not in (0, 5):
        raise ValueError("the hinge is a plain pendulum only when balanced: plates_on must be 0 or 5")
    m = m_st + plates_on * m_plate
    inertia = (m + arm_mass / 3.0) * L2 * L2
    stiffness = (m + arm_mass / 2.0) * g * L2
    return (b1 + b2) / (2.0 * math.sqrt(inertia * stiffness))


@dataclass
class FreeDecayFit:
    zeta: float
    omega_d: float  # rad/s, from the mean peak spacing
    omega_n: float  # rad/s, omega_d / sqrt(1 - zeta^2)
    n_peaks: int


def fit_free_decay(t: np.ndarray, y: np.ndarray, rest: float = math.pi / 2) -> FreeDecayFit:
    """Log-decrement fit of a free-decay segment: peaks of y - rest (positive swings).

    Each peak is refined with a parabola through its three samples, so the
    amplitude and time are not quantised to the frame grid. Noisy data
    should be smoothed first; this is the paper's procedure, not a fit.
    """
    t = np.asarray(t, float)
    d = np.asarray(y, float) - rest
    idx = [i for i in range(1, d.size - 1) if d[i] > 0 and d[i] >= d[i - 1] and d[i] > d[i + 1]]
    if len(idx) < 2:
        raise ValueError("fewer than two positive peaks in the free-decay segment")
    amps, times = [], []
    for i in idx:
        y0, y1, y2 = d[i - 1], d[i], d[i + 1]
        denom = y0 - 2 * y1 + y2
        s = 0.5 * (y0 - y2) / denom if denom != 0 else 0.0
        amps.append(y1 - 0.25 * (y0 - y2) * s)
        times.append(t[i] + s * (t[i + 1] - t[i]))
    zeta = log_decrement_zeta(np.array(amps))
    omega_d = 2.0 * math.pi / float(np.mean(np.diff(times)))
    return FreeDecayFit(zeta=zeta, omega_d=omega_d, omega_n=omega_d / math.sqrt(1.0 - zeta**2), n_peaks=len(amps))


def paper_check(m_st: float = 24.45, L2: float = 0.80, g: float = 9.81, b1: float = 1.03, b2: float = 1.03, m_plate: float = 2.5) -> dict[str, float]:
    """The paper's numbers recomputed."""
    return {
        "b2_from_paper_zeta_omega": b2_from_eq19(PAPER_ZETA, PAPER_OMEGA_N, m_st, L2),
        "table1_b2": b2,
        "omega_n_sqrt_g_over_L2": pendulum_omega_n(g, L2),
        "paper_omega_n": PAPER_OMEGA_N,
        "model_hinge_zeta_no_plates": model_hinge_zeta(b1, b2, m_st, L2, g, m_plate, plates_on=0),
        "model_hinge_zeta_five_plates": model_hinge_zeta(b1, b2, m_st, L2, g, m_plate, plates_on=5),
        "paper_zeta": PAPER_ZETA,
    }
