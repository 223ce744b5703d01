"""Physical limits the integrated motion must respect (independent of any reference run)."""

import math

import numpy as np
import pytest

from deathstar import dynamics

INF = np.inf


def _run(dep, params, t, x0=None, dt=None, method="rk4"):
    sched = dynamics.PlateSchedule(np.atleast_2d(np.asarray(dep, float)), np.zeros(1))
    return dynamics.simulate(t, sched, params, x0=x0, dt=dt, method=method)[0]


def _masses(dep, t, m_plate):
    return np.where(np.asarray(dep)[None, :] > np.asarray(t)[:, None], m_plate, 0.0)


def test_zero_damping_conserves_energy_over_10s():
    p = dynamics.StarParams(b1=0.0, b2=0.0)
    dep = [INF, 0.0, INF, 0.0, INF]  # unbalanced from the start: star and hinge both move a lot
    x0 = [0.3, 1.5, math.pi / 2 + 0.6, -0.5]
    t = np.linspace(0.0, 10.0, 2001)
    x = _run(dep, p, t, x0=x0, dt=1.0 / 1000.0)
    E = dynamics.energy(x, _masses(dep, t, p.m_plate), p)
    T = E - dynamics.energy(x * [1, 0, 1, 0], _masses(dep, t, p.m_plate), p)  # kinetic part
    assert np.ptp(x[:, 0]) > 3.0 and np.ptp(x[:, 2]) > 0.5  # it really moved
    drift = np.abs(E - E[0]).max()
    assert drift / abs(E[0]) < 1e-8
    assert drift / T.max() < 1e-8  # also against the kinetic energy, the stricter scale


@pytest.mark.parametrize("tau", [0.0, 0.4])
def test_damping_never_increases_energy(tau):
    p = dynamics.StarParams(tau_c1=tau, tau_c2=tau)
    dep = [INF, INF, 0.0, 0.0, 1.3]  # masses change at 1.3 s: energy is compared within each segment
    t = np.linspace(0.0, 6.0, 6001)
    x = _run(dep, p, t, x0=[0.0, 2.0, math.pi / 2 + 0.4, 0.0], dt=1.0 / 1000.0)
    for lo, hi in ((0.0, 1.3), (1.3, 6.0)):
        seg = (t > lo) & (t <= hi) if lo > 0 else (t <= hi)
        E = dynamics.energy(x[seg], _masses(dep, np.full(seg.sum(), 0.5 * (lo + hi)), p.m_plate), p)
        rises = np.diff(E)
        assert rises.max() <= 1e-10 * abs(E).max(), f"energy rose by {rises.max():.3e} J in ({lo}, {hi}]"
        assert E[-1] < E[0] - 1e-3  # and it really dissipated


@pytest.mark.parametrize("dep", [[INF] * 5, [0.0] * 5], ids=["five-plates", "no-plates"])
def test_balanced_star_does_not_rotate_while_hinge_swings(dep):
    p = dynamics.StarParams()
    t = np.linspace(0.0, 8.0, 801)
    x = _run(dep, p, t, x0=[0.0, 0.0, math.pi / 2 + 0.7, 0.0])
    assert np.ptp(x[:, 2]) > 1.0  # the hinge swings about +-0.7 rad
    assert np.abs(x[:, 0]).max() < 1e-12 and np.abs(x[:, 1]).max() < 1e-12


def _frequency(t, y):
    """Angular frequency from the mean spacing of upward zero crossings (linear interpolation)."""
    s = np.sign(y)
    idx = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    tc = t[idx] - y[idx] * (t[idx + 1] - t[idx]) / (y[idx + 1] - y[idx])
    return 2 * math.pi / np.mean(np.diff(tc))


def test_small_oscillation_matches_point_mass_pendulum():
    # A balanced star swings as a point mass at the star centre: omega = sqrt(g / L2),
    # whatever J_st (the star spins freely and stays decoupled).
    p = dynamics.StarParams(b1=0.0, b2=0.0, J_st=0.0)
    t = np.linspace(0.0, 20.0, 20001)
    x = _run([INF] * 5, p, t, x0=[0.0, 0.0, math.pi / 2 + 1e-4, 0.0], dt=1.0 / 1000.0)
    w = _frequency(t, x[:, 2] - math.pi / 2)
    assert w == pytest.approx(math.sqrt(p.g / p.L2), rel=1e-6)


def test_small_oscillation_with_arm_rod_matches_compound_pendulum():
    # Hinge arm as a uniform rod (spec arm_inertia): I = M L2^2 + m L2^2 / 3 about the pivot,
    # restoring moment (M L2 + m L2 / 2) g  ->  omega^2 = g (M + m/2) / (L2 (M + m/3)).
    p = dynamics.StarParams(b1=0.0, b2=0.0, arm_mass=6.0)
    t = np.linspace(0.0, 20.0, 20001)
    x = _run([INF] * 5, p, t, x0=[0.0, 0.0, math.pi / 2 + 1e-4, 0.0], dt=1.0 / 1000.0)
    M = p.m_st + 5 * p.m_plate
    expected = math.sqrt(p.g * (M + p.arm_mass / 2) / (p.L2 * (M + p.arm_mass / 3)))
    assert _frequency(t, x[:, 2] - math.pi / 2) == pytest.approx(expected, rel=1e-6)


def test_damped_hinge_decay_matches_linear_theory():
    # Balanced star: theta2'' = -(b1 + b2)/(M L2^2) theta2' - g/L2 theta2 (Eq. 3 damping on the hinge).
    p = dynamics.StarParams()
    M = p.m_st + 5 * p.m_plate
    t = np.linspace(0.0, 20.0, 20001)
    x = _run([INF] * 5, p, t, x0=[0.0, 0.0, math.pi / 2 + 1e-4, 0.0], dt=1.0 / 1000.0)
    sigma = (p.b1 + p.b2) / (2 * M * p.L2**2)
    wd = math.sqrt(p.g / p.L2 - sigma**2)
    eps = 1e-4 * np.exp(-sigma * t) * (np.cos(wd * t) + sigma / wd * np.sin(wd * t))
    assert np.abs(x[:, 2] - math.pi / 2 - eps).max() < 1e-10
