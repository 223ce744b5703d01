"""The audit trail's cost: log bytes per hit and per minute, and sensor-thread CPU.

Usage: python benchmarks/bench_audit.py [--trials 3]

Plays the same seeded trials on the simulated rig (simulated clock, the real
detection pipeline) twice per camera resolution, with and without the audit
trail (sensors.audit), and reports the audit's bytes per hit (budget ~100 kB)
and per minute of session (budget ~5 MB at 30 fps), the JPEG crop sizes, and
the CPU time per camera frame with the audit as a ratio to the run without
it (the baseline, measured in the same run on the same frames).
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402

from sensors.simrig.offline import run_trials  # noqa: E402
import sensors.tracking  # noqa: E402,F401  (its one-off import cost is not timed)


def run(resolution: str, audit: bool, trials: int):
    c0 = time.process_time()
    rig, records = run_trials({"resolution": resolution, "audit": audit}, n_trials=trials, seed=2, timeout_s=8.0)
    cpu = time.process_time() - c0
    events = [e for r in records for e in r.events]
    return rig, events, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trials", type=int, default=3)
    args = ap.parse_args()
    for resolution in ("320x240", "640x480"):
        base_rig, _, base_cpu = run(resolution, False, args.trials)
        rig, events, cpu = run(resolution, True, args.trials)
        hits = sum(1 for e in events if e.kind == "hit")
        minutes = rig.camera.stats.exposed / rig.camera_config.fps / 60
        jpeg = [i["jpeg_bytes"] for e in events if e.kind == "audit" for i in e.data["images"]]
        audit_bytes = sum(len(json.dumps(e.data, separators=(",", ":"))) for e in events
                          if e.kind in ("audit", "rejected", "camera_image", "camera_annotations"))
        frames = rig.camera.stats.exposed
        print(f"{resolution}: {hits} hits in {minutes * 60:.0f} s simulated; audit {audit_bytes / max(hits, 1) / 1e3:.1f} kB "
              f"per hit (budget 100), {audit_bytes / minutes / 1e6:.2f} MB/min (budget 5); {rig.audit.images} crops, "
              f"JPEG median {np.median(jpeg) / 1e3:.1f} kB; CPU per frame {cpu / frames * 1e3:.2f} ms with audit, "
              f"{base_cpu / base_rig.camera.stats.exposed * 1e3:.2f} ms without: ratio {cpu / base_cpu * base_rig.camera.stats.exposed / frames:.3f}")


if __name__ == "__main__":
    main()
