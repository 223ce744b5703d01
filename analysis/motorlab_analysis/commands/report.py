"""`platform report LOG.mcap [LOG2.mcap ...] -o DIR` (docs/spec/cli.md)."""

from __future__ import annotations

from motorlab.command_spec import Arg, Command


def run(args) -> int:
    from ..report import write_report  # imported here: pandas/matplotlib only when the command runs

    written = write_report(args.logs, args.out, parquet=args.parquet, all_trials=args.all_trials)
    print(f"wrote {len(written)} files to {args.out}:")
    for path in written:
        print(f"  {path}")
    return 0


COMMAND = Command(
    "report",
    help="per-trial summary tables (CSV) and figures (PNG) for session logs",
    description="Write trials.csv (one row a trial), shots.csv, aggregates CSVs and figures for one or "
        "more session logs (or directories of them). Torn logs load everything that is complete.",
    run=run,
    args=(
        Arg("logs", nargs="+", metavar="LOG.mcap", help="session log(s) or directories holding them"),
        Arg("-o", "--out", required=True, metavar="DIR", help="directory to write the report into"),
        Arg("--parquet", action="store_true", help="also write every table to DIR/parquet/*.parquet"),
        Arg("--all-trials", action="store_true",
            help="draw the angle and plate figures for every trial (default: the first non-practice trial of each session)"),
    ),
)
register = COMMAND.register
