"""`platform export LOG.mcap [...] -o DIR` (docs/spec/cli.md): a Hive-partitioned Parquet dataset."""

from __future__ import annotations

from motorlab.command_spec import Arg, Command


def run(args) -> int:
    import sys

    from motorlab.cliargs import output_dir

    from ..dataset import export_dataset
    from ..loader import _expand

    out = output_dir(args.out, "-o")
    total = len(_expand(args.logs))
    count = 0

    def progress(done) -> None:
        nonlocal count
        count += 1
        rows = ", ".join(f"{n} {k}" for k, n in done.rows.items())
        print(f"[{count}/{total}] {done.log} -> {done.partition}/part-{done.part}.parquet ({rows})", file=sys.stderr)

    exported = export_dataset(args.logs, out, progress=progress)
    print(f"exported {len(exported)} logs to {out}/{{trials,hits,target_state,frames}}/")
    return 0


COMMAND = Command(
    "export",
    help="session logs to a Parquet dataset partitioned by study/participant/session (DuckDB, dask, pandas)",
    description="Writes DIR/<table>/study=<study>/participant=<id>/session=<n>/part-<k>.parquet for the tables "
        "trials, hits, target_state and frames. Exporting a log again replaces its own file only. "
        "Queries: docs/export.md.",
    run=run,
    args=(
        Arg("logs", nargs="+", metavar="LOG.mcap", help="session log(s) or directories holding them"),
        Arg("-o", "--out", required=True, metavar="DIR", help="dataset directory (created if missing)"),
    ),
)
register = COMMAND.register
