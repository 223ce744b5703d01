"""`platform simulate-sweep fig11|map -o FIG.png`: batch studies of shot-timing sensitivity.

``fig11``: the paper's Fig. 11 (engage 4, 3, 2; the third shot stepped by
0.01 s) with the bifurcation where the star spins over. ``map``: an outcome
over a 2-D grid of (second, third) shot times. See :mod:`deathstar.sweeps`.
"""

from __future__ import annotations

import argparse
import math
import numpy as np

from motorlab import cluster
from motorlab.command_spec import Arg, Command
from motorlab.cliargs import output_file
from motorlab.errors import BadInput

from .. import sweeps


# Every trial's states are held at once: trials x output samples is bounded (~1 GB of states).
MAX_TRIAL_SAMPLES = 30_000_000


def _grid(lo: float, hi: float, step: float, flag: str) -> np.ndarray:
    for name, v in (("--from", lo), ("--to", hi), ("--step", step)):
        if not math.isfinite(v):
            raise BadInput(f"{name} {v}: must be a finite number of seconds")
    if step <= 0:
        raise BadInput(f"--step {step:g}: must be > 0 s")
    if hi <= lo:
        raise BadInput(f"--to {hi:g} must be later than --from {lo:g} ({flag})")
    n = int(math.floor((hi - lo) / step + 1e-9)) + 1
    if n > 200_000:
        raise BadInput(f"--from/--to/--step give {n} trials per axis; at most 200000")
    return np.round(lo + step * np.arange(n), 10)


def _check_size(n_trials: int, t_end: float, fps: float) -> None:
    samples = int(round(t_end * fps)) + 1
    if n_trials * samples > MAX_TRIAL_SAMPLES:
        raise BadInput(f"--from/--to/--step give {n_trials} trials of {samples} samples (--t-end {t_end:g} s at {fps:g} Hz); "
                       f"at most {MAX_TRIAL_SAMPLES // samples} trials at this --t-end: use a larger --step or a narrower range")


def run(args: argparse.Namespace) -> int:
    out = output_file(args.out, suffixes=(".png", ".pdf", ".svg"))
    if not (math.isfinite(args.t_end) and 0 < args.t_end <= 120):
        raise BadInput(f"--t-end {args.t_end:g}: valid: 0 < t-end <= 120 s")
    if args.study == "fig11":
        if not math.isfinite(args.plate3_shot):
            raise BadInput(f"--plate3-shot {args.plate3_shot}: must be a finite number of seconds")
        lo, hi = sweeps.FIG11_THIRD_SHOT_RANGE
        grid = _grid(args.t_from if args.t_from is not None else lo, args.t_to if args.t_to is not None else hi, args.step if args.step is not None else 0.01, "third shot")
        _check_size(len(grid), args.t_end, sweeps.FIG11_FPS)
        if grid[0] <= args.plate3_shot:
            raise BadInput(f"--from {grid[0]:g}: the third shot must come after the plate-3 shot at {args.plate3_shot:g} s")
        with cluster.client_for(args.workers, args.scheduler) as client:
            res = sweeps.fig11(grid, plate3_shot_s=args.plate3_shot, t_end=args.t_end, client=client)
        sweeps.plot_fig11(res, str(out))
        b = res.bifurcation_s
        n_over = int((res.turns_over_top > 0).sum())
        print(f"wrote {out}: {len(grid)} trials, {n_over} spin over the top; "
              + (f"first bifurcation at a third shot of ~{b:.3f} s" if b is not None else "no bifurcation in this range"))
    else:
        grid = _grid(args.t_from if args.t_from is not None else 0.1, args.t_to if args.t_to is not None else 1.5, args.step if args.step is not None else 0.02, "map")
        _check_size(len(grid) * (len(grid) - 1) // 2, args.t_end, sweeps.MAP_FPS)  # only third shot after second
        with cluster.client_for(args.workers, args.scheduler) as client:
            m = sweeps.shot_time_map(grid, grid, t_end=args.t_end, client=client)
        sweeps.plot_map(m, str(out), args.measure)
        valid = m["turns_over_top"] >= 0
        print(f"wrote {out}: {int(valid.sum())} trials; {int((m['turns_over_top'] > 0).sum())} spin over the top")
    return 0


COMMAND = Command(
    "simulate-sweep",
    help="Death Star batch studies of shot timing (paper Fig. 11, outcome maps)",
    description="Simulate many Death Star trials at once and write a figure.",
    run=run,
    args=(
        Arg("study", choices=("fig11", "map"), help="fig11: third shot stepped by --step; map: grid of second x third shot times"),
        Arg("-o", "--out", metavar="FIG.png", required=True, help="figure to write (PNG, PDF or SVG)"),
        Arg("--plate3-shot", type=float, default=sweeps.FIG11_PLATE3_SHOT_S, help="fig11: when the plate-3 shot is heard (s)"),
        Arg("--from", dest="t_from", type=float, default=None, help="fig11: first third-shot time (s); map: first shot time on both axes"),
        Arg("--to", dest="t_to", type=float, default=None, help="fig11: last third-shot time (s); map: last shot time"),
        Arg("--step", type=float, default=None, help="shot-time step (s); fig11 default 0.01, map default 0.02"),
        Arg("--measure", choices=("turns_over_top", "peak_theta1"), default="turns_over_top", help="map: outcome to show"),
        Arg("--t-end", type=float, default=8.0, dest="t_end", help="simulated time per trial (s)"),
        cluster.OPTIONS,
    ),
)
register = COMMAND.register
