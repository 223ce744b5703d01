"""Figures are drawn from the right data: the plotted arrays are checked, not only the files."""

from __future__ import annotations

import numpy as np
import pytest

from deathstar import dynamics
from motorlab_analysis import load_session
from motorlab_analysis import figures
from motorlab_analysis.summary import shot_table
from scripted_session import PLATE_RADIUS_PX


@pytest.fixture(scope="module")
def data(scripted):
    return load_session(scripted[0])


def _line(ax, label):
    (line,) = [ln for ln in ax.lines if ln.get_label() == label]
    return np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)


def _collection(ax, label):
    (coll,) = [c for c in ax.collections if c.get_label() == label]
    return np.asarray(coll.get_offsets(), float)


def test_angles_figure_plots_the_logged_motion_and_the_shots_on_it(data, scripted):
    _, truth = scripted
    trial = truth.trials[1]  # the default: the first non-practice trial
    fig = figures.plot_angles(data)
    ax = fig.axes[0]
    logged = [m for _, m in truth.logged["/target/state"] if m["trial_index"] == trial.index]
    t, theta1 = _line(ax, "theta1")
    np.testing.assert_array_equal(t, [m["t"] for m in logged])
    np.testing.assert_array_equal(theta1, [m["state"]["theta1"] for m in logged])
    ts, y1 = _line(ax, "theta1 shots")
    np.testing.assert_allclose(ts, [s.t_trial for s in trial.shots], atol=1e-12)
    # The circles sit on the target's motion at the shot times: compare with the EOM itself.
    hits = [(s.t_trial, s.plate) for s in trial.shots if s.plate is not None]
    exact = dynamics.simulate_events(hits, np.array(ts), dynamics.StarParams(b1=trial.b1))
    np.testing.assert_allclose(y1, exact[:, 0], atol=2e-3)
    _, y2 = _line(ax, "theta2 shots")
    np.testing.assert_allclose(y2, exact[:, 2], atol=2e-3)


def test_plate_trajectories_plot_the_shapes_and_the_hit_locations(data, scripted):
    _, truth = scripted
    trial = truth.trials[2]
    fig = figures.plot_plate_trajectories(data, trial_index=trial.index)
    ax = fig.axes[0]
    frames = [m for _, m in truth.logged["/target/shapes"] if m["trial_index"] == trial.index]
    for pid in ("plate1", "plate4"):
        up = [s for m in frames for s in m["shapes"] if s["id"] == pid and s["active"]]
        x, y = _line(ax, pid)
        np.testing.assert_array_equal(x, [s["x"] for s in up])
        np.testing.assert_array_equal(y, [s["y"] for s in up])
    hits = [m for _, m in truth.logged["/hits"] if m["trial_index"] == trial.index and m["phase"] == "motion"]
    for plate in (1, 5):
        on = [m for m in hits if m["target_id"] == f"plate{plate}"]
        np.testing.assert_array_equal(_collection(ax, f"hits on plate{plate}"), [[m["x"], m["y"]] for m in on])
    misses = _collection(ax, "misses")
    assert len(misses) == sum(s.plate is None for s in trial.shots)


def _group(trial) -> str:
    """The figures' group of a trial: practice apart from the experimental conditions."""
    return f"practice: {trial.condition}" if trial.practice else trial.condition


def test_hit_offset_figure_plots_offsets_in_plate_radii(data, scripted):
    _, truth = scripted
    ax = figures.plot_hit_offsets(data).axes[0]
    for group in {_group(t) for t in truth.trials}:
        shots = [s for t in truth.trials if _group(t) == group for s in t.shots if s.plate is not None]
        got = _collection(ax, group)
        coll = next(c for c in ax.collections if c.get_label() == group)
        assert (coll.get_facecolor().size == 0 or coll.get_facecolor()[0][3] == 0) == group.startswith("practice")
        inside = got[np.hypot(got[:, 0], got[:, 1]) < 1.0]  # misses plot outside the unit circle
        np.testing.assert_allclose(inside, [[s.dx / PLATE_RADIUS_PX, s.dy / PLATE_RADIUS_PX] for s in shots], atol=0.005)


def test_split_figure_plots_first_shots_and_splits_by_condition(data, scripted):
    _, truth = scripted
    first_ax, between_ax = figures.plot_split_distributions(shot_table(data)).axes
    practice = sorted({_group(t) for t in truth.trials if t.practice})
    names = practice + sorted({_group(t) for t in truth.trials if not t.practice})  # practice first, apart
    assert practice == ["practice: baseline"]
    for ax in (first_ax, between_ax):
        assert [tick.get_text().replace("\n", " ") for tick in ax.get_xticklabels()] == names
        assert "practice apart" in ax.get_xlabel()
        assert [ln.get_xdata()[0] for ln in ax.lines if ln.get_linestyle() == ":"] == [1.5]  # the divider
    for k, condition in enumerate(names, start=1):
        times = [[t.activator_delay_s + s.t_trial for s in t.shots] for t in truth.trials if _group(t) == condition]
        first = _collection(first_ax, condition)
        np.testing.assert_allclose(first[:, 1], [ts[0] for ts in times], atol=1e-8)
        between = _collection(between_ax, condition)
        np.testing.assert_allclose(between[:, 1], [x for ts in times for x in np.diff(ts)], atol=1e-8)
        assert np.all(np.abs(between[:, 0] - k) <= 0.15)


def test_unknown_trial_is_bad_input(data):
    from motorlab.errors import BadInput

    with pytest.raises(BadInput, match="valid trials"):
        figures.plot_angles(data, trial_index=99)


def test_model_overlay_is_the_eom_for_the_logged_parameters(data, scripted):
    """With the fixture's own departures the overlay must reproduce the logged motion (same EOM,
    parameters read back from the prepare event); with the default (hit + delay) it differs."""
    _, truth = scripted
    trial = truth.trials[2]  # b1 = 2.0: a parameter that differs from Table 1
    ax = figures.plot_angles(data, trial_index=trial.index, model=True).axes[0]
    t, logged = _line(ax, "theta1")
    hits = [(s.t_trial, s.plate) for s in trial.shots if s.plate is not None]
    departures = dynamics.departure_times(hits, 0.1)  # how the fixture made its motion
    x = figures.deathstar_model(data, data.sessions["session"][0], trial.index, t, departures=departures)
    np.testing.assert_allclose(x[:, 0], logged, atol=1e-6)
    _, model = _line(ax, "theta1 model, no sensor latency")
    assert np.max(np.abs(model - logged)) > 1e-3  # the fixture drops plate 4 at t = 0, the model at its hit + 0.1 s
    # the figure says why the model leads the run, with the logged sensor latency
    note = ax.get_title().replace("\n", " ")
    assert "model leads the run" in note and "sensor" in note and "latency: median 12 ms" in note
