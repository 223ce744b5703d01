"""`platform report`: CSV one row a trial, figures, Parquet; bad input exits 2."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from motorlab.cli import main


def test_report_writes_trials_aggregates_figures_and_parquet(two_sessions, tmp_path, capsys):
    folder, sessions = two_sessions
    out = tmp_path / "report"
    rc = main(["report", *[str(p) for p, _ in sessions], "-o", str(out), "--parquet"])
    assert rc == 0
    printed = capsys.readouterr().out
    trials = pd.read_csv(out / "trials.csv")
    n_trials = sum(len(truth.trials) for _, truth in sessions)
    assert len(trials) == n_trials  # one row a trial
    for _, truth in sessions:
        mine = trials[trials["participant"] == truth.participant].set_index("trial_index")
        for trial in truth.trials:
            assert mine.loc[trial.index, "n_shots"] == len(trial.shots)
            assert mine.loc[trial.index, "total_time_s"] == pytest.approx(trial.activator_delay_s + trial.shots[-1].t_trial)
    agg = pd.read_csv(out / "aggregates.csv")
    assert agg["n_trials"].sum() == n_trials
    assert set(agg["participant"]) == {"P01", "P02"}
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "hit_offsets.png" in pngs and "splits_by_condition.png" in pngs and "star_at_first_shot.png" in pngs
    faced = pd.read_csv(out / "star_at_first_shot.csv")
    assert len(faced) == n_trials and faced["first_shot_t"].tolist() == pytest.approx(
        [t.shots[0].t_trial for _, truth in sessions for t in truth.trials])
    per_condition = pd.read_csv(out / "star_at_first_shot_by_condition.csv")
    assert per_condition["practice"].tolist()[-1] and not per_condition["practice"].tolist()[0]  # practice apart
    assert per_condition["n_trials"].sum() == n_trials
    assert sum(p.startswith("angles_") for p in pngs) == 2  # one trial figure per session
    for p in out.glob("*.png"):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert str(p) in printed
    back = pd.read_parquet(out / "parquet" / "trials.parquet")
    assert len(back) == n_trials
    pd.testing.assert_series_equal(back["total_time_s"], trials["total_time_s"], check_exact=False, rtol=1e-12)
    hits = pd.read_parquet(out / "parquet" / "hits.parquet")
    assert len(hits) == sum(len(t.logged["/hits"]) for _, t in sessions)


def test_report_bad_input_exits_2_without_traceback(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope.mcap"), "-o", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "nope.mcap" in err and "Traceback" not in err
    bogus = tmp_path / "bogus.mcap"
    bogus.write_bytes(b"PK\x03\x04 not an mcap")
    assert main(["report", str(bogus), "-o", str(tmp_path / "r")]) == 2
    assert "not an MCAP" in capsys.readouterr().err



def test_report_output_that_cannot_be_a_directory_exits_2(two_sessions, tmp_path, capsys):
    log = str(two_sessions[1][0][0])
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out in (blocker, blocker / "sub"):
        assert main(["report", log, "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert "not a directory" in err.replace("\n", " ").lower() and "Traceback" not in err


def test_report_on_another_target_plugin(tmp_path):
    """A one-plate pendulum target (state theta, omega; one shape 'plate'): nothing Death-Star specific is assumed."""
    from motorlab.logging import SessionLog

    from motorlab_analysis import figures, load_session

    path = tmp_path / "swing.mcap"
    ns = 1_000_000_000
    with SessionLog(path) as log:
        log.metadata("session", {"participant": "S1"})
        base = {"trial_index": 0, "trial_key": "k0", "participant": "S1", "block": "b", "condition": "c"}
        log.write("/trial", {**base, "event": "prepare", "t_ns": 0, "params": {"target_params": {"length_m": 1.0}}}, 0)
        log.write("/trial", {**base, "event": "activator_hit", "t_ns": ns // 2}, ns // 2)
        log.write("/trial", {**base, "event": "motion_start", "t_ns": ns}, ns)
        thetas = [0.3 * np.cos(2 * np.pi * k / 100) for k in range(200)]
        for k, th in enumerate(thetas):
            t = k / 100
            log.write("/target/state", {"trial_index": 0, "t": t, "state": {"theta": th, "omega": 0.0, "down": False}},
                      ns + int(t * ns))
            log.write("/target/shapes", {"trial_index": 0, "t": t, "shapes": [
                {"id": "plate", "x": 500 + 100 * np.sin(th), "y": 300.0, "radius": 25.0, "active": True}]}, ns + int(t * ns))
        log.write("/hits", {"trial_index": 0, "phase": "motion", "t_ns": ns + int(0.5 * ns), "t_trial": 0.5,
                            "x": 500 + 100 * np.sin(thetas[50]) + 3, "y": 304.0, "target_id": "plate",
                            "miss_distance_px": -20.0, "nearest_id": "plate", "sensor": "s", "latency_s": 0.0},
                  ns + int(0.5 * ns))
        log.write("/trial", {**base, "event": "end", "t_ns": 3 * ns, "outcome": {"end_reason": "all_down"}}, 3 * ns)
    rc = main(["report", str(path), "-o", str(tmp_path / "r"), "--all-trials"])
    assert rc == 0
    assert {p.name for p in (tmp_path / "r").glob("*_trial0.png")} == {"angles_S1_swing_trial0.png", "plates_S1_swing_trial0.png"}
    trials = pd.read_csv(tmp_path / "r" / "trials.csv")
    assert trials.loc[0, "total_time_s"] == pytest.approx(1.0) and trials.loc[0, "param_length_m"] == 1.0
    ax = figures.plot_angles(load_session(path)).axes[0]
    (line,) = [ln for ln in ax.lines if ln.get_label() == "theta"]
    np.testing.assert_allclose(line.get_ydata(), thetas)
    offsets = pd.read_csv(tmp_path / "r" / "shots.csv")
    assert list(offsets["target_id"]) == ["plate"]
