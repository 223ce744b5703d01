"""`platform export`: the Hive dataset, the DuckDB queries of docs/export.md against the pandas loader, dask."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import dask.dataframe as dd
import duckdb
import numpy as np
import pandas as pd
import pytest

from motorlab.testing import relabel_log
from motorlab_analysis import load_session
from motorlab_analysis.dataset import TABLES
from motorlab_analysis.summary import aggregate, shot_table, trial_summary

REPO = Path(__file__).resolve().parents[2]
DOC = REPO / "docs" / "export.md"


def _doc_queries() -> dict[str, str]:
    blocks = re.findall(r"```sql\n(.*?)```", DOC.read_text(), flags=re.S)
    out = {}
    for sql in blocks:
        name = re.match(r"-- query: (\w+)", sql)
        assert name, f"every SQL block of {DOC.name} names itself (-- query: NAME) so that a test can check it"
        out[name.group(1)] = sql
    return out


@pytest.fixture(scope="module")
def study(interop_run, tmp_path_factory):
    """Two participants (the run's log and a relabelled copy) exported by the command line."""
    folder = tmp_path_factory.mktemp("export")
    logs = folder / "logs"
    (logs / "P01").mkdir(parents=True)
    (logs / "P02").mkdir()
    first = logs / "P01" / "session-1.mcap"
    first.write_bytes(interop_run.log.read_bytes())
    relabel_log(str(first), str(logs / "P02" / "session-1.mcap"), "P02")
    out = folder / "dataset"
    done = subprocess.run([sys.executable, "-m", "motorlab.cli", "export", str(logs), "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return logs, out


def test_hive_layout(study, interop_run):
    logs, out = study
    for table in TABLES:
        files = sorted(p.relative_to(out).as_posix() for p in (out / table).rglob("*.parquet"))
        assert files == [f"{table}/study={interop_run.study}/participant={p}/session=1/part-1.parquet" for p in ("P01", "P02")]


def _sql(name: str, out: Path) -> pd.DataFrame:
    return duckdb.sql(_doc_queries()[name].replace("DIR", out.as_posix())).df()


def test_the_docs_queries_return_what_the_pandas_loader_computes(study):
    logs, out = study
    data = load_session(logs)
    queries = _doc_queries()
    assert set(queries) == {"completion_by_condition", "hit_rate_by_participant", "dropped_frames_by_session"}

    got = _sql("completion_by_condition", out)
    want = aggregate(trial_summary(data), by=("condition",)).sort_values("condition")
    assert list(got["condition"]) == list(want["condition"])
    np.testing.assert_allclose(got["mean_total_time_s"], want["mean_total_time_s"], rtol=1e-12)
    assert list(got["n_trials"]) == list(want["n_completed"])

    got = _sql("hit_rate_by_participant", out)
    shots = shot_table(data)
    want = shots.groupby(["participant", "condition"], sort=True)["hit"].agg(["count", "mean"]).reset_index()
    assert list(zip(got["participant"], got["condition"])) == list(zip(want["participant"], want["condition"]))
    assert list(got["n_shots"]) == list(want["count"])
    np.testing.assert_allclose(got["hit_rate"], want["mean"], rtol=1e-12)

    got = _sql("dropped_frames_by_session", out)
    frames = data.frames
    want = frames.groupby("participant", sort=True)["dropped"].agg(["count", "mean"]).reset_index()
    assert list(got["participant"]) == list(want["participant"]) and set(got["session"]) == {1}
    assert list(got["frames"]) == list(want["count"])
    np.testing.assert_allclose(got["dropped_share"], want["mean"], rtol=1e-12)


def test_conditions_are_joined_onto_trials_and_hits(study):
    logs, out = study
    trials = duckdb.sql(f"SELECT * FROM read_parquet('{out.as_posix()}/trials/**/*.parquet', hive_partitioning = true)").df()
    by_name = {"short-delay": 0.3, "high-damping": None}  # protocols/pilot.yaml
    for row in trials.itertuples():
        want = by_name[row.condition]
        assert (np.isnan(row.condition_activator_delay_s) if want is None else row.condition_activator_delay_s == want)
    assert set(trials.loc[trials.condition == "high-damping", "param_b1"]) == {3.0}
    hits = duckdb.sql(f"SELECT * FROM read_parquet('{out.as_posix()}/hits/**/*.parquet', hive_partitioning = true)").df()
    raw = load_session(logs).hits
    assert len(hits) == len(raw)
    merged = hits.merge(trials[["participant", "part", "trial_index", "condition", "param_b1"]], on=["participant", "part", "trial_index"], suffixes=("", "_trial"))
    assert len(merged) == len(hits)
    assert (merged["condition"] == merged["condition_trial"]).all() and (merged["param_b1"] == merged["param_b1_trial"]).all()


def test_dask_reads_the_same_dataset(study):
    logs, out = study
    data = load_session(logs)
    state = dd.read_parquet(str(out / "target_state"))
    peak = state.groupby("participant")["theta2"].max().compute().sort_index()
    want = data.state.groupby("participant")["theta2"].max().sort_index()
    assert list(peak.index.astype(str)) == list(want.index)
    np.testing.assert_array_equal(peak.to_numpy(), want.to_numpy())


def test_exporting_a_log_again_replaces_its_rows(study):
    logs, out = study
    from motorlab_analysis.dataset import export_log

    query = f"SELECT participant, count(*) AS n FROM read_parquet('{out.as_posix()}/hits/**/*.parquet', hive_partitioning = true) GROUP BY 1 ORDER BY 1"
    before = duckdb.sql(query).df()
    export_log(logs / "P02" / "session-1.mcap", out)
    export_log(logs / "P02" / "session-1.mcap", out)
    pd.testing.assert_frame_equal(duckdb.sql(query).df(), before)


def test_a_resumed_sessions_parts_share_its_partition(study, tmp_path):
    logs, out = study
    from motorlab_analysis.dataset import export_log

    part2 = tmp_path / "P02" / "session-1.part2.mcap"
    part2.parent.mkdir()
    relabel_log(str(logs / "P02" / "session-1.mcap"), str(part2), "P02", part=2)
    target = tmp_path / "dataset"
    first = export_log(logs / "P02" / "session-1.mcap", target)
    second = export_log(part2, target)
    assert first.partition == second.partition
    files = sorted(p.relative_to(target / "trials").as_posix() for p in (target / "trials").rglob("*.parquet"))
    assert files == [f"{first.partition}/part-1.parquet", f"{first.partition}/part-2.parquet"]
    parts = duckdb.sql(f"SELECT part, count(*) AS n FROM read_parquet('{target.as_posix()}/trials/**/*.parquet', hive_partitioning = true) GROUP BY 1 ORDER BY 1").df()
    assert list(parts["part"]) == [1, 2] and parts["n"].iloc[0] == parts["n"].iloc[1]


def test_bad_input_is_exit_2_without_traceback(tmp_path):
    done = subprocess.run([sys.executable, "-m", "motorlab.cli", "export", str(tmp_path / "missing"), "-o", str(tmp_path / "d")],
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr and "missing" in done.stderr
