"""The paper's damping calibration (Eqs. 18-20) and its own numbers, against independent truth."""

import math

import numpy as np
import pytest

from deathstar import dynamics
from motorlab_analysis import damping_calibration as dc


def test_paper_numbers():
    chk = dc.paper_check()
    # Eq. 19 with the paper's zeta and omega_n: 2 * 0.0083 * 3.43 * 24.45 * 0.8^2
    assert chk["b2_from_paper_zeta_omega"] == pytest.approx(0.891, abs=0.001)
    assert abs(chk["b2_from_paper_zeta_omega"] - 1.03) > 0.1  # not Table 1's value
    assert chk["omega_n_sqrt_g_over_L2"] == pytest.approx(3.50, abs=0.005)
    # the simulation model's own hinge damping ratio (Q2 = -(b1+b2) th2', Table 1)
    assert chk["model_hinge_zeta_no_plates"] == pytest.approx(2.06 / (2 * 24.45 * 0.64 * math.sqrt(9.81 / 0.8)), rel=1e-9)
    assert chk["model_hinge_zeta_no_plates"] / dc.PAPER_ZETA > 2.0


def test_log_decrement_of_exact_damped_cosine():
    zeta, wn = 0.02, 3.0
    wd = wn * math.sqrt(1 - zeta**2)
    t = np.arange(0, 20, 1 / 240)
    y = math.pi / 2 + 0.1 * np.exp(-zeta * wn * t) * np.cos(wd * t)
    fit = dc.fit_free_decay(t, y)
    assert fit.zeta == pytest.approx(zeta, rel=2e-3)
    assert fit.omega_n == pytest.approx(wn, rel=1e-3)


def test_model_free_decay_matches_its_linearised_zeta():
    """Log decrement of the full nonlinear model's free swing (no plates) = the linear formula."""
    p = dynamics.StarParams()
    t = np.arange(0, 20, 1 / 240)
    sched = dynamics.PlateSchedule(np.zeros((1, 5)), np.zeros(1))  # all plates gone: balanced
    x = dynamics.simulate(t, sched, p, x0=np.array([0.0, 0.0, math.pi / 2 + 0.05, 0.0]))[0]
    fit = dc.fit_free_decay(t, x[:, 2])
    expected = dc.model_hinge_zeta(p.b1, p.b2, p.m_st, p.L2, p.g, plates_on=0)
    assert fit.zeta == pytest.approx(expected, rel=0.01)
    assert fit.omega_n == pytest.approx(math.sqrt(p.g / p.L2), rel=0.005)
    # Eq. 19 applied to the model's own decay recovers b1 + b2, the damping that acts on the hinge
    assert dc.b2_from_eq19(fit.zeta, fit.omega_n, p.m_st, p.L2) == pytest.approx(p.b1 + p.b2, rel=0.01)
