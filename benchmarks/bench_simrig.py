"""Cost of the simulated rig: shooter + synthetic camera + the real detection pipeline.

Usage: python benchmarks/bench_simrig.py [--seconds 30] [--fps 30]

For each camera resolution, plays trials on a simulated clock (no sleeping)
and reports the CPU time per simulated second as % of one core, the frame
rate the rig could sustain on one core, and the split between rendering and
detection. Baseline measured in the same run on the same frames: plain
``cv2.threshold`` + ``connectedComponentsWithStats`` (the cheapest detector
that could work), reported as the ratio rig-per-frame / baseline-per-frame.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from sensors.simrig.camera_model import CameraConfig, SyntheticCamera  # noqa: E402
from sensors.simrig.geometry import ViewGeometry  # noqa: E402
from sensors.simrig.offline import run_trials  # noqa: E402
import sensors.tracking  # noqa: E402,F401  (imported here so its one-off import cost is not timed)


def bench_resolution(resolution: str, seconds: float, fps: float) -> dict[str, float]:
    n_trials = max(1, int(round(seconds / 6.0)))  # a trial + ITI is ~5-7 s here
    c0, w0 = time.process_time(), time.perf_counter()
    rig, records = run_trials({"resolution": resolution, "camera_fps": fps, "exposure_s": min(0.02, 1 / fps)},
                              n_trials=n_trials, seed=1, timeout_s=8.0)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    st = rig.camera.stats
    sim_s = st.exposed / fps
    w, h = (int(v) for v in resolution.split("x"))

    # rendering alone, and the baseline detector, on frames like the rig's
    cam = SyntheticCamera(CameraConfig(fps=fps), ViewGeometry(camera_size=(w, h)), np.random.default_rng(0))
    frames = []
    t = time.process_time()
    for k in range(200):
        frames.append(cam.render(k / fps, k / fps + 0.02, ()))
    render_ms = (time.process_time() - t) / 200 * 1e3
    t = time.process_time()
    for img in frames:
        _, mask = cv2.threshold(img, 60, 255, cv2.THRESH_BINARY)
        cv2.connectedComponentsWithStats(mask, connectivity=8)
    base_ms = (time.process_time() - t) / len(frames) * 1e3
    per_frame_ms = cpu / max(st.exposed, 1) * 1e3
    pulses = sum(1 for r in records for e in r.events if e.kind == "truth")
    hits = sum(1 for r in records for e in r.events if e.kind == "hit")
    return {
        "resolution": resolution, "simulated_s": sim_s, "frames": st.exposed, "pulses": pulses, "hits": hits,
        "cpu_pct_of_core": 100.0 * cpu / sim_s, "wall_x_realtime": sim_s / wall,
        "sustainable_fps": 1000.0 / per_frame_ms, "rig_ms_per_frame": per_frame_ms,
        "render_ms_per_frame": render_ms, "baseline_threshold_cc_ms": base_ms,
        "ratio_rig_to_baseline": per_frame_ms / base_ms,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=30.0, help="simulated seconds per resolution")
    ap.add_argument("--fps", type=float, default=30.0)
    args = ap.parse_args()
    for res in ("320x240", "640x480"):
        r = bench_resolution(res, args.seconds, args.fps)
        print(f"{r['resolution']}: {r['simulated_s']:.0f} s simulated, {r['frames']} frames, {r['pulses']} pulses -> {r['hits']} hits; "
              f"{r['cpu_pct_of_core']:.1f} % of a core at {args.fps:g} fps (runs {r['wall_x_realtime']:.1f}x real time); "
              f"sustains {r['sustainable_fps']:.0f} fps on one core; {r['rig_ms_per_frame']:.2f} ms/frame "
              f"(render {r['render_ms_per_frame']:.2f}); baseline threshold+CC {r['baseline_threshold_cc_ms']:.3f} ms/frame, "
              f"ratio {r['ratio_rig_to_baseline']:.1f}x")


if __name__ == "__main__":
    main()
