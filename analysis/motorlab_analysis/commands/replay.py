"""`platform replay LOG.mcap [--extension EXT.json] [-o OUT.mp4]` (shared/spec/cli.md)."""

from __future__ import annotations

import sys

from motorlab.errors import BadInput


def register(sub) -> None:
    p = sub.add_parser(
        "replay",
        help="re-simulate every trial of a session log and check it against the logged target state",
        description="Re-runs every trial through its target plugin from what the log holds (resolved parameters, "
        "seed, frame times, the hits that counted; departures by the target's own rule) and compares every "
        "number of every logged target state. Exit 0 when every trial reproduces within the tolerance, 1 when "
        "one does not (naming the trial and its first diverging frame).",
    )
    p.add_argument("log", metavar="LOG.mcap", help="a session log written by `platform run`")
    p.add_argument("--tolerance", type=float, default=None, metavar="RAD",
                   help="largest allowed difference (default 1e-9, the contract's)")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(func=run)


def _line(r) -> str:
    where = f" ({r.max_field})" if r.max_field else ""
    head = (f"trial {r.index} {r.key}: {r.frames} frames, {r.hits_applied} hits, largest angle difference "
            f"{r.max_angle_diff:.3g} rad, any state field {r.max_diff:.3g}{where}")
    if r.ok:
        return head + ": reproduces"
    return (f"{head}: DIVERGES at frame {r.bad_frame} (t = {r.bad_t:.6f} s): {r.bad_field} logged {r.bad_logged!r}, "
            f"replayed {r.bad_replayed!r}")


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..replay import TOLERANCE_RAD, replay_log

    tol = TOLERANCE_RAD if args.tolerance is None else float(args.tolerance)
    if not tol >= 0:
        raise BadInput(f"--tolerance {args.tolerance}: give a difference >= 0 (default {TOLERANCE_RAD:g})")
    err = Console(stderr=True)
    lines: list[str] = []
    with Progress(TextColumn("replay"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=err,
                  disable=args.quiet, transient=True) as bar:
        task = bar.add_task("replay", total=None)

        def on_trial(r, total: int) -> None:
            lines.append(_line(r))
            bar.update(task, total=total, advance=1)

        result = replay_log(args.log, tol=tol, on_trial=on_trial)
    for line in lines:
        print(line)
    diffs = result.version_differences
    if diffs:
        print("versions differ between the log and this installation (log -> installed): "
              + ", ".join(f"{k} {a} -> {b}" for k, (a, b) in diffs.items()))
    bad = [r for r in result.trials if not r.ok]
    if bad:
        print(f"{len(bad)} of {len(result.trials)} trials do not reproduce within {tol:g}"
              + ("" if not diffs else " (the log was written by another version; see above)"), file=sys.stderr)
        return 1
    print(f"all {len(result.trials)} trials reproduce within {tol:g}")
    return 0
