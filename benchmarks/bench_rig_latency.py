"""Hit latency in the pilot, per hit: where the time goes, and how late each departure is.

Usage: python benchmarks/bench_rig_latency.py [--trials 6] [--virtual] [--keep DIR]

Runs protocols/pilot.yaml shortened to one participant and ``--trials``
main-block trials (``sensors.simrig.virtual_sessions.short_pilot``): by
default with `platform run --headless` in real time, with ``--virtual`` in
process on a virtual clock (the same scheduler, target and rig, without the
machine's load in the timing). Then reads the log back and prints, per
resolved motion hit (``sensors.simrig.latency_budget``): the display lag,
the wait from the pulse to the end of the exposure that saw it, the camera's
delay, arrival - hit time (the same for every hit of a rig), the hit time's
error against the target time the shooter saw, the host's part (arrival ->
the host has the hit -> the display frame the departure is due at) and
late_by_s, also in display frames. Report `uptime` with real-time numbers.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

from sensors.simrig.latency_budget import budget_rows, describe, display_period_s, read_topics
from sensors.simrig.virtual_sessions import run_protocol, short_pilot

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=6, help="main-block trials (whole repetitions of its 3 conditions)")
    ap.add_argument("--virtual", action="store_true", help="run in process on a virtual clock instead of in real time")
    ap.add_argument("--keep", metavar="DIR", help="write the run here (default: a temporary folder)")
    args = ap.parse_args()
    folder = Path(args.keep or tempfile.mkdtemp(prefix="bench_rig_latency_"))
    folder.mkdir(parents=True, exist_ok=True)
    pilot = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    protocol = short_pilot(pilot, repetitions=max(1, (args.trials + 2) // 3))
    if args.virtual:
        outcome = run_protocol(protocol, folder, "shortened pilot")
        if outcome.status != "completed":
            sys.exit(f"virtual pilot: {outcome.status}")
        log = outcome.log
    else:
        path = folder / "pilot_bench.yaml"
        path.write_text(yaml.safe_dump(protocol))
        env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
        done = subprocess.run([sys.executable, "-m", "motorlab.cli", "run", str(path), "--out", str(folder), "--headless"],
                              env=env, capture_output=True, text=True)
        if done.returncode:
            sys.exit(done.stderr[-2000:])
        (log,) = sorted(folder.rglob("*.mcap"))
    topics = read_topics(log)
    frames = [m for _, m in topics["/render/frames"]]
    cfg = next(m["data"] for _, m in topics["/sensor/simulated_rig/status"] if m["data"].get("status") == "configured")
    print(f"log {log} ({'virtual clock' if args.virtual else 'real time'}); rig: {cfg['fps']:g} fps, exposure "
          f"{cfg['exposure_s'] * 1e3:g} ms, camera delay {cfg['camera_delay_s'] * 1e3:g} ms, display lag "
          f"{cfg['display_lag_s'] * 1e3:g} ms, measured latency {cfg['latency_s'] * 1e3:.2f} ms; "
          f"{sum(f['dropped'] for f in frames)} of {len(frames)} display frames dropped")
    for line in describe(budget_rows(topics), display_period_s(topics)):
        print(line)


if __name__ == "__main__":
    main()
