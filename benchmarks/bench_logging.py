"""Cost of session logging: per message, and per second of pilot-like load as % of a core.

Usage: python benchmarks/bench_logging.py [--seconds 20]

Pilot-like load per second of session: 60 x /target/state, 60 x
/target/shapes (6 shapes), 60 x /render/frames, 120 x camera spot events,
~2 hits, plus the flush every 0.5 s and a checkpoint (fsync) every 3 s (a
trial end). Measured for the main-loop writer and the writer thread, against
two baselines in the same run: json.dumps alone (the floor), and mcap's
default writer (1 MiB chunks, no flushing: not crash safe).
Goal (issue 2): < 5 % of a core.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time

from mcap.writer import Writer

from motorlab.logging import SessionLog
from motorlab.logging.writer import encode


def second_of_load(k: int):
    """(topic, message, log_time) for one second of pilot-like load starting at second k."""
    base = k * 1_000_000_000
    out = []
    for f in range(60):
        t = base + f * 16_666_667
        out.append(("/target/state", {"trial_index": k, "t": f / 60, "state": {"theta1": 0.1 * f, "omega1": 1.0, "theta2": 1.5, "omega2": -0.3, "masses": [2.5, 2.5, 2.5, 0.0, 2.5]}}, t))
        out.append(("/target/shapes", {"trial_index": k, "t": f / 60, "shapes": [{"id": f"plate{i}", "x": 100.0 + i, "y": 200.0 + f, "radius": 30.0, "active": True} for i in range(5)] + [{"id": "activator", "x": 5.0, "y": 5.0, "radius": 9.0, "active": False}]}, t))
        out.append(("/render/frames", {"frame": k * 60 + f, "t_flip_ns": t, "t_deadline_ns": t, "interval_ns": 16_666_667, "dropped": False, "trial_index": k}, t))
    for s in range(120):
        t = base + s * 8_333_333
        out.append(("/sensor/nir_camera/spot", {"sensor": "nir_camera", "kind": "spot", "trial_index": k, "t_ns": t, "t_device_ns": t - 5, "t_arrival_ns": t + 9, "data": {"x": 320.5, "y": 240.25, "area": 12, "peak": 250}}, t + 9))
    for h in range(2):
        t = base + 300_000_000 * (h + 1)
        out.append(("/hits", {"trial_index": k, "phase": "motion", "t_ns": t, "t_trial": 0.3, "x": 1.0, "y": 2.0, "target_id": "plate1", "miss_distance_px": -3.0, "nearest_id": "plate1", "sensor": "nir_camera", "latency_s": 0.04}, t + 40_000_000))
    out.sort(key=lambda m: m[2])
    return out


def measure(kind: str, seconds: int, tmp: str) -> dict[str, float]:
    loads = [second_of_load(k) for k in range(seconds)]
    n = sum(len(l) for l in loads)
    path = os.path.join(tmp, f"{kind}.mcap")
    p0, w0 = time.process_time(), time.perf_counter()
    main0 = time.thread_time()
    if kind == "json.dumps only (floor)":
        for load in loads:
            for _, msg, _ in load:
                encode(msg)
    elif kind == "mcap default (1 MiB, no flush)":
        with open(path, "wb") as fh:
            w = Writer(fh)
            w.start()
            ch = {}
            for load in loads:
                for topic, msg, t in load:
                    if topic not in ch:
                        sid = w.register_schema(topic, "jsonschema", b"{}")
                        ch[topic] = w.register_channel(topic, "json", sid)
                    w.add_message(ch[topic], t, json.dumps(msg).encode(), t)
            w.finish()
    else:
        log = SessionLog(path, threaded=(kind == "SessionLog, writer thread"))
        worst_call = worst_flush = worst_ckpt = 0.0
        for k, load in enumerate(loads):
            for i, (topic, msg, t) in enumerate(load):
                a = time.perf_counter()
                log.write(topic, msg, t)
                worst_call = max(worst_call, time.perf_counter() - a)
                if i in (len(load) // 2, len(load) - 1):  # the main loop ticks every frame; a flush is due every 0.5 s
                    log._last_flush = 0
                    a = time.perf_counter()
                    log.tick()
                    worst_flush = max(worst_flush, time.perf_counter() - a)
            if k % 3 == 2:
                a = time.perf_counter()
                log.checkpoint()  # a trial end: flush + fsync, waited for
                worst_ckpt = max(worst_ckpt, time.perf_counter() - a)
        main_cpu = time.thread_time() - main0
        log.close()
    cpu = time.process_time() - p0
    main_cpu = time.thread_time() - main0 if kind != "SessionLog, writer thread" else main_cpu
    wall = time.perf_counter() - w0
    extra = {} if not kind.startswith("SessionLog") else {"max_write_ms": 1e3 * worst_call, "max_flush_ms": 1e3 * worst_flush, "max_checkpoint_ms": 1e3 * worst_ckpt}
    return {
        **extra,
        "messages": n,
        "us_per_msg_cpu": 1e6 * cpu / n,
        "us_per_msg_main_thread": 1e6 * main_cpu / n,
        "pct_core_per_session_s": 100.0 * cpu / seconds,
        "pct_core_main_thread": 100.0 * main_cpu / seconds,
        "wall_s": wall,
        "bytes": os.path.getsize(path) if os.path.exists(path) else 0,
    }


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=int, default=20, help="seconds of pilot-like load to log")
    a = ap.parse_args(argv)
    tmp = tempfile.mkdtemp()
    kinds = ["json.dumps only (floor)", "mcap default (1 MiB, no flush)", "SessionLog, main loop", "SessionLog, writer thread"]
    res = {k: measure(k, a.seconds, tmp) for k in kinds}
    print(f"{a.seconds} s of pilot-like load, {res[kinds[0]]['messages'] / a.seconds:.0f} messages per session second; machine load {os.getloadavg()[0]:.2f}")
    for k, r in res.items():
        print(f"{k:32s} " + "  ".join(f"{n}={v:.2f}" if isinstance(v, float) else f"{n}={v}" for n, v in r.items()))
    ours = res["SessionLog, main loop"]
    print(f"crash safety costs {ours['us_per_msg_cpu'] / res[kinds[1]]['us_per_msg_cpu']:.2f}x mcap's default writer; "
          f"{ours['us_per_msg_cpu'] / res[kinds[0]]['us_per_msg_cpu']:.2f}x json.dumps alone")
    thr = res["SessionLog, writer thread"]
    print(f"writer thread: main-thread cost {thr['pct_core_main_thread']:.2f} % vs {ours['pct_core_main_thread']:.2f} % of a core in the main loop; "
          f"total {thr['pct_core_per_session_s']:.2f} % vs {ours['pct_core_per_session_s']:.2f} %")
    print("goal (< 5 % of a core):", "met" if ours["pct_core_per_session_s"] < 5 else "NOT met")
    return 0


if __name__ == "__main__":
    sys.exit(main())
