"""Death Star dynamics speed, as ratios against baselines measured in the same run.

    .venv/bin/python benchmarks/bench_dynamics.py [--quick]

1. Real-time single trial: cost of one 60 Hz frame (RK4, dt = 1/240 s: 4 steps)
   through the live integrator and through the whole target plugin
   (step + state + shapes + a past-time hit test), against the 16.7 ms frame
   budget and against the vectorised numpy path at N = 1. With ``--baseline
   REF`` (e.g. 14ea07e, before the dynamics split) the same frames per frame,
   median and p99, in this tree and in commit REF, alternating in one run
   (benchmarks/live_frames.py).
2. Batch: trial-steps per second of dynamics.simulate (compiled, parallel over
   trials; blocks of trials in lockstep with vectorised polynomial sin/cos)
   against the per-trial layout (blocks of one trial, libm sin/cos), timed alternately in the same run, and against a per-trial scipy.integrate.solve_ivp (DOP853, piecewise
   between departures) loop at equal accuracy: the loop's rtol is the loosest
   whose RMS error against a tight reference is no worse than the batch's.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from deathstar import compiled, dynamics  # noqa: E402
from deathstar.live import LiveStar  # noqa: E402
from deathstar.reference import rms, solve_reference  # noqa: E402
from deathstar.target import DeathStarTarget  # noqa: E402

FRAME_BUDGET_S = 1.0 / 60.0
SHOTS = [(-0.1, 4), (0.38, 1), (0.8, 5), (1.27, 2), (1.71, 3)]


def _best(fn, repeat=5):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def bench_single(frames: int) -> list[tuple[str, float]]:
    dep = dynamics.departure_times(SHOTS, 0.1)

    def live_run():
        ls = LiveStar(dynamics.StarParams())
        for i, d in enumerate(dep):
            ls.schedule_departure(i + 1, d)
        for k in range(frames):
            ls.advance(k / 60.0)

    def target_run():
        tg = DeathStarTarget()
        tg.reset({}, 0)
        for k in range(frames):
            t = k / 60.0
            tg.step(t)
            tg.state()
            tg.shapes(t)
            tg.hit_test(640.0, 400.0, max(0.0, t - 0.1))
            if k == 1:
                tg.apply_hit("plate4", t)

    t_frames = np.arange(frames) / 60.0
    sched = dynamics.PlateSchedule(dep[None], np.zeros(1))

    def numpy_run():
        dynamics.simulate(t_frames, sched, dynamics.StarParams(), backend="numpy")

    live_run()  # compile / warm caches
    target_run()
    per_live = _best(live_run) / frames
    per_target = _best(target_run) / frames
    per_numpy = _best(numpy_run, repeat=2) / frames
    return [("live integrator, per 60 Hz frame", per_live), ("target step+state+shapes+hit_test, per frame", per_target),
            ("numpy path N=1, per 60 Hz frame (baseline)", per_numpy)]


def report_baseline(ref: str, rounds: int) -> None:
    """Per-frame target and live-integrator cost here and at commit ``ref``, same run."""
    import live_frames

    load0 = os.getloadavg()[0]
    res = live_frames.compare(ref, rounds=rounds)
    print(f"\n1b. Per frame against commit {ref}, same run, alternating blocks of 180 frames, {rounds} rounds "
          f"(load average {load0:.1f} -> {os.getloadavg()[0]:.1f}, {os.cpu_count()} cores)")
    print(f"{'what':48s} {'median':>10s} {'p99':>10s}")
    med = {}
    for (tree, mode), v in res.items():
        us = np.asarray(v) / 1e3
        med[(tree, mode)] = float(np.median(us))
        print(f"{mode + ' frame, ' + tree:48s} {med[(tree, mode)]:7.1f} us {np.percentile(us, 99):7.1f} us")
    for mode in live_frames.MODES:
        print(f"{'ratio this tree / ' + ref + ', ' + mode + ' (median)':48s} {med[('this tree', mode)] / med[(ref, mode)]:9.2f} x")


def bench_batch(n_trials: int, n_scipy: int, t_end: float) -> dict[str, float]:
    rng = np.random.default_rng(0)
    dep = np.tile(dynamics.departure_times(SHOTS, 0.1), (n_trials, 1))
    dep[:, [0, 1, 2, 4]] += rng.uniform(-0.05, 0.05, (n_trials, 4))
    t_out = np.linspace(0, t_end, int(t_end * 100) + 1)
    sched = dynamics.PlateSchedule(dep, np.zeros(n_trials))
    p = dynamics.StarParams()
    dynamics.simulate(t_out, dynamics.PlateSchedule(dep[:2], np.zeros(2)), p)  # compile / warm
    # Alternate new and old layouts so both see the same machine load.
    pb, x_rest = p.broadcast(n_trials), np.tile(dynamics.REST_STATE, (n_trials, 1))

    def per_trial_run():
        compiled.simulate_compiled(t_out, sched, pb, x_rest, 0, dynamics.DEFAULT_DT["rk4"], lockstep=False)

    per_trial_run()
    t_batch = t_per_trial = np.inf
    for _ in range(3):
        t_batch = min(t_batch, _best(lambda: dynamics.simulate(t_out, sched, p), repeat=1))
        t_per_trial = min(t_per_trial, _best(per_trial_run, repeat=1))
    c0 = time.process_time()  # CPU seconds over all threads: the intrinsic cost, less sensitive to a busy machine
    dynamics.simulate(t_out, sched, p)
    cpu_batch = time.process_time() - c0
    steps = int(np.ceil(t_end / dynamics.DEFAULT_DT["rk4"]))
    # Accuracy of the batch on a few trials, against a tight reference.
    probe = range(min(n_scipy, n_trials))
    refs = [solve_reference(t_out, dep[i], p, rtol=1e-12, atol=1e-14) for i in probe]
    x = dynamics.simulate(t_out, dynamics.PlateSchedule(dep[: len(refs)], np.zeros(len(refs))), p)
    err_batch = max(rms(x[i], refs[i]) for i in probe)
    # Loosest scipy tolerance that is at least as accurate.
    chosen = None
    for rtol in (1e-6, 1e-7, 1e-8, 1e-9, 1e-10, 1e-11):
        errs = [rms(solve_reference(t_out, dep[i], p, rtol=rtol, atol=rtol * 1e-2), refs[i]) for i in probe]
        if max(errs) <= err_batch:
            chosen = (rtol, max(errs))
            break
    rtol, err_scipy = chosen if chosen else (1e-11, float("nan"))
    t0 = time.perf_counter()
    for i in probe:
        solve_reference(t_out, dep[i], p, rtol=rtol, atol=rtol * 1e-2)
    t_scipy_per_trial = (time.perf_counter() - t0) / len(refs)
    out = {
        "n_trials": n_trials,
        "steps_per_trial": steps,
        "batch_s": t_batch,
        "batch_trial_steps_per_s": n_trials * steps / t_batch,
        "batch_trial_steps_per_cpu_s": n_trials * steps / cpu_batch,
        "per_trial_trial_steps_per_s": n_trials * steps / t_per_trial,
        "batch_rms_err": err_batch,
        "scipy_rtol": rtol,
        "scipy_rms_err": err_scipy,
        "scipy_s_per_trial": t_scipy_per_trial,
        "scipy_trial_steps_per_s": steps / t_scipy_per_trial,
    }
    out["speedup"] = out["batch_trial_steps_per_s"] / out["scipy_trial_steps_per_s"]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smaller sizes (a smoke run)")
    ap.add_argument("--baseline", metavar="REF", help="also time the live path per frame at git commit REF, in the same run")
    ap.add_argument("--baseline-rounds", type=int, default=20, help="alternating blocks of 180 frames per tree (default 20)")
    ap.add_argument("--single-only", action="store_true", help="skip the batch part")
    args = ap.parse_args()
    frames = 120 if args.quick else 600
    n_trials = 2000 if args.quick else 20000
    n_scipy = 3 if args.quick else 8
    t_end = 5.0

    print(f"numba compiled path: {'yes' if dynamics.HAVE_NUMBA else 'NO (numpy fallback)'}; cores: {os.cpu_count()}")
    print("\n1. Single trial, real time (RK4, dt = 1/240 s)")
    print(f"{'what':48s} {'per frame':>12s} {'of 16.7 ms budget':>18s}")
    rows = bench_single(frames)
    for name, s in rows:
        print(f"{name:48s} {s * 1e6:9.1f} us {s / FRAME_BUDGET_S:17.2%}")
    print(f"{'speedup live vs numpy N=1':48s} {rows[2][1] / rows[0][1]:10.1f} x")
    if args.baseline:
        report_baseline(args.baseline, args.baseline_rounds)
    if args.single_only:
        return

    print(f"\n2. Batch: {n_trials} trials x {t_end:g} s, reference sequence with jittered shot times")
    b = bench_batch(n_trials, n_scipy, t_end)
    print(f"{'method':44s} {'trial-steps/s':>14s} {'RMS err (rad)':>14s}")
    print(f"{'dynamics.simulate rk4 1/240 s (compiled)':44s} {b['batch_trial_steps_per_s']:14.3e} {b['batch_rms_err']:14.2e}")
    print(f"{'  previous layout: per trial, libm (same run)':44s} {b['per_trial_trial_steps_per_s']:14.3e}")
    print(f"{'  ratio lockstep / per-trial layout':44s} {b['batch_trial_steps_per_s'] / b['per_trial_trial_steps_per_s']:14.2f} x")
    print(f"{'scipy DOP853 loop, rtol ' + format(b['scipy_rtol'], 'g'):44s} {b['scipy_trial_steps_per_s']:14.3e} {b['scipy_rms_err']:14.2e}")
    print(f"{'ratio batch / scipy loop':44s} {b['speedup']:14.1f} x   (goal >= 100 x)")
    print(f"{'batch vs goal 1e7 trial-steps/s':44s} {b['batch_trial_steps_per_s'] / 1e7:14.2f} x")
    per_cpu = b["batch_trial_steps_per_cpu_s"]
    print(f"{'batch per CPU-second (all threads)':44s} {per_cpu:14.3e}   -> {os.cpu_count()} idle cores: ~{per_cpu * (os.cpu_count() or 1):.2e}/s")
    print(f"load average during the run: {os.getloadavg()[0]:.1f} (wall-clock rates shrink when other work shares the cores)")
    print("(a trial-step is one RK4 step of 1/240 s; the scipy loop is timed per trial and converted to the same unit)")


if __name__ == "__main__":
    main()
