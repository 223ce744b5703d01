"""`platform replay LOG.mcap [--extension EXT.json] [-o OUT.mp4]` (docs/spec/cli.md)."""

from __future__ import annotations

import contextlib
import sys

from motorlab.command_spec import Arg, Command
from motorlab.errors import BadInput


def _line(r) -> str:
    where = f" ({r.max_field})" if r.max_field else ""
    head = (f"trial {r.index} {r.key}: {r.frames} frames, {r.hits_applied} hits, largest angle difference "
            f"{r.max_angle_diff:.3g} rad, any state field {r.max_diff:.3g}{where}")
    if r.ok:
        return head + ": reproduces"
    return (f"{head}: DIVERGES at frame {r.bad_frame} (t = {r.bad_t:.6f} s): {r.bad_field} logged {r.bad_logged!r}, "
            f"replayed {r.bad_replayed!r}")


def _extension_line(r) -> str:
    return (f"trial {r.index} {r.key}: {r.frames} frames, {r.hits_applied} hits; the corrected model departs from "
            f"what was shown by up to {r.max_angle_diff:.4g} rad")


def run(args) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    from ..replay import TOLERANCE_RAD, replay_log

    tol = TOLERANCE_RAD if args.tolerance is None else float(args.tolerance)
    if not tol >= 0:
        raise BadInput(f"--tolerance {args.tolerance}: give a difference >= 0 (default {TOLERANCE_RAD:g})")
    video = None
    if args.out:
        from motorlab.cliargs import output_file

        video = output_file(args.out, "-o", suffixes=(".mp4", ".mkv", ".mov"))
    plot = None
    if args.plot:
        if not args.extension:
            raise BadInput("--plot draws the corrected model against what was shown: give --extension EXT.json too")
        from motorlab.cliargs import output_file

        plot = output_file(args.plot, "--plot", suffixes=(".png", ".pdf", ".svg"))
    err = Console(stderr=True)
    lines: list[str] = []
    with Progress(TextColumn("replay"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), console=err,
                  disable=args.quiet, transient=True) as bar:
        task = bar.add_task("replay", total=None)

        def on_trial(r, total: int) -> None:
            lines.append(_extension_line(r) if args.extension else _line(r))
            bar.update(task, total=total, advance=1)

        with contextlib.ExitStack() as stack:
            recorder = None
            if video is not None:
                from motorlab.logging.reader import salvage

                from ..replay_video import SessionVideo

                recorder = stack.enter_context(SessionVideo(str(video), salvage(args.log)))
            result = replay_log(args.log, tol=tol, on_trial=on_trial, keep_states=plot is not None, extension=args.extension,
                                on_frame=recorder.frame if recorder else None)
    for line in lines:
        print(line)
    if recorder is not None:
        print(f"wrote {video}: {recorder.frames} frames")
    if args.extension:
        worst = max((r.max_angle_diff for r in result.trials), default=0.0)
        print(f"the corrected model ({args.extension}) departs from what was shown by up to {worst:.4g} rad")
        if plot is not None:
            from ..replay_figures import plot_corrected

            plot_corrected(result, str(plot))
            print(f"wrote {plot}")
        return 0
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


COMMAND = Command(
    "replay",
    help="re-simulate every trial of a session log and check it against the logged target state",
    description="Re-runs every trial through its target plugin from what the log holds (resolved parameters, "
        "seed, frame times, the hits that counted; departures by the target's own rule) and compares every "
        "number of every logged target state. Exit 0 when every trial reproduces within the tolerance, 1 when "
        "one does not (naming the trial and its first diverging frame).",
    run=run,
    args=(
        Arg("log", metavar="LOG.mcap", help="a session log written by `platform run`"),
        Arg("-o", "--out", metavar="OUT.mp4", help="also render the session as the participant saw it (hits and aim drawn)"),
        Arg("--tolerance", type=float, default=None, metavar="RAD",
            help="largest allowed difference (default 1e-9, the contract's)"),
        Arg("--extension", metavar="EXT.json", help="run the corrected model of this model-extension file "
            "(from `platform diagnose --extension-out`) on the same hits and report how far it departs from what was shown"),
        Arg("--plot", metavar="FIG.png", help="with --extension: theta1 and theta2 as shown and as corrected, per trial"),
        Arg("--quiet", action="store_true", help="no progress display"),
    ),
)
register = COMMAND.register
