"""Frame-interval statistics of the headless 60 Hz deadline loop.

Usage: python benchmarks/bench_frame_loop.py [--seconds 10] [--rate 60] [--load]

Reports median / p99 interval, p99 |interval - period|, lateness of flips
after their deadline, and dropped frames (> 1.2 x period), for the deadline
loop and, as the baseline measured in the same run, pygame's Clock.tick.
Goal (issue 2): p99 within 1 ms of the period, < 0.1 % dropped. The full
measurement is ``--seconds 300``. ``--load`` adds what a session adds: a
sensor thread polling at 1 kHz, target rendering and MCAP logging.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import numpy as np  # noqa: E402

from motorlab.clock import SessionClock  # noqa: E402
from motorlab.display import Display, FramePacer  # noqa: E402


def stats(intervals_ns: np.ndarray, period_ns: int, late_ns: np.ndarray | None = None) -> dict[str, float]:
    iv = intervals_ns / 1e6
    out = {
        "frames": float(len(iv) + 1),
        "median_ms": float(np.median(iv)),
        "p99_ms": float(np.percentile(iv, 99)),
        "p99_abs_err_ms": float(np.percentile(np.abs(iv - period_ns / 1e6), 99)),
        "max_ms": float(iv.max()),
        "dropped_pct": float(100.0 * np.mean(intervals_ns > 1.2 * period_ns)),
        "mean_rate_err_pct": float(100.0 * (np.mean(iv) / (period_ns / 1e6) - 1.0)),
    }
    if late_ns is not None:
        out["p99_late_ms"] = float(np.percentile(late_ns / 1e6, 99))
    return out


def run_deadline(seconds: float, rate: float, load: bool, threaded_log: bool = False, realtime: bool = True) -> tuple[dict[str, float], str]:
    clock = SessionClock()
    disp = Display((1280, 720), headless=True)
    pacer = FramePacer(clock, rate)
    from motorlab.display import drop_realtime_priority, request_realtime_priority

    # as `platform run` does: real-time priority first, so every thread of the process inherits it
    # (a normal-priority thread preempted while holding the GIL stalls a real-time main thread)
    prio = request_realtime_priority() if realtime else "normal priority"
    stop = threading.Event()
    log = None
    target = None
    if load:
        from motorlab.logging.writer import SessionLog

        def sensor_thread() -> None:  # what a camera/shooter thread does: wake at 1 kHz
            while not stop.is_set():
                _ = clock.now_ns()
                time.sleep(0.001)

        threading.Thread(target=sensor_thread, daemon=True).start()
        log = SessionLog(os.path.join(tempfile.mkdtemp(), "bench.mcap"), threaded=threaded_log)
        try:
            from swinging_plate.target import SwingingPlate

            target = SwingingPlate()
            target.reset({}, 0)
        except ImportError:
            target = None
    flips, late = [], []
    n = int(seconds * rate)
    for i in range(n):
        d = pacer.next_deadline()
        disp.clear()
        if target is not None:
            t = i / rate
            target.step(t)
            target.render(disp.surface, t)
            log.write("/target/state", {"trial_index": 0, "t": t, "state": target.state()}, d)
            shapes = [{"id": sh.id, "x": sh.x, "y": sh.y, "radius": sh.radius, "active": sh.active} for sh in target.shapes(t)]
            log.write("/target/shapes", {"trial_index": 0, "t": t, "shapes": shapes * 3}, d)
            for k in range(2):  # a 120 Hz camera's spot events
                log.write("/sensor/cam/spot", {"sensor": "cam", "kind": "spot", "trial_index": 0, "t_ns": d, "t_device_ns": None, "t_arrival_ns": d, "data": {"x": 1.0, "y": 2.0}}, d)
            if i % 180 == 179:
                log.checkpoint()  # a trial end every 3 s
        pacer.wait(d)
        tf = disp.flip(clock)
        ft = pacer.flipped(d, tf)
        if log is not None:
            log.write("/render/frames", ft.as_message(0), tf)
            log.tick()
        flips.append(tf)
        late.append(tf - d)
    drop_realtime_priority()
    stop.set()
    if log is not None:
        log.close()
    disp.close()
    return stats(np.diff(np.array(flips)), pacer.period_ns, np.array(late)), prio


def run_clock_tick(seconds: float, rate: float) -> dict[str, float]:
    import pygame

    disp = Display((1280, 720), headless=True)
    ck = pygame.time.Clock()
    flips = []
    for _ in range(int(seconds * rate)):
        disp.clear()
        ck.tick(rate)
        pygame.display.flip()
        flips.append(time.perf_counter_ns())
    disp.close()
    return stats(np.diff(np.array(flips)), int(round(1e9 / rate)))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0, help="duration of each measurement (300 for the full one)")
    ap.add_argument("--rate", type=float, default=60.0)
    ap.add_argument("--load", action="store_true", help="add a 1 kHz sensor thread, rendering and logging")
    ap.add_argument("--threaded-log", action="store_true", help="with --load: log through the writer thread")
    ap.add_argument("--no-realtime", action="store_true", help="do not ask for SCHED_FIFO (what `platform run` does by default)")
    ap.add_argument("--baseline-seconds", type=float, default=None, help="duration of the Clock.tick baseline (default: min(seconds, 5))")
    a = ap.parse_args(argv)
    period_ms = 1e3 / a.rate
    base = run_clock_tick(a.baseline_seconds or min(a.seconds, 5.0), a.rate)
    ours, prio = run_deadline(a.seconds, a.rate, a.load, a.threaded_log, realtime=not a.no_realtime)
    print(f"period {period_ms:.3f} ms, {a.seconds:g} s, load={'yes' if a.load else 'no'}{' (writer thread)' if a.threaded_log else ''}, {prio}, machine load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name, s in (("pygame Clock.tick (baseline)", base), ("deadline loop", ours)):
        print(f"{name:30s} " + "  ".join(f"{k}={v:.3f}" for k, v in s.items()))
    ratio = base["p99_abs_err_ms"] / max(ours["p99_abs_err_ms"], 1e-6)
    print(f"p99 |interval-period|: deadline loop is {ratio:.1f}x tighter than Clock.tick; "
          f"mean rate error {ours['mean_rate_err_pct']:+.3f} % vs {base['mean_rate_err_pct']:+.3f} %")
    goal = ours["p99_abs_err_ms"] <= 1.0 and ours["dropped_pct"] < 0.1
    print("goal (p99 within 1 ms of the period, < 0.1 % dropped):", "met" if goal else "NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
