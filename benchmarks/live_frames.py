"""Per-frame cost of the Death Star's live path, this tree against another commit, in the same run.

Used by ``bench_dynamics.py --baseline REF``. Each tree runs in its own worker
process (this file with that tree's platform/ and plugins/ first on the path),
and the two take turns, block by block, so both see the same machine load.
A worker uses only what every version has: the target plugin contract
(reset, step, state, shapes, hit_test, apply_hit) and LiveStar
(schedule_departure, advance).

A frame is what the scheduler does each 60 Hz frame of a trial's motion
phase: ``step(t)``, ``state()``, ``shapes(t)``; and here one latency-
compensated ``hit_test`` 0.1 s back (the scheduler tests only arrived hits).
The pilot's raised start (25 deg) and a hit on every plate, applied 0.11 s
late as a camera delivers them, outside the timed part.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HITS = {6: "plate4", 30: "plate1", 50: "plate5", 75: "plate2", 95: "plate3"}  # frame -> plate shot
SHOTS = [(-0.1, 4), (0.38, 1), (0.8, 5), (1.27, 2), (1.71, 3)]


def target_frames(frames: int) -> list[int]:
    """ns of each frame's step + state + shapes + hit_test."""
    from deathstar.target import DeathStarTarget

    pc = time.perf_counter_ns
    tg = DeathStarTarget()
    tg.reset({"initial_hinge_deg": 25.0}, 7)
    out = []
    for k in range(frames):
        t = k / 60.0
        t0 = pc()
        tg.step(t)
        tg.state()
        tg.shapes(t)
        tg.hit_test(640.0, 400.0, max(0.0, t - 0.1))
        out.append(pc() - t0)
        if k in HITS:
            tg.apply_hit(HITS[k], max(0.0, t - 0.11))
    return out


def live_frames(frames: int) -> list[int]:
    """ns of each frame's LiveStar.advance (RK4, dt 1/240 s: 4 steps), departures known ahead."""
    from deathstar import dynamics
    from deathstar.live import LiveStar

    pc = time.perf_counter_ns
    ls = LiveStar(dynamics.StarParams())
    for i, d in enumerate(dynamics.departure_times(SHOTS, 0.1)):
        ls.schedule_departure(i + 1, d)
    out = []
    for k in range(frames):
        t0 = pc()
        ls.advance(k / 60.0)
        out.append(pc() - t0)
    return out


MODES = {"target": target_frames, "live": live_frames}


def worker() -> None:
    """Answer 'mode frames' lines on stdin with a JSON list of per-frame ns."""
    for fn in MODES.values():
        fn(120)  # compile / warm caches
    print("ready", flush=True)
    for line in sys.stdin:
        mode, n = line.split()
        print(json.dumps(MODES[mode](int(n))), flush=True)


def _spawn(tree: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(str(tree / d) for d in ("platform", "plugins")))
    p = subprocess.Popen([sys.executable, __file__, "--worker"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, env=env, text=True)
    if p.stdout.readline().strip() != "ready":
        raise RuntimeError(f"live_frames worker for {tree} did not start (see its error above)")
    return p


def _export(ref: str, into: str) -> Path:
    """The tree of commit ``ref`` (git archive), without touching the repository's worktrees."""
    tar = os.path.join(into, "tree.tar")
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", tar, ref, "platform", "plugins"], check=True)
    with tarfile.open(tar) as tf:
        tf.extractall(os.path.join(into, "tree"), filter="data")
    return Path(into, "tree")


def compare(ref: str, rounds: int = 20, frames: int = 180) -> dict[tuple[str, str], list[int]]:
    """Per-frame ns by (tree, mode), tree "HEAD tree" (this one) or ``ref``; blocks alternate."""
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this tree": ROOT, ref: _export(ref, tmp)}
        procs = {name: _spawn(tree) for name, tree in trees.items()}
        res: dict[tuple[str, str], list[int]] = {(n, m): [] for n in trees for m in MODES}
        try:
            for r in range(rounds):
                for mode in MODES:
                    for name in (list(trees) if r % 2 == 0 else list(trees)[::-1]):
                        procs[name].stdin.write(f"{mode} {frames}\n")
                        procs[name].stdin.flush()
                        res[(name, mode)] += json.loads(procs[name].stdout.readline())
        finally:
            for p in procs.values():
                p.stdin.close()
                p.wait()
    return res


if __name__ == "__main__" and sys.argv[1:] == ["--worker"]:
    worker()
