"""`platform simulate EVENTS.csv -o OUT.csv`: one trial of the baseline Death Star model.

Contract: docs/spec/cli.md. EVENTS.csv has the ``t,plate`` format of
docs/spec/measured-data.md (shots heard; plate 4 first, at
t = -shot_to_departure_s); OUT.csv has ``t,theta1,theta2`` sampled at
``--fps`` from 0 to ``--t-end``. ``--extension EXT.json`` (written by
`platform diagnose --extension-out`) simulates the corrected model instead:
its named causes and force terms change the equations of motion, its
observation terms (angle, time offsets) the angles written, as a camera
would have measured them.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

from motorlab.command_spec import Arg, Command
from motorlab.cliargs import output_file
from motorlab.errors import BadInput

from .. import dynamics
from ..events_csv import FIRST_PLATE, read_events  # read_events also stays importable from here

DEFAULT_FPS = 100.0
DEFAULT_T_END = 5.0
# Beyond these a typo (--fps 1e9, --dt 1e-12) would exhaust memory or run for hours.
MAX_SAMPLES = 10_000_000
MAX_STEPS = 1e8


def parse_params(items: list[str]) -> dynamics.StarParams:
    """``--param NAME=VALUE`` overrides, range-checked against the target's declared parameters."""
    from motorlab.cliargs import name_values

    from ..target import PARAMETERS

    names = set(dynamics.StarParams.names())
    return dynamics.StarParams.from_mapping(name_values(items, [p for p in PARAMETERS if p.name in names]))


def run(args: argparse.Namespace) -> int:
    from motorlab.registry import did_you_mean

    if args.integrator not in dynamics.INTEGRATORS:
        raise BadInput(f"--integrator {args.integrator!r}: unknown method{did_you_mean(args.integrator, list(dynamics.INTEGRATORS))}; "
                       f"valid: {', '.join(sorted(dynamics.INTEGRATORS))}")
    for flag, value in (("--fps", args.fps), ("--t-end", args.t_end), ("--dt", args.dt)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise BadInput(f"{flag} {value:g}: must be a positive finite number")
    if args.dt is not None and args.dt > 0.1:
        raise BadInput(f"--dt {args.dt:g}: a step above 0.1 s cannot follow the target's motion; valid: 0 < dt <= 0.1 s")
    n = int(math.floor(args.t_end * args.fps + 1e-9))
    if n + 1 > MAX_SAMPLES:
        raise BadInput(f"--t-end {args.t_end:g} at --fps {args.fps:g} gives {n + 1} output samples; at most {MAX_SAMPLES}")
    dt = args.dt or dynamics.DEFAULT_DT[args.integrator]
    if args.t_end / dt > MAX_STEPS:
        raise BadInput(f"--dt {dt:g} over --t-end {args.t_end:g} s is {args.t_end / dt:.3g} integration steps; "
                       f"at most {MAX_STEPS:g} (valid: dt >= t-end / {MAX_STEPS:g})")
    params = parse_params(args.param)
    correction = None
    if args.extension:
        from ..extension_file import load

        correction = load(args.extension)
    shots = read_events(Path(args.events))
    if shots and min(shots)[1] != FIRST_PLATE:
        print(f"warning: {args.events}: the first shot is plate {min(shots)[1]}, not the colored plate {FIRST_PLATE}; "
              "it still defines t = 0 (it leaves the star then)", file=sys.stderr)
    out = output_file(args.out)
    t_out = np.arange(n + 1) / args.fps
    if correction is None:
        try:
            angles = dynamics.simulate_events(shots, t_out, params, method=args.integrator, dt=args.dt)[:, [0, 2]]
        except dynamics.Diverged as exc:
            raise BadInput(f"simulation diverged with --integrator {args.integrator} --dt {args.dt}: {exc}") from None
    else:
        from ..measured import MODEL

        angles = MODEL.simulate([shots], [correction.apply(params)], t_out, method=args.integrator, dt=args.dt)[0]
        if not np.all(np.isfinite(angles)):
            raise BadInput(f"--extension {args.extension}: the corrected model ({correction.describe()}) diverged "
                           f"with --integrator {args.integrator} --dt {dt:g}; try a smaller --dt")
    try:
        with out.open("w", newline="") as fh:
            fh.write("t,theta1,theta2\n")
            for t, row in zip(t_out, angles):
                fh.write(f"{t:.10f},{row[0]:.10f},{row[1]:.10f}\n")
    except OSError as exc:
        raise BadInput(f"-o {out}: cannot write it ({exc.strerror or exc})") from None
    model = f"; model: baseline + {correction.describe()}" if correction else ""
    print(f"wrote {out} ({len(t_out)} samples at {args.fps:g} Hz, {args.integrator}, dt = {dt:g} s{model})")
    return 0


COMMAND = Command(
    "simulate",
    help="simulate one Death Star trial from shot times (baseline model)",
    description="Simulate the baseline Death Star model (paper's Lagrangian, Eq. 3 damping) for the shots in "
        "EVENTS.csv (columns t,plate) and write t,theta1,theta2.",
    run=run,
    args=(
        Arg("events", metavar="EVENTS.csv", help="shots heard: columns t (s), plate (1..5)"),
        Arg("-o", "--out", metavar="OUT.csv", required=True, help="output CSV with columns t,theta1,theta2"),
        Arg("--fps", type=float, default=DEFAULT_FPS, help=f"output sample rate in Hz (default {DEFAULT_FPS:g})"),
        Arg("--t-end", type=float, default=DEFAULT_T_END, dest="t_end", help=f"last output time in s (default {DEFAULT_T_END:g})"),
        Arg("--param", action="append", default=[], metavar="NAME=VALUE",
            help="override a parameter (Table 1: " + ", ".join(dynamics.TABLE1) + "; also the extensions tau_c1, tau_c2, arm_mass, departure_time)"),
        Arg("--integrator", default=dynamics.DEFAULT_INTEGRATOR,
            help=f"integration method: {', '.join(sorted(dynamics.INTEGRATORS))} (default {dynamics.DEFAULT_INTEGRATOR}; heun is the paper's Eq. 17)"),
        Arg("--dt", type=float, default=None, help="integration step in s (default: rk4 1/240, heun 1/60)"),
        Arg("--extension", metavar="EXT.json", help="simulate the corrected model of this model-extension file "
            "(from `platform diagnose --extension-out`), applied on top of the --param values"),
    ),
)
register = COMMAND.register
