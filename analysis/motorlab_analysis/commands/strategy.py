"""`platform strategy [PROTOCOL.yaml] [--shooters N] [--seed S] [--workers N | --scheduler ADDR] -o TABLE.csv`."""

from __future__ import annotations

from pathlib import Path

from motorlab import cluster
from motorlab.command_spec import Arg, Command
from motorlab.errors import BadInput

DEFAULT_SHOOTERS = 2000
MAX_SHOOTERS = 10_000_000


def _runner(client, threads):
    from ..strategy.study import run_task

    def run(sc, todo, on_done):
        return cluster.map_ordered(client, run_task, todo, sc, on_done=on_done, numba_threads=threads)

    return run


# Two-line headers and no outer border keep the table within 80 columns (27 rows of 9 columns):
# the policy names (at most 13 characters) are never cut; the CSV has every column in full.
_SHOWN = (("rank", "#", "{}"), ("policy", "policy", "{}"), ("completion_mean_s", "mean\ns", "{:.3f}"),
          ("completion_ci95_s", "±95%\ns", "{:.3f}"), ("completion_p90_s", "p90\ns", "{:.3f}"),
          ("miss_per_shot", "miss/\nshot", "{:.3f}"), ("spin_over_rate", "spin-\nover", "{:.3f}"),
          ("timeout_rate", "time-\nout", "{:.3f}"), ("spread_theta1_rad", "spread\nθ1 rad", "{:.3f}"))


def _terminal_table(df, title):
    from rich import box
    from rich.table import Table

    t = Table(title=title, box=box.SIMPLE_HEAD, pad_edge=False, padding=(0, 1))
    for col, head, _ in _SHOWN:
        t.add_column(head, justify="left" if col == "policy" else "right", no_wrap=True)
    for row in df.to_dict("records"):
        t.add_row(*(fmt.format(row[col]) for col, _, fmt in _SHOWN))
    return t


def _write_fit(fit, out: Path, df) -> str:
    """The fitted shooter beside the table; with the rig's own rule in the study, its simulated miss rate
    against the observed one (a check of the fit)."""
    import json

    path = out.with_name(out.stem + "_shooter.json")
    doc = fit.as_dict()
    rig = df[df["policy"] == "highest_first"]
    if len(rig):
        doc["simulated_highest_first_miss_per_shot"] = float(rig["miss_per_shot"].iloc[0])
        print(f"  the fitted shooter under highest_first (the rig shooter's rule): {doc['simulated_highest_first_miss_per_shot']:.3f} "
              f"misses per shot simulated, {fit.observed['miss_per_shot']:.3f} observed")
    path.write_text(json.dumps(doc, indent=1, default=list))
    return str(path)


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
    from motorlab.cliargs import output_file

    from ..strategy import policies
    from ..strategy.figures import plot_completion, plot_outcome_map
    from ..strategy.scenario import from_protocol, scenario
    from ..strategy.study import run_study, tasks

    out = output_file(args.out, "-o", suffixes=(".csv", ".parquet"))
    if not 1 <= args.shooters <= MAX_SHOOTERS:
        raise BadInput(f"--shooters {args.shooters}: give a number of trials per policy from 1 to {MAX_SHOOTERS}")
    names = policies.all_policies()
    if args.policies:
        names = [x.strip() for x in args.policies.split(";") if x.strip()]
        for n in names:
            try:
                policies.parse(n)
            except ValueError as exc:
                raise BadInput(f"--policies: {exc}") from None
    if args.condition and not args.protocol:
        raise BadInput("--condition needs a PROTOCOL.yaml whose conditions to choose from")
    sc = from_protocol(args.protocol, args.condition, args.extension) if args.protocol else scenario(extension=args.extension)
    fit = None
    if args.shooter_logs:
        from dataclasses import replace

        from ..strategy.fit import fit_shooter

        fit = fit_shooter(args.shooter_logs, base=sc.shooter)
        sc = replace(sc, shooter=fit.config)
        print(fit.describe())
    fig_dir = Path(args.figures) if args.figures else out.parent
    if not args.no_figures:
        fig_dir.mkdir(parents=True, exist_ok=True)
    err = Console(stderr=True)
    with cluster.client_for(args.workers, args.scheduler) as client:
        threads = cluster.threads_per_worker(client) if client is not None else None
        total = len(tasks(names, args.shooters, args.seed))
        with Progress(TextColumn("strategy"), BarColumn(), MofNCompleteColumn(), TextColumn("chunks"), TimeElapsedColumn(),
                      TimeRemainingColumn(), console=err, disable=args.quiet, transient=True) as bar:
            task = bar.add_task("chunks", total=total)
            res = run_study(sc, args.shooters, args.seed, names, runner=_runner(client, threads),
                            on_done=lambda t: bar.advance(task))
    df = res.table
    if out.suffix == ".parquet":
        df.to_parquet(out, index=False)
    else:
        df.to_csv(out, index=False, float_format="%.6g")
    written = [str(out)]
    if fit is not None:
        written.append(_write_fit(fit, out, df))
    if not args.no_figures:
        stem = out.stem
        for name, fn in ((f"{stem}_completion.png", plot_completion), (f"{stem}_outcome_map.png", plot_outcome_map)):
            fn(res, str(fig_dir / name))
            written.append(str(fig_dir / name))
    if not args.quiet:
        Console().print(_terminal_table(df, f"{args.shooters} shooters per policy, seed {args.seed}"))
    print("wrote " + ", ".join(written))
    return 0


COMMAND = Command(
    "strategy",
    help="Monte-Carlo every engagement order and adaptive policy for a shooter model; ranked table and figures",
    description="For the protocol's Death Star and simulated-rig shooter (defaults without a protocol), simulate "
        "N shooters per policy (plate 4 first, then each of the 24 orders of the other plates; highest_first, "
        "slowest_first, nearest_next) and rank the policies by mean completion time (motion start to the last "
        "plate's departure). Time-outs and spin-overs are censored and reported as rates. The same seed gives the "
        "same table in-process or on Dask.",
    run=run,
    args=(
        Arg("protocol", nargs="?", metavar="PROTOCOL.yaml", help="take the target parameters and shooter from this protocol"),
        Arg("-o", "--out", required=True, metavar="TABLE.csv", help="the ranked table (.csv, or .parquet)"),
        Arg("--shooters", type=int, default=DEFAULT_SHOOTERS, metavar="N",
            help=f"trials per policy, each a fresh draw of the shooter's variability (default {DEFAULT_SHOOTERS})"),
        Arg("--seed", type=int, default=0, metavar="S", help="random seed (default 0)"),
        Arg("--condition", metavar="NAME", help="apply this protocol condition's target parameters"),
        Arg("--extension", metavar="EXT.json", help="correct the target's physics with this model-extension file "
            "(from `platform diagnose --extension-out`)"),
        Arg("--shooter-logs", nargs="+", metavar="LOG.mcap", help="fit the shooter's timing (reaction, decision "
            "between shots) and aiming (scatter, lapses) to the shots in these session logs (or folders of them); "
            "its other parameters stay the protocol's"),
        Arg("--policies", metavar="LIST", help="only these policies, separated by ';' (e.g. '4,1,5,2,3;highest_first')"),
        Arg("--figures", metavar="DIR", help="write the figures here (default: beside the table)"),
        Arg("--no-figures", action="store_true", help="write no figures"),
        Arg("--quiet", action="store_true", help="no progress display or terminal table"),
        cluster.OPTIONS,
    ),
)
register = COMMAND.register
