"""Hit latency in the pilot: reported hit vs true pulse, arrival vs pulse, departure lateness.

Usage: python benchmarks/bench_rig_latency.py [--trials 4] [--keep DIR]

Runs `platform run` (headless) on protocols/pilot.yaml shortened to one
participant and ``--trials`` main-block trials, then reads the log: every
resolved hit paired with the simulated rig's ground-truth pulse. Reports
percentiles of (hit time - pulse), (arrival - pulse), (arrival - hit time -
shot_to_departure_s: how far past its wanted departure a hit already is when
it arrives) and late_by_s, the last two also in display frames (the
baseline: one frame period of the same run's display). Also the share of
dropped display frames, since the audit trail must not cost frames.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import yaml
from mcap.reader import make_reader

REPO = Path(__file__).resolve().parents[1]
NS = 1_000_000_000


def pct(a) -> str:
    a = np.asarray(a, float) * 1e3
    return f"p5 {np.percentile(a, 5):7.1f}  median {np.median(a):7.1f}  p95 {np.percentile(a, 95):7.1f} ms (n {a.size})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=4)
    ap.add_argument("--keep", metavar="DIR", help="write the run here (default: a temporary folder)")
    args = ap.parse_args()
    folder = Path(args.keep or tempfile.mkdtemp(prefix="bench_rig_latency_"))
    folder.mkdir(parents=True, exist_ok=True)
    protocol = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    protocol["participants"] = {"count": 1, "prefix": "P"}
    protocol["trial"]["iti_s"] = 0.7
    for screen in protocol.get("screens", {}).values():
        screen["duration_s"] = 0.1
    main_block = next(b for b in protocol["blocks"] if b["name"] == "main")
    main_block["repetitions"] = max(1, (args.trials + 2) // 3)
    protocol["blocks"] = [main_block]
    path = folder / "pilot_bench.yaml"
    path.write_text(yaml.safe_dump(protocol))
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    done = subprocess.run([sys.executable, "-m", "motorlab.cli", "run", str(path), "--out", str(folder), "--headless"],
                          env=env, capture_output=True, text=True)
    if done.returncode:
        sys.exit(done.stderr[-2000:])
    (log,) = sorted(folder.rglob("*.mcap"))
    hits, truths, frames = [], [], []
    with open(log, "rb") as fh:
        for _, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            d = json.loads(m.data)
            if ch.topic == "/hits":
                hits.append(d)
            elif ch.topic == "/sensor/simulated_rig/truth":
                truths.append(d["data"]["t_true_ns"])
            elif ch.topic == "/render/frames":
                frames.append(d)
    period = float(np.median([f["interval_ns"] for f in frames if f["interval_ns"]])) / NS
    t_true = np.array(sorted(truths))
    hit_vs_pulse, arrival_vs_pulse, past_wanted, late = [], [], [], []
    delay = 0.1  # shot_to_departure_s in pilot.yaml (Table 1)
    for h in hits:
        k = int(np.argmin(np.abs(t_true - h["t_ns"])))
        arrival = h["t_ns"] + h["latency_s"] * NS
        hit_vs_pulse.append((h["t_ns"] - t_true[k]) / NS)
        arrival_vs_pulse.append((arrival - t_true[k]) / NS)
        if h.get("late_by_s") is not None:
            late.append(h["late_by_s"])
            past_wanted.append(h["latency_s"] - delay)
    print(f"log {log}; {len(hits)} hits, {len(truths)} pulses; display frame {period * 1e3:.2f} ms; "
          f"{sum(f['dropped'] for f in frames)} of {len(frames)} frames dropped")
    print(f"hit time - pulse      {pct(hit_vs_pulse)}")
    print(f"arrival - pulse       {pct(arrival_vs_pulse)}")
    if late:
        print(f"arrival - wanted dep. {pct(past_wanted)}  = {np.median(past_wanted) / period:.2f} display frames (median)")
        print(f"late_by_s             {pct(late)}  = {np.median(late) / period:.2f} display frames (median); "
              f"{sum(v == 0 for v in late)} of {len(late)} on time")


if __name__ == "__main__":
    main()
