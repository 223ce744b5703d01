"""The README's list of discrepancies between the printed Eq. 14 and the derived EOM, checked.

``printed_eq14`` transcribes the paper's Eq. 14 (with its Eqs. 11 and 13) term
by term; each named fix repairs one listed discrepancy. With every fix it
must equal dynamics.accelerations (so the list is complete); leaving out any
one fix must change the result (so each listed discrepancy is real).
"""

import numpy as np
import pytest

from deathstar import dynamics

FIXES = ("eq13_sign_and_sum", "coupling_P2_not_P1", "velocity_minus_P1_not_P2", "damping_rows_swapped", "J_st_missing", "stray_dL_dtheta1")


def printed_eq14(x, masses, p, fixes=()):
    th1, w1, th2, w2 = x
    phi = th1 + dynamics.ALPHA * np.arange(5)
    P0 = masses.sum()
    P1 = (masses * np.cos(phi - th2)).sum()
    P2 = (masses * np.sin(phi - th2)).sum()
    P3 = P0 + p.m_st
    P4 = (masses * np.sin(phi)).sum()
    L1, L2, L1L2 = p.L1, p.L2, p.L1 * p.L2
    dL1 = L1L2 * w1 * w2 * P1 + L1 * p.g * P4  # Eq. 11 (correct as printed)
    dL2 = L1L2 * w1 * w2 * P2 + L2 * p.g * np.cos(th2) * P3  # Eq. 13 as printed
    if "eq13_sign_and_sum" in fixes:
        dL2 = -L1L2 * w1 * w2 * P1 + L2 * p.g * np.cos(th2) * P3
    Pc = P2 if "coupling_P2_not_P1" in fixes else P1  # inertial coupling M12 / (L1 L2)
    Pv = -P1 if "velocity_minus_P1_not_P2" in fixes else P2  # velocity-product terms
    d1, d2 = (p.b1, p.b1 + p.b2) if "damping_rows_swapped" in fixes else (p.b1 + p.b2, p.b2)
    J1 = p.J_st + L1**2 * P0 if "J_st_missing" in fixes else L1**2 * P0
    pref = 1.0 - L1**2 * Pc**2 / (J1 * P3)  # printed: 1 - P1^2 / (P0 P3)
    r1 = dL1 - d1 * w1 + L1L2 * Pv * w2 * (w1 - w2)
    r2 = dL2 - d2 * w2 + L1L2 * Pv * w1 * (w1 - w2)
    a1 = (r1 - L1L2 * Pc / (L2**2 * P3) * r2) / ((p.J_st + L1**2 * P0) * pref)
    stray = 0.0 if "stray_dL_dtheta1" in fixes else L1L2 * dL1
    a2 = (r2 + stray - L1L2 * Pc / J1 * r1) / (P3 * L2**2 * pref)
    return np.array([a1, a2])


def _cases(n=40, seed=5):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        x = np.array([rng.uniform(-3, 3), rng.uniform(-4, 4), rng.uniform(0.5, 2.6), rng.uniform(-4, 4)])
        masses = rng.uniform(0.5, 4, 5) * (rng.random(5) < 0.6)
        if masses.sum() == 0:
            masses[0] = 2.0
        p = dynamics.StarParams(b1=rng.uniform(0.5, 2), b2=rng.uniform(0.5, 2), J_st=rng.uniform(0.5, 2))
        yield x, masses, p


def _derived(x, masses, p):
    a1, a2 = dynamics.accelerations(x[None], masses[None], p)
    return np.array([a1[0], a2[0]])


def test_all_listed_fixes_turn_printed_eq14_into_the_derived_eom():
    for x, masses, p in _cases():
        assert np.allclose(printed_eq14(x, masses, p, FIXES), _derived(x, masses, p), rtol=1e-11, atol=1e-11)


@pytest.mark.parametrize("missing", FIXES)
def test_every_listed_discrepancy_matters(missing):
    fixes = tuple(f for f in FIXES if f != missing)
    worst = max(np.abs(printed_eq14(x, m, p, fixes) - _derived(x, m, p)).max() for x, m, p in _cases())
    assert worst > 1e-3


def test_printed_eq14_is_far_from_the_derived_eom():
    worst = max(np.abs(printed_eq14(x, m, p) - _derived(x, m, p)).max() for x, m, p in _cases())
    assert worst > 0.1
