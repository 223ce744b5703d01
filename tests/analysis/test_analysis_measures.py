"""The trial measures and the star's state at the first shot against a scripted session's truth.

The script fixes when the activator was hit, when motion started, every
shot's trial time and plate, and (by the target's rule) every plate's
departure, so each measure has an exact expected value.
"""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest

from deathstar import dynamics
from motorlab_analysis import load_session
from motorlab_analysis.star_state import by_condition, star_at_shots
from motorlab_analysis.summary import shot_table, trial_summary
from scripted_session import ScriptedSession, ScriptedTrial, Shot, write_session

DELAY = 0.1  # Table 1 shot_to_departure_s, the scripted target's


def _last_plate_shot(trial: ScriptedTrial) -> float:
    return max(s.t_trial for s in trial.shots)


def test_times_from_activator_motion_start_and_first_departure_are_exact(scripted):
    path, truth = scripted
    table = trial_summary(load_session(path)).set_index("trial_index")
    for trial in truth.trials:
        row = table.loc[trial.index]
        last = _last_plate_shot(trial)
        first_plate = min(s.t_trial for s in trial.shots if s.plate is not None)
        assert row["total_time_s"] == pytest.approx(trial.activator_delay_s + last, abs=1e-9)
        assert row["motion_time_s"] == pytest.approx(last, abs=1e-9)
        assert row["departure_time_s"] == pytest.approx(last - (first_plate + DELAY), abs=1e-9)
        assert row["first_shot_s"] == pytest.approx(trial.activator_delay_s + trial.shots[0].t_trial, abs=1e-9)
        # motion time differs from total time by exactly the delay the condition set
        assert row["total_time_s"] - row["motion_time_s"] == pytest.approx(trial.activator_delay_s, abs=1e-9)


@pytest.fixture(scope="module")
def delay_shot_session(tmp_path_factory):
    """Two trials of one participant: plate 4 shot in a 1.0 s activator delay (star held), and a
    0.3 s delay whose first shot comes after the release."""
    held = ScriptedTrial(0, "main", "long-delay", False, 1.03, 1.0, 0.8, 1.0,
                         [Shot(-0.3, 4), Shot(0.41, 1), Shot(0.83, None), Shot(1.2, 5), Shot(1.6, 2), Shot(2.0, 3)])
    moving = ScriptedTrial(1, "main", "short-delay", False, 1.03, 8.0, 0.8, 0.3,
                           [Shot(0.37, 4), Shot(0.74, 1), Shot(1.1, 5), Shot(1.5, 2), Shot(1.9, 3)])
    path = tmp_path_factory.mktemp("delay") / "P01.mcap"
    with mock.patch("os.fsync"):
        truth = write_session(path, ScriptedSession(participant="P01", trials=[held, moving]))
    return path, truth


def test_a_shot_in_the_activator_delay_is_a_shot_with_its_negative_trial_time(delay_shot_session):
    path, truth = delay_shot_session
    data = load_session(path)
    shots = shot_table(data)
    first = shots[(shots["trial_index"] == 0) & (shots["shot"] == 1)].iloc[0]
    assert first["t_trial"] == pytest.approx(-0.3) and first["target_id"] == "plate4"
    assert first["since_activator_s"] == pytest.approx(1.0 - 0.3, abs=1e-9)
    row = trial_summary(data).set_index("trial_index").loc[0]
    assert row["plate_order"] == "4-1-5-2-3" and row["n_shots"] == 6 and row["n_hits"] == 5
    assert row["motion_time_s"] == pytest.approx(2.0, abs=1e-9)
    assert row["departure_time_s"] == pytest.approx(2.0, abs=1e-9)  # plate 4 left the held star: at 0


def test_star_at_the_first_shot_is_the_held_pose_or_the_logged_swing(delay_shot_session):
    path, truth = delay_shot_session
    faced = star_at_shots(load_session(path)).set_index("trial_index")
    held = faced.loc[0]
    assert bool(held["first_shot_held"]) and held["first_shot_t"] == pytest.approx(-0.3)
    assert held["first_shot_hinge_deg"] == pytest.approx(0.0, abs=1e-9)  # hanging (the script starts at rest)
    assert held["first_shot_hinge_rate_dps"] == 0.0 and bool(held["plate4_held"])
    moving = faced.loc[1]
    assert not bool(moving["first_shot_held"])
    # independent truth: the one EOM at the shot's exact time, from the script's shots
    trial = truth.trials[1]
    x = dynamics.simulate_events([(s.t_trial, s.plate) for s in trial.shots if s.plate], np.array([0.37]))[0]
    assert moving["first_shot_hinge_deg"] == pytest.approx(np.degrees(x[2] - np.pi / 2), abs=0.05)
    assert moving["first_shot_hinge_rate_dps"] == pytest.approx(np.degrees(x[3]), abs=0.5)
    assert moving["first_shot_star_rate_dps"] == pytest.approx(np.degrees(x[1]), abs=0.5)
    table = by_condition(faced.reset_index())
    assert list(table["condition"]) == ["short-delay", "long-delay"]  # sorted by delay
    assert list(table["first_shot_held_share"]) == [0.0, 1.0]
