"""Export and query time for many sessions: `platform export` and the DuckDB queries of docs/export.md.

Usage: python benchmarks/bench_export.py LOG.mcap [--sessions 100]

Copies LOG.mcap (a pilot log) under N distinct participant ids
(motorlab.testing.relabel_log), exports them into one dataset, runs the
docs' queries with DuckDB, and compares with the baseline measured in the
same run: loading the same N logs with the pandas loader and computing the
same per-condition completion time (summary.trial_summary + aggregate).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("log", type=Path)
    ap.add_argument("--sessions", type=int, default=100)
    args = ap.parse_args()
    import duckdb

    from motorlab.testing import relabel_log
    from motorlab_analysis import load_session
    from motorlab_analysis.dataset import export_dataset
    from motorlab_analysis.summary import aggregate, trial_summary

    queries = dict(re.findall(r"```sql\n-- query: (\w+)\n(.*?)```", (REPO / "docs" / "export.md").read_text(), flags=re.S))
    with tempfile.TemporaryDirectory() as tmp:
        logs = Path(tmp) / "logs"
        for k in range(args.sessions):
            folder = logs / f"S{k:03d}"
            folder.mkdir(parents=True)
            relabel_log(str(args.log), str(folder / "session-1.mcap"), f"S{k:03d}")
        size = sum(p.stat().st_size for p in logs.rglob("*.mcap"))
        out = Path(tmp) / "dataset"
        a = time.perf_counter()
        export_dataset([logs], out, progress=lambda d: print(".", end="", file=sys.stderr, flush=True))
        t_export = time.perf_counter() - a
        print(file=sys.stderr)
        parquet = sum(p.stat().st_size for p in out.rglob("*.parquet"))
        print(f"export: {args.sessions} sessions ({size / 1e6:.1f} MB of logs) in {t_export:.1f} s "
              f"({t_export / args.sessions * 1e3:.0f} ms a session), dataset {parquet / 1e6:.1f} MB")
        times = {}
        for name, sql in queries.items():
            a = time.perf_counter()
            rows = len(duckdb.sql(sql.replace("DIR", out.as_posix())).df())
            times[name] = time.perf_counter() - a
            print(f"duckdb {name}: {times[name] * 1e3:.0f} ms ({rows} rows)")
        a = time.perf_counter()
        aggregate(trial_summary(load_session([logs], topics=("/trial", "/hits"))), by=("condition",))
        t_pandas = time.perf_counter() - a
        q = times["completion_by_condition"]
        print(f"baseline, pandas loader over the same logs (trial and hit topics only): {t_pandas:.2f} s; "
              f"duckdb on the dataset is {t_pandas / q:.0f}x faster for mean completion time per condition")


if __name__ == "__main__":
    main()
