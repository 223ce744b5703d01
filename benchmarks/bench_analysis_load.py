"""Benchmark: loading a long session log into tables, and summarising it.

Usage: python benchmarks/bench_analysis_load.py [--minutes 5] [--trials 60]

Writes a synthetic session with ``motorlab.logging.SessionLog`` (target state
at 120 Hz and shapes of 6 elements at 60 Hz during motion, frame timings,
~6 hits a trial), then reports, as ratios against a baseline measured in the
same run on the same file (mcap's StreamReader yielding every record plus
``json.loads`` of every message: the irreducible cost of reading the log):

- ``load_session`` (tables for every topic)        goal: <= 4x the baseline
- ``trial_summary`` + ``shot_table`` + ``aggregate`` goal: <= 1x the baseline
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from mcap.records import Message
from mcap.stream_reader import StreamReader

from motorlab.logging import SessionLog
from motorlab_analysis import load_session
from motorlab_analysis.summary import aggregate, shot_table, trial_summary

NS = 1_000_000_000


def write_log(path: Path, minutes: float, trials: int) -> int:
    trial_s = minutes * 60.0 / trials
    n = 0
    with SessionLog(path) as log:
        log.metadata("session", {"participant": "P01", "wall_time_of_zero_ns": 0})
        for k in range(trials):
            t0 = k * trial_s
            base = {"trial_index": k, "trial_key": f"t{k}", "participant": "P01", "block": "main",
                    "condition": "a" if k % 2 else "b", "practice": False}
            for event, dt in (("prepare", 0.0), ("activator_hit", 0.5), ("motion_start", 1.0)):
                log.write("/trial", {**base, "event": event, "t_ns": int((t0 + dt) * NS),
                                     "params": {"target_params": {"b1": 1.0}}}, int((t0 + dt) * NS))
                n += 1
            motion = trial_s - 2.0
            for i in range(int(motion * 120)):
                t = i / 120
                log.write("/target/state", {"trial_index": k, "t": t, "state": {
                    "theta1": t, "omega1": 1.0, "theta2": 1.5, "omega2": 0.0, "masses": [2.5] * 5}},
                    int((t0 + 1.0 + t) * NS))
                n += 1
                if i % 2 == 0:
                    shapes = [{"id": f"plate{j}", "x": 100.0 * j + t, "y": 200.0, "radius": 30.0, "active": True}
                              for j in range(1, 6)] + [{"id": "activator", "x": 0, "y": 0, "radius": 30, "active": False}]
                    log.write("/target/shapes", {"trial_index": k, "t": t, "shapes": shapes}, int((t0 + 1.0 + t) * NS))
                    log.write("/render/frames", {"frame": n, "t_flip_ns": int((t0 + 1.0 + t) * NS),
                                                 "interval_ns": 16_666_667, "dropped": False}, int((t0 + 1.0 + t) * NS))
                    n += 2
            for j in range(6):
                t = 0.3 + j * 0.4
                log.write("/hits", {"trial_index": k, "phase": "motion", "t_ns": int((t0 + 1.0 + t) * NS), "t_trial": t,
                                    "x": 100.0 * (j % 5 + 1), "y": 200.0, "target_id": f"plate{j % 5 + 1}" if j < 5 else None,
                                    "miss_distance_px": -10.0, "nearest_id": f"plate{j % 5 + 1}", "sensor": "s",
                                    "latency_s": 0.01}, int((t0 + 1.0 + t) * NS) + 10_000_000)
                n += 1
            log.write("/trial", {**base, "event": "end", "t_ns": int((t0 + trial_s - 0.5) * NS),
                                 "outcome": {"end_reason": "all_down"}}, int((t0 + trial_s - 0.5) * NS))
            n += 1
            log.checkpoint()
    return n


def baseline(path: Path) -> int:
    count = 0
    with open(path, "rb") as fh:
        for record in StreamReader(fh).records:
            if isinstance(record, Message):
                json.loads(record.data)
                count += 1
    return count


def best_of(fn, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--trials", type=int, default=60)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "long.mcap"
        n = write_log(path, args.minutes, args.trials)
        size = path.stat().st_size
        assert baseline(path) == n
        t_base = best_of(lambda: baseline(path))
        t_load = best_of(lambda: load_session(path))
        data = load_session(path)

        def summarise():
            shots = shot_table(data)
            aggregate(trial_summary(data))

        t_sum = best_of(summarise)
    print(f"log: {n} messages, {size} bytes, {args.trials} trials")
    print(f"baseline (StreamReader + json.loads): {t_base:.3f} s  ({n / t_base:,.0f} msg/s)")
    print(f"load_session: {t_load:.3f} s  ratio {t_load / t_base:.2f}x  (goal <= 4x)")
    print(f"summaries:    {t_sum:.3f} s  ratio {t_sum / t_base:.2f}x  (goal <= 1x)")


if __name__ == "__main__":
    main()
