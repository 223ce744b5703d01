"""`platform selftest [--latency S] [--drop-rate R] [-o RESULT.json]`: measure the
round-trip latency (display flash -> camera frame) and dropped frames.

On the simulated rig (the default; no hardware) the display and camera run on
a simulated clock, faster than real time, with an injected round trip,
dropped frames and arrival jitter, so the measurement itself can be checked.
The result JSON (``latency_s`` in the detection pipeline's convention, the
physical ``round_trip_s``, p5/p95 of the per-flash latency, n,
``dropped_fraction``, ``method``) is what protocols reference as the rig's
latency (sensors/README.md "Latency convention").
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

from motorlab.command_spec import Arg, Command
from motorlab.cliargs import output_dir, output_file
from motorlab.errors import BadInput

MAX_FLASHES = 10_000  # a typo (--flashes 1e8) must not run for hours


def _check(args) -> None:
    from ..simrig.flash_latency import MAX_ROUND_TRIP_S, MIN_FLASHES

    if not MIN_FLASHES <= args.flashes <= MAX_FLASHES:
        raise BadInput(f"option --flashes={args.flashes}: must lie in [{MIN_FLASHES}, {MAX_FLASHES}] "
                       f"(at least {MIN_FLASHES} for a median)")
    for option, value in (("--latency", args.latency), ("--display-lag", args.display_lag)):
        if not math.isfinite(value):
            raise BadInput(f"option {option}={value}: must be a finite number of seconds")
    if not 0 <= args.drop_rate < 0.9:
        raise BadInput(f"option --drop-rate={args.drop_rate}: must lie in [0, 0.9)")
    if not 5 <= args.fps <= 240:
        raise BadInput(f"option --fps={args.fps}: must lie in [5, 240] Hz")
    if not 0 < args.exposure <= 1.0 / args.fps:
        raise BadInput(f"option --exposure={args.exposure}: must be > 0 and <= the frame period {1.0 / args.fps:.4f} s")
    if not 0 <= args.jitter <= 0.02:
        raise BadInput(f"option --jitter={args.jitter}: must lie in [0, 0.02] s")
    if not 0 <= args.display_lag <= args.latency:
        raise BadInput(f"option --display-lag={args.display_lag}: must lie in [0, --latency={args.latency}] s")
    if not args.display_lag <= args.latency <= MAX_ROUND_TRIP_S:
        raise BadInput(f"option --latency={args.latency}: must lie in [--display-lag, {MAX_ROUND_TRIP_S}] s "
                       "(flashes are spaced for round trips up to that)")
    if args.out:  # checked before the test runs, not after
        output_dir(Path(args.out).parent, "-o")
        output_file(args.out)


def run(args) -> int:
    from ..simrig.camera_rig import expected_latency_s
    from ..simrig.flash_latency import SimulatedFlashRig, estimate_latency, simulate_flash_test

    _check(args)
    if args.device is not None:
        return _run_device(args)
    rig = SimulatedFlashRig(round_trip_s=args.latency, display_lag_s=args.display_lag, drop_rate=args.drop_rate,
                            jitter_s=args.jitter, fps=args.fps, exposure_s=args.exposure)
    t0 = time.perf_counter()
    obs, flips, exposure = simulate_flash_test(rig, n_flashes=args.flashes, seed=args.seed)
    res = estimate_latency(obs, flips, exposure)
    out = res.as_dict()
    out.update({
        "source": "simulated_rig",
        "injected": {"round_trip_s": args.latency, "display_lag_s": args.display_lag, "drop_rate": args.drop_rate,
                     "jitter_s": args.jitter, "fps": args.fps, "exposure_s": args.exposure,
                     "latency_s": expected_latency_s(rig.camera_config(), args.display_lag)},
        "flashes": args.flashes, "seed": args.seed,
        "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "software": _software(),
    })
    print(f"latency_s {res.latency_s:.4f} (round trip {res.round_trip_s:.4f} s; per flash p5 {res.p5_s:.4f}, "
          f"p95 {res.p95_s:.4f}; n {res.n}, {res.n_partial} mid-exposure); dropped frames {res.dropped_fraction:.1%}; "
          f"simulated rig, injected round trip {args.latency:.4f} s; the measurement took {time.perf_counter() - t0:.2f} s")
    _write(out, args.out)
    return 0


def _write(out: dict, path_arg: str | None) -> None:
    if not path_arg:
        return
    path = Path(path_arg)
    try:
        path.write_text(json.dumps(out, indent=2) + "\n")
    except OSError as exc:
        raise BadInput(f"-o {path_arg}: cannot write the result: {exc.strerror or exc}") from exc
    print(f"wrote {path}", file=sys.stderr)


def _run_device(args) -> int:
    """The real rig: flash the whole projector white, time the camera's view of it.

    Not exercised by the test suite (no camera or display on the build
    machines); the estimator it feeds is the one tested on the simulated rig.
    The camera's whole-frame brightness is the patch signal, so no
    calibration is needed; exposure is the camera's (or 1/fps when the
    backend does not say), which the mid-exposure timing relies on.
    """
    import random
    import threading

    from motorlab.clock import SessionClock
    from motorlab.display import Display

    from ..camera import CameraSource
    from ..simrig.flash_latency import MAX_ROUND_TRIP_S, FrameObservation, estimate_latency

    clock = SessionClock()
    device = int(args.device) if str(args.device).isdigit() else args.device
    source = CameraSource(device, clock=clock)
    display = Display(fullscreen=args.fullscreen, title="motorlab selftest")
    obs: list[FrameObservation] = []
    stop = threading.Event()

    def capture() -> None:
        while not stop.is_set():
            f = source.read()
            if f is None:
                break
            obs.append(FrameObservation(f.index, f.t_arrival_ns, float(f.image[::4, ::4].mean())))

    reader = threading.Thread(target=capture, name="selftest camera", daemon=True)
    reader.start()
    rng = random.Random(args.seed)
    flips: list[int] = []
    try:
        display.clear((0, 0, 0))
        display.flip(clock)
        time.sleep(1.0)  # let exposure and the detector's view settle on a dark screen
        for _ in range(args.flashes):
            display.clear((255, 255, 255))
            flips.append(display.flip(clock))
            time.sleep(4.0 / source.fps)
            display.clear((0, 0, 0))
            display.flip(clock)
            time.sleep(MAX_ROUND_TRIP_S + rng.uniform(0.0, 0.15))
            display.pump()
    finally:
        stop.set()
        reader.join(timeout=2.0)
        source.close()
        display.close()
    try:
        res = estimate_latency(obs, flips, source.exposure_s)
    except ValueError as exc:
        raise BadInput(f"--device {args.device}: {exc}; is the camera pointed at the projection?") from exc
    out = res.as_dict()
    out.update({"source": f"camera {args.device}", "flashes": args.flashes,
                "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "software": _software()})
    print(f"latency_s {res.latency_s:.4f} (round trip {res.round_trip_s:.4f} s; per flash p5 {res.p5_s:.4f}, "
          f"p95 {res.p95_s:.4f}; n {res.n}); dropped frames {res.dropped_fraction:.1%}; camera {args.device}")
    _write(out, args.out)
    return 0


def _software() -> str:
    try:
        from importlib.metadata import version

        return f"motorlab {version('motorlab')}"
    except Exception:
        return "motorlab"


COMMAND = Command(
    "selftest",
    help="measure the display->camera round-trip latency and dropped frames",
    description="Flash a patch on the display and time when the camera sees it (median of >= 20 flashes). "
        "Without --device this runs on the simulated rig with an injected latency.",
    run=run,
    args=(
        Arg("--device", metavar="N", help="real rig: camera device index (or video device path); flashes the "
            "projector window full screen white and times the camera"),
        Arg("--fullscreen", action="store_true", help="real rig: open the flash window full screen"),
        Arg("--latency", type=float, default=0.1, metavar="S",
            help="simulated rig: injected round trip, display change to frame arrival, s (default 0.1)"),
        Arg("--drop-rate", type=float, default=0.0, metavar="R", help="simulated rig: fraction of frames dropped (default 0)"),
        Arg("--jitter", type=float, default=0.002, metavar="S", help="simulated rig: SD of frame arrival times, s (default 0.002)"),
        Arg("--display-lag", type=float, default=0.02, metavar="S", help="simulated rig: part of the round trip spent in the projector (default 0.02)"),
        Arg("--fps", type=float, default=30.0, help="simulated rig: camera frame rate (default 30)"),
        Arg("--exposure", type=float, default=0.02, metavar="S", help="simulated rig: exposure time (default 0.02)"),
        Arg("--flashes", type=int, default=30, metavar="N", help="number of flashes (>= 20, default 30)"),
        Arg("--seed", type=int, default=0, help="simulated rig: random seed"),
        Arg("-o", "--out", metavar="RESULT.json", help="write the result here"),
    ),
)
register = COMMAND.register
