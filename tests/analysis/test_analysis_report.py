"""`platform report`: CSV one row a trial, figures, Parquet; bad input exits 2."""

from __future__ import annotations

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
    assert "hit_offsets.png" in pngs and "splits_by_condition.png" in pngs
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
