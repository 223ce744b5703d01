"""`platform report LOG.mcap [LOG2.mcap ...] -o DIR` (docs/spec/cli.md)."""

from __future__ import annotations


def register(sub) -> None:
    p = sub.add_parser(
        "report",
        help="per-trial summary tables (CSV) and figures (PNG) for session logs",
        description="Write trials.csv (one row a trial), shots.csv, aggregates CSVs and figures for one or "
        "more session logs (or directories of them). Torn logs load everything that is complete.",
    )
    p.add_argument("logs", nargs="+", metavar="LOG.mcap", help="session log(s) or directories holding them")
    p.add_argument("-o", "--out", required=True, metavar="DIR", help="directory to write the report into")
    p.add_argument("--parquet", action="store_true", help="also write every table to DIR/parquet/*.parquet")
    p.add_argument("--all-trials", action="store_true",
                   help="draw the angle and plate figures for every trial (default: the first non-practice trial of each session)")
    p.set_defaults(func=run)


def run(args) -> int:
    from ..report import write_report  # imported here: pandas/matplotlib only when the command runs

    written = write_report(args.logs, args.out, parquet=args.parquet, all_trials=args.all_trials)
    print(f"wrote {len(written)} files to {args.out}:")
    for path in written:
        print(f"  {path}")
    return 0
