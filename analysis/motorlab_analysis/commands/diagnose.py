"""`platform diagnose DATASET_DIR [--json REPORT.json] [--plot FIG.png]` (docs/spec/cli.md)."""

from __future__ import annotations

import sys

from motorlab.command_spec import Arg, Command
from motorlab.errors import BadInput


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from ..diagnose import diagnose
    from ..diagnose import figure, report

    names = None
    if args.extensions:
        names = [n.strip() for n in args.extensions.split(",") if n.strip()]
        if not names:
            raise BadInput("--extensions: give at least one extension name, e.g. --extensions none,coulomb_friction")
        if "none" not in names:
            names.insert(0, "none")
    err = Console(stderr=True)
    if args.extension_out:
        from motorlab.cliargs import output_file

        output_file(args.extension_out, option="--extension-out")  # refuse a bad path before minutes of fitting
    opts = dict(extension_names=names, discover_terms=not args.no_discovery)
    if args.quiet:
        result = diagnose(args.dataset, **opts)
    else:
        with Progress(TextColumn("[bold]diagnose[/] {task.description}"), BarColumn(), TimeElapsedColumn(), console=err, transient=True) as prog:
            task = prog.add_task("reading", total=1.0)

            def on_progress(label: str, done: float, total: float) -> None:
                prog.update(task, description=label, completed=done / total)

            result = diagnose(args.dataset, on_progress=on_progress, **opts)
    if args.json:
        report.write_json(result, args.json)
    if args.extension_out:
        from ..diagnose.pipeline import write_extension

        write_extension(result, args.extension_out)
    if args.plot:
        figure.plot(result, args.plot)
    if not args.quiet:
        out = Console(file=sys.stdout, soft_wrap=False, width=120)
        report.print_summary(result, out)
        if args.json:
            out.print(f"report: {args.json}")
        if args.plot:
            out.print(f"figure: {args.plot}")
        if args.extension_out:
            out.print(f"model extension: {args.extension_out} (simulate it: platform simulate EVENTS.csv -o OUT.csv --extension {args.extension_out})")
    return 0


COMMAND = Command(
    "diagnose",
    help="name the cause of model/data mismatch in a measured dataset, fit it, report the held-out gain",
    description="Compare the baseline Death Star model with measured trials, choose among the installed "
        "model extensions by held-out RMS, fit the chosen one and report the gain (docs/spec/measured-data.md).",
    run=run,
    args=(
        Arg("dataset", metavar="DATASET_DIR", help="folder with dataset.yaml and the trial CSV files"),
        Arg("--json", metavar="REPORT.json", help="write the JSON report here"),
        Arg("--plot", metavar="FIG.png", help="write a figure of model vs data for a held-out trial"),
        Arg("--extension-out", metavar="EXT.json", dest="extension_out",
            help="write the final model (named, compound or discovered, with fitted values) as a model-extension file "
            "that `platform simulate --extension` and `platform replay --extension` accept"),
        Arg("--no-discovery", action="store_true", dest="no_discovery",
            help="do not search the term library when no named cause reaches the noise floor"),
        Arg("--extensions", metavar="NAMES", help="comma-separated model extensions to consider (default: all installed)"),
        Arg("--quiet", action="store_true", help="no progress bar or summary (the JSON report is still written)"),
    ),
)
register = COMMAND.register
