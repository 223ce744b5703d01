"""Outcome measures of the sweeps, on trajectories whose answer is known by construction."""

import math

import numpy as np

from deathstar import dynamics, sweeps
from deathstar.eom import ARM_COS, ARM_SIN


def test_turns_over_top_counts_mass_centre_passing_above_the_axle():
    # Plates 1 and 5 left on: their mass centre is at theta1 - 36 deg from straight up.
    dep = np.array([[np.inf, 0.0, 0.0, 0.0, np.inf]])
    assert sweeps.com_angle_offset(dep, 1.0)[0] == np.arctan2(ARM_SIN[[0, 4]].sum(), ARM_COS[[0, 4]].sum())
    assert math.isclose(sweeps.com_angle_offset(dep, 1.0)[0], -math.radians(36), abs_tol=1e-12)
    t = np.linspace(0, 10, 1001)
    top = math.radians(36)  # theta1 at which the mass centre is straight up
    cases = {
        0: 0.5 * np.sin(t),  # swings, never reaches the top
        1: np.minimum(t, 2.0),  # passes the top once and stays over
        2: np.where(t < 5, t * (top + 2 * math.pi + 0.3) / 5, top + 2 * math.pi + 0.3),  # top, then once more round
    }
    for expected, th1 in cases.items():
        x = np.zeros((1, t.size, 4))
        x[0, :, 0] = th1
        assert sweeps.outcomes(x, t, dep)["turns_over_top"][0] == expected
    x = np.zeros((1, t.size, 4))
    x[0, :, 0] = 0.5 * np.sin(t)
    assert sweeps.outcomes(x, t, dep)["peak_theta1"][0] == np.abs(0.5 * np.sin(t)).max()


def test_fig11_both_outcomes_and_a_bifurcation():
    res = sweeps.fig11(np.array([0.50, 0.53, 0.54, 0.55, 0.56, 0.60]), t_end=5.0)
    assert list(res.turns_over_top > 0) == [False, False, False, True, True, True]
    assert res.bifurcation_s == 0.545
