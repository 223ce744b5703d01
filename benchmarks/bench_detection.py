"""Laser detection speed, Kalman step cost, and the 10-minute false-hit rate.

Usage: python benchmarks/bench_detection.py [--frames 600] [--speed-repeats 5] [--speed-room plain,busy_room]
       [--false-minutes 10] [--fps 30]
       [--room-seeds 11,12] [--room-conditions plain,shooting,busy_room,upside_down]

1. Per-frame ``SpotDetector.process`` time at 640x480 (median, p99) on
   pre-rendered MJPG-decoded frames (flicker, a walking blob, 0-3 spots in 3
   of 4 frames), for all frames and split into frames with and without spots
   drawn, against the baseline measured in the same run on the same frames: a
   plain ``cv2.threshold`` + ``connectedComponentsWithStats``; with the load
   average; one pass (wall time, preemption included) and the best of
   ``--speed-repeats`` passes per frame (its cost when it has a core).
   Goal (issue 10): p99 <= 2 ms, far inside the camera frame period.
   Then the same per frame on rendered room videos (``--speed-room``, seed 11):
   MJPG frames of a plain room and of a busy one (people, projected content).
2. ``AimTracker.step`` (one filterpy predict + update) cost.
3. False hits in ``--false-minutes`` of shot-free frames at ``--fps`` with
   ambient drift, lamp flicker and a person-sized blob walking back and
   forth (goal: <= 1 per 10 minutes). 0 skips it.
4. Recall, precision and median centre error on rendered 640x480 MJPG room
   videos (``sensors.synthetic_room``) for seeds the tests do not use (they
   use 1-9), per condition of issue 10's table (goal: >= 0.975, <= 0.5 px).
"""

from __future__ import annotations

import argparse
import os
import time

import cv2
import numpy as np

from sensors.detection import SpotDetector
from sensors.frames import Frame
from sensors.pipeline import LaserPipeline
from sensors.synthetic_views import SpotScene
from sensors.tracking import AimTracker


def percentiles(x):
    x = np.asarray(x) * 1e3
    return float(np.median(x)), float(np.percentile(x, 99))


def speed_frames(n_frames: int, fps: float, jpeg_quality: int = 90) -> list[tuple[Frame, int]]:
    """(frame, number of spots drawn): flicker, a person-sized blob walking across,
    0-3 spots in 3 of 4 frames after the first 20, JPEG-compressed and decoded
    like an MJPG camera's frames (its noise is spatially correlated)."""
    rng = np.random.default_rng(0)
    scene = SpotScene(noise_sd=2.0, seed=1, flicker_amplitude=0.05, blob_speed_px_s=200.0, fps=fps)
    out = []
    for i in range(n_frames):
        k = int(rng.integers(0, 4)) if i > 20 else 0
        spots = [(rng.uniform(20, 620), rng.uniform(20, 460), rng.uniform(15, 300), 1.3) for _ in range(k)]
        ok, buf = cv2.imencode(".jpg", scene.frame(i, spots), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        out.append((Frame(cv2.imdecode(buf, cv2.IMREAD_GRAYSCALE), i, None, int(i * 1e9 / fps), 1 / fps), k))
    return out


def _timed_pass(frames) -> tuple[np.ndarray, np.ndarray, int]:
    """One fresh detector over the frames: per-frame wall times of the detector
    and of the baseline (after the 20 warm-up frames), and the spots found."""
    det = SpotDetector()
    for f, _ in frames[:20]:
        det.process(f)
    t_det, t_base, found = [], [], 0
    for f, _ in frames[20:]:
        a = time.perf_counter()
        found += len(det.process(f))
        b = time.perf_counter()
        _, binary = cv2.threshold(f.image, 200, 255, cv2.THRESH_BINARY)
        cv2.connectedComponentsWithStats(binary, connectivity=8)
        t_det.append(b - a)
        t_base.append(time.perf_counter() - b)
    return np.asarray(t_det), np.asarray(t_base), found


def bench_speed(n_frames: int, fps: float, repeats: int = 5) -> None:
    """Wall time per frame of one pass (what a camera thread sees, preemption
    included) and, per frame, the best of ``repeats`` passes (the frame's cost
    when it has a core: on a loaded machine the first is mostly waiting)."""
    frames = speed_frames(n_frames, fps)
    drawn = np.asarray([k for _, k in frames[20:]])
    runs = [_timed_pass(frames) for _ in range(repeats)]
    load = os.getloadavg()
    print(f"detector speed at 640x480, MJPG-decoded frames ({len(drawn)} frames, {drawn.sum()} spots drawn, "
          f"{runs[0][2]} found); load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    for title, t_det, t_base in (("one pass", runs[0][0], runs[0][1]),
                                 (f"best of {repeats} passes per frame", np.min([r[0] for r in runs], axis=0),
                                  np.min([r[1] for r in runs], axis=0))):
        bm, bp = percentiles(t_base)
        print(f" {title}: baseline threshold+CC median {bm:.3f} ms, p99 {bp:.3f} ms (same frames, same run)")
        for label, sel in (("all frames", drawn >= 0), ("frames with spots", drawn > 0), ("frames without spots", drawn == 0)):
            dm, dp = percentiles(t_det[sel])
            print(f"  {label:21s} median {dm:.3f} ms, p99 {dp:.3f} ms  (x{dm / bm:.2f}, x{dp / bp:.2f} the baseline; "
                  f"{int(sel.sum())} frames; goal p99 <= 2 ms: {'met' if dp <= 2.0 else 'NOT met'})")


def bench_speed_room(conditions, seed: int, n_frames: int) -> None:
    """Per-frame time on the first ``n_frames`` of rendered room videos (a held-out
    seed), split by whether the detector found a spot, with the baseline per frame."""
    from sensors.synthetic_room import RoomVideo

    for cond in conditions:
        v = RoomVideo(cond, seed)
        frames = [img for _, img in zip(range(n_frames), v.frames())]
        det = SpotDetector()
        det.prime(frames[:15])
        t_det, t_base, found, n_rej = [], [], [], []
        for i, img in enumerate(frames):
            a = time.perf_counter()
            d = det.process(Frame(img, i, None, int(round(i * 1e9 / v.c.fps)), v.c.exposure_s))
            b = time.perf_counter()
            cv2.connectedComponentsWithStats(cv2.threshold(img, 200, 255, cv2.THRESH_BINARY)[1], connectivity=8)
            t_det.append(b - a)
            t_base.append(time.perf_counter() - b)
            found.append(len(d))
            n_rej.append(len(d.rejected))
        t_det, found, n_rej = np.asarray(t_det), np.asarray(found), np.asarray(n_rej)
        bm, bp = percentiles(t_base)
        load = os.getloadavg()[0]
        print(f"room video {cond} seed {seed}, {len(frames)} frames (load {load:.2f}): baseline median {bm:.3f} ms, p99 {bp:.3f} ms")
        for label, sel in (("frames with spots", found > 0), ("frames without spots", found == 0)):
            if sel.any():
                dm, dp = percentiles(t_det[sel])
                print(f"  {label:21s} median {dm:.3f} ms, p99 {dp:.3f} ms  (x{dm / bm:.2f}, x{dp / bp:.2f} the baseline; "
                      f"{int(sel.sum())} frames, {n_rej[sel].mean():.1f} candidates rejected per frame)")


def bench_kalman(n: int = 20000) -> None:
    tr = AimTracker()
    rng = np.random.default_rng(0)
    zs = rng.normal(0, 1, (n, 2)) + np.arange(n)[:, None]
    tr.step(0.0, zs[0])
    a = time.perf_counter()
    for i in range(1, n):
        tr.step(i / 120.0, zs[i])
    per = (time.perf_counter() - a) / (n - 1)
    a = time.perf_counter()
    for i in range(n, 2 * n):
        tr.step(i / 120.0, None)
    pred = (time.perf_counter() - a) / n
    print(f"Kalman AimTracker.step: predict+update {per * 1e6:.1f} us, predict only {pred * 1e6:.1f} us")


def bench_false_hits(minutes: float, fps: float) -> None:
    n = int(minutes * 60 * fps)
    scene = SpotScene(noise_sd=2.0, seed=7, flicker_amplitude=0.05, flicker_hz=7.0, ambient_drift=0.3,
                      drift_period_s=20.0, blob_speed_px_s=250.0, blob_delta=35.0, fps=fps)
    pipe = LaserPipeline()
    hits = []
    a = time.perf_counter()
    for i in range(n):
        hits += pipe.process(Frame(scene.frame(i), i, None, int(i * 1e9 / fps), 1 / fps))
    hits += pipe.flush()
    rate = len(hits) / minutes * 10
    print(f"false hits: {len(hits)} in {n} shot-free frames ({minutes:g} min at {fps:g} fps) = {rate:.2f} per 10 min "
          f"(goal <= 1); suppressed frames {pipe.detector.frames_suppressed}; {time.perf_counter() - a:.0f} s")
    for h in hits[:10]:
        print(f"   frame {h.onset_index} at ({h.x:.1f}, {h.y:.1f}), {h.sigma_score:.1f} sigma")


def bench_room(seeds, conditions) -> None:
    from sensors.pulse_scoring import score
    from sensors.synthetic_room import RoomVideo

    for cond in conditions:
        for seed in seeds:
            a = time.perf_counter()
            v = RoomVideo(cond, seed)
            frames = list(v.frames())
            pipe = LaserPipeline()
            pipe.detector.prime(frames[:15])
            hits = []
            for i, img in enumerate(frames):
                hits += pipe.process(Frame(img, i, None, int(round(i * 1e9 / v.c.fps)), v.c.exposure_s))
            hits += pipe.flush()
            sc = score(v.truth, [(h.onset_index, h.x, h.y) for h in hits])
            print(f"room {cond:12s} seed {seed}: {sc.line()}  ({len(frames)} frames at {v.c.fps:g} fps, "
                  f"{time.perf_counter() - a:.0f} s)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=600)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--speed-repeats", type=int, default=5, help="passes over the speed frames (best per frame)")
    ap.add_argument("--false-minutes", type=float, default=10.0)
    ap.add_argument("--speed-room", default="plain,busy_room", help="room videos to time per frame ('' skips)")
    ap.add_argument("--speed-room-frames", type=int, default=600)
    ap.add_argument("--room-seeds", default="11,12", help="held-out seeds for the room videos ('' skips)")
    ap.add_argument("--room-conditions", default="plain,shooting,busy_room,upside_down")
    args = ap.parse_args()
    bench_speed(args.frames, args.fps, args.speed_repeats)
    if args.speed_room:
        bench_speed_room(args.speed_room.split(","), 11, args.speed_room_frames)
    bench_kalman()
    if args.false_minutes > 0:
        bench_false_hits(args.false_minutes, args.fps)
    if args.room_seeds:
        bench_room([int(v) for v in args.room_seeds.split(",")], args.room_conditions.split(","))


if __name__ == "__main__":
    main()
