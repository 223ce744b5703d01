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


def test_outcome_map_has_a_categorical_key_and_names_the_impossible_region(tmp_path):
    grid = np.array([0.3, 0.5, 0.7])
    m = sweeps.shot_time_map(grid, grid, t_end=3.0)
    assert (m["turns_over_top"][np.less.outer(grid, grid).T == False] == -1).all()  # noqa: E712  third <= second
    fig = sweeps.map_figure(m)
    try:
        (ax,) = fig.axes  # no colour bar axis: the outcome is a category, not a 0-1 scale
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels[0] == "falls back (never over the top)"
        assert any(lab.startswith("impossible: third shot not after the second") for lab in labels)
    finally:
        sweeps._plt().close(fig)
    peak = sweeps.map_figure(m, "peak_theta1")
    try:
        assert len(peak.axes) == 2 and "rad" in peak.axes[1].get_ylabel()  # a continuous measure keeps its bar
    finally:
        sweeps._plt().close(peak)
    sweeps.plot_map(m, str(tmp_path / "map.png"))
    assert (tmp_path / "map.png").read_bytes()[:4] == b"\x89PNG"


def test_fig11_legends_state_the_colouring_rule():
    res = sweeps.fig11(np.array([0.53, 0.54, 0.55, 0.56]), t_end=4.0)
    fig = sweeps.fig11_figure(res, n_traces=4)
    try:
        left, right = fig.axes
        assert "solid: spins over the top, dashed: falls back" in left.get_legend().get_title().get_text()
        styles = {ln.get_label(): ln.get_linestyle() for ln in left.lines}
        assert all((s == "-") == ("spins over" in lab) for lab, s in styles.items())
        texts = " ".join(t.get_text() for t in right.get_legend().get_texts())
        assert "spins over the top (red)" in texts and "black: falls back" in texts
    finally:
        sweeps._plt().close(fig)
