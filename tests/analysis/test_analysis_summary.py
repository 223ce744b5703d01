"""Summary values against a scripted session whose hits and misses are known."""

from __future__ import annotations

import numpy as np
import pytest

from motorlab_analysis import load_session
from motorlab_analysis.summary import aggregate, hit_offsets, shot_table, trial_summary
from scripted_session import PLATE_RADIUS_PX


def _expected_splits(trial):
    """From the script: first split from the activator hit, then shot to shot."""
    times = [trial.activator_delay_s + s.t_trial for s in trial.shots]  # seconds since the activator hit
    return [times[0]] + list(np.diff(times))


def test_trial_rows_match_the_script(scripted):
    path, truth = scripted
    summary = trial_summary(load_session(path)).set_index("trial_index")
    assert len(summary) == len(truth.trials)
    for trial in truth.trials:
        row = summary.loc[trial.index]
        plates = [s.plate for s in trial.shots if s.plate is not None]
        assert row["participant"] == truth.participant
        assert (row["block"], row["condition"], bool(row["practice"])) == (trial.block, trial.condition, trial.practice)
        assert row["param_b1"] == trial.b1
        assert row["t_activator_s"] == pytest.approx(trial.t_activator_s, abs=1e-9)
        assert row["activator_delay_s"] == pytest.approx(trial.activator_delay_s, abs=1e-9)
        assert row["activator_misses"] == trial.pre_activator_misses
        assert row["n_shots"] == len(trial.shots)
        assert row["n_hits"] == len(plates)
        assert row["n_misses"] == len(trial.shots) - len(plates)
        assert row["plate_order"] == "-".join(map(str, plates))
        splits = _expected_splits(trial)
        for k, shot in enumerate(trial.shots, start=1):
            assert row[f"shot{k}_t"] == pytest.approx(shot.t_trial, abs=1e-9)
            assert row[f"shot{k}_target"] == (f"plate{shot.plate}" if shot.plate else "miss")
            assert row[f"shot{k}_split_s"] == pytest.approx(splits[k - 1], abs=1e-8)
        assert row["total_time_s"] == pytest.approx(trial.activator_delay_s + trial.shots[-1].t_trial, abs=1e-8)
        assert row["total_time_s"] == pytest.approx(sum(splits), abs=1e-8)
        # from motion start: the delay is not in it
        assert row["motion_time_s"] == pytest.approx(trial.shots[-1].t_trial, abs=1e-8)
        if trial.aborted_reason:
            assert row["status"] == "aborted" and row["abort_reason"] == trial.aborted_reason
        else:
            assert row["status"] == "completed"
            assert row["outcome_end_reason"] == ("all_down" if len(plates) == 5 else "timeout")


def test_shot_table_marks_hits_and_misses(scripted):
    path, truth = scripted
    shots = shot_table(load_session(path))
    want = [(t.index, k, s.plate) for t in truth.trials for k, s in enumerate(t.shots, start=1)]
    got = list(zip(shots["trial_index"], shots["shot"], shots["plate"]))
    assert len(got) == len(want)
    for (ti, k, plate), (gi, gk, gp) in zip(want, got):
        assert (ti, k) == (gi, gk)
        assert (np.isnan(gp) if plate is None else gp == plate)
    assert list(shots["hit"]) == [p is not None for *_, p in want]


def test_aggregates_match_the_script(scripted):
    path, truth = scripted
    agg = aggregate(trial_summary(load_session(path))).set_index(["block", "condition"])
    for (block, condition), g in agg.iterrows():
        trials = [t for t in truth.trials if t.block == block and t.condition == condition]
        shots = [s for t in trials for s in t.shots]
        done = [t for t in trials if not t.aborted_reason]
        assert g["n_trials"] == len(trials)
        assert g["n_completed"] == len(done)
        assert g["hit_rate"] == pytest.approx(sum(s.plate is not None for s in shots) / len(shots))
        assert g["mean_total_time_s"] == pytest.approx(np.mean([t.activator_delay_s + t.shots[-1].t_trial for t in done]))
        all_splits = [x for t in trials for x in _expected_splits(t)]
        assert g["mean_split_s"] == pytest.approx(np.mean(all_splits))
    by_condition = aggregate(trial_summary(load_session(path)), by=("condition",))
    assert set(by_condition["condition"]) == {t.condition for t in truth.trials}


def test_hit_offsets_recover_the_scripted_offsets(scripted):
    path, truth = scripted
    offsets = hit_offsets(load_session(path))
    script = [s for t in truth.trials for s in t.shots]
    assert len(offsets) == len(script)
    for shot, row in zip(script, offsets.itertuples(index=False)):
        if shot.plate is None:  # scripted misses land 2.5 radii right of the nearest plate's centre
            assert row.r_over_radius == pytest.approx(2.5, abs=0.01)
        else:
            # 60 Hz frames, linear interpolation between them: within 0.1 px of the truth
            assert row.dx_px == pytest.approx(shot.dx, abs=0.1)
            assert row.dy_px == pytest.approx(shot.dy, abs=0.1)
            assert row.radius == PLATE_RADIUS_PX


def test_resumed_session_parts_pool_into_one_session_with_attempts(tmp_path):
    """Part 1 dies during trial 2; part 2 (clock restarted at 0) reruns trial 2 and runs trial 3."""
    from dataclasses import replace
    from unittest import mock

    from scripted_session import ScriptedSession, default_trials, write_session

    t0, t1, t2, t3 = default_trials(0)
    folder = tmp_path / "P07"
    folder.mkdir()
    died = replace(t2, incomplete=True, shots=t2.shots[:2])
    rerun = replace(t2, t_prepare_s=1.0)
    later = replace(t3, t_prepare_s=6.0)
    with mock.patch("os.fsync"):
        write_session(folder / "session-1.mcap", ScriptedSession("P07", [t0, t1, died]))
        write_session(folder / "session-1.part2.mcap", ScriptedSession("P07", [rerun, later], part=2))
    data = load_session(folder)
    assert list(data.sessions["part"]) == [1, 2] and set(data.sessions["session"]) == {"P07/session-1"}
    summary = trial_summary(data).set_index(["trial_index", "attempt"])
    assert list(summary.index) == [(0, 1), (1, 1), (2, 1), (2, 2), (3, 1)]
    first, second = summary.loc[(2, 1)], summary.loc[(2, 2)]
    assert (first["part"], first["status"], first["n_shots"]) == (1, "incomplete", 2)
    assert (second["part"], second["status"], second["n_shots"]) == (2, "completed", len(t2.shots))
    assert second["total_time_s"] == pytest.approx(t2.activator_delay_s + t2.shots[-1].t_trial, abs=1e-8)
    assert summary.loc[(3, 1), "status"] == "aborted"
    assert (summary["session"] == "P07/session-1").all()


def test_summary_from_the_summary_topics_alone_is_the_same(scripted):
    """Loading only /trial and /hits (fast pooling) gives the same trial table as loading everything."""
    from motorlab_analysis.loader import SUMMARY_TOPICS

    path, _ = scripted
    light = load_session(path, topics=SUMMARY_TOPICS)
    assert light.topics == sorted(SUMMARY_TOPICS)
    full = trial_summary(load_session(path))
    import pandas as pd

    pd.testing.assert_frame_equal(trial_summary(light), full)
