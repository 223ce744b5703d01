"""Strategy and replay speed, as ratios against baselines measured in the same run.

    .venv/bin/python benchmarks/bench_strategy.py [--shooters 10000] [--workers 2] [--quick] [--log LOG.mcap]

1. `platform strategy`'s study: every policy (24 fixed orders + 3 adaptive)
   x N shooters in-process, against the goal (60 s for N = 10,000 on 2
   cores) and against the per-trial engagement of tests/strategy/bruteforce.py
   (the rig's shooter against the real-time target, one trial at a time) on
   a small sample: trials per second, batch / per-trial.
2. The same study on a LocalCluster of ``--workers`` processes: wall time
   cluster / in-process (same seed, so the tables are also compared).
3. Replay: `platform replay` of a session log (a short headless pilot run
   made here unless ``--log`` is given), as a multiple of the trials' real time.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "strategy"))

import numpy as np  # noqa: E402

from motorlab import cluster  # noqa: E402
from motorlab_analysis.replay import replay_log  # noqa: E402
from motorlab_analysis.strategy.scenario import scenario  # noqa: E402
from motorlab_analysis.strategy.study import run_study, run_task  # noqa: E402

GOAL_S = 60.0


def load() -> str:
    """The machine's load average (1, 5, 15 min): timings on a shared machine mean little without it."""
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg()) + f" on {os.cpu_count()} cores"


def bench_study(shooters: int, workers: int) -> None:
    sc = scenario()
    run_study(sc, 64, seed=1, policy_names=["4,1,5,2,3", "highest_first"])  # compile / load the cache first
    t0, c0 = time.perf_counter(), time.process_time()
    serial = run_study(sc, shooters, seed=1)
    t_serial, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = len(serial.table) * shooters
    print(f"strategy in-process: {len(serial.table)} policies x {shooters} shooters = {n} trials in {t_serial:.1f} s "
          f"({n / t_serial:.0f} trials/s); goal {GOAL_S:.0f} s for 10000 shooters -> scaled {t_serial * 10000 / shooters:.1f} s; "
          f"CPU {cpu:.1f} s of this process (all its threads; on idle cores the wall time is at least CPU / cores); {load()}")

    from bruteforce import brute_trial

    k = 12
    t0 = time.perf_counter()
    for seed in range(k):
        brute_trial(sc, "4,1,5,2,3", seed)
    rate_brute = k / (time.perf_counter() - t0)
    print(f"per-trial engagement (rig shooter vs real-time target): {rate_brute:.1f} trials/s; "
          f"batch / per-trial = {n / t_serial / rate_brute:.0f}x")

    with cluster.client_for(workers=workers) as client:
        threads = cluster.threads_per_worker(client)

        def runner(sc_, todo, on_done):
            return cluster.map_ordered(client, run_task, todo, sc_, on_done=on_done, numba_threads=threads)

        run_study(sc, 64, seed=1, policy_names=["4,1,5,2,3", "highest_first"], runner=runner)  # warm the workers
        t0 = time.perf_counter()
        dist = run_study(sc, shooters, seed=1, runner=runner)
        t_dist = time.perf_counter() - t0
    same = serial.table.equals(dist.table)
    print(f"strategy on a {workers}-worker LocalCluster: {t_dist:.1f} s; cluster / in-process = {t_dist / t_serial:.2f} "
          f"(tables identical: {same}); {load()}")


def _pilot_log(folder: Path) -> Path:
    import yaml

    protocol = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    protocol["participants"] = {"count": 1, "prefix": "P"}
    protocol["trial"].update({"iti_s": 0.2})
    for screen in protocol.get("screens", {}).values():
        screen["duration_s"] = 0.1
    path = folder / "pilot_bench.yaml"
    path.write_text(yaml.safe_dump(protocol))
    subprocess.run([sys.executable, "-m", "motorlab.cli", "run", str(path), "--out", str(folder), "--headless", "--no-realtime"],
                   check=True, capture_output=True)
    return sorted(folder.rglob("*.mcap"))[0]


def bench_replay(log: str | None) -> None:
    from motorlab.logging.reader import salvage
    from motorlab_analysis.replay import read_trials

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(log) if log else _pilot_log(Path(tmp))
        replay_log(str(path))  # warm: imports, compiled step
        t0 = time.perf_counter()
        res = replay_log(str(path))
        wall = time.perf_counter() - t0
        shown = sum(t.duration_s for t in read_trials(salvage(str(path))))
    frames = sum(t.frames for t in res.trials)
    print(f"replay: {len(res.trials)} trials, {frames} frames, {shown:.1f} s of motion in {wall:.2f} s = "
          f"{shown / wall:.1f}x real time (all reproduce: {res.ok}, largest angle difference "
          f"{max(t.max_angle_diff for t in res.trials):.3g} rad); {load()}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--shooters", type=int, default=10000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="1000 shooters")
    ap.add_argument("--log", help="replay this session log instead of a fresh short pilot run")
    args = ap.parse_args()
    np.seterr(all="ignore")
    print(f"start: {load()}")
    bench_replay(args.log)
    bench_study(1000 if args.quick else args.shooters, args.workers)


if __name__ == "__main__":
    main()
