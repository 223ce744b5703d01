"""`platform detect VIDEO [--homography H.json] -o HITS.csv` (docs/spec/cli.md).

One row per hit: t (onset, s from the first frame: container timestamps,
else frame index / frame rate), x, y (camera px, or projector px with a
homography), then frame, n_frames, camera px, peak, sigma score,
uncertainty and whether the hit was a recoil streak.
"""

from __future__ import annotations

import csv
import dataclasses
from pathlib import Path

from motorlab.command_spec import Arg, Command
from motorlab.cliargs import output_file
from motorlab.errors import BadInput

PRIME_FRAMES = 15  # frames whose median and MAD seed the background

COLUMNS = ["t", "x", "y", "frame", "n_frames", "x_cam", "y_cam", "peak", "sigma_score", "uncertainty_px", "streak", "held"]


def detect_video(video: str | Path, homography=None, fps: float | None = None, detector: dict | None = None,
                 noise: dict | None = None):
    """Hits of a video file -> list of row dicts (columns ``COLUMNS``). ``noise``, if
    given, receives what the detector read of the video's noise tail."""
    from ..camera import CameraSource
    from ..pipeline import LaserPipeline

    from ..pipeline import as_mapping

    mapping = as_mapping(homography)
    hits = []
    # Learn the background from the first frames robustly, then search every
    # frame from the first: a shot in the opening frames is not lost to warm-up.
    with CameraSource(str(video), fps=fps) as src:
        opening = [f.image for f, _ in zip(src, range(PRIME_FRAMES))]
    with CameraSource(str(video), fps=fps) as src:
        if mapping is not None and mapping.camera_size is not None and tuple(mapping.camera_size) != src.frame_size:
            raise BadInput(f"{homography}: calibrated for a {mapping.camera_size[0]}x{mapping.camera_size[1]} camera, "
                           f"but {video} is {src.frame_size[0]}x{src.frame_size[1]}")
        pipe = LaserPipeline({"detector": detector or {}}, homography=mapping)
        if len(opening) >= 3:
            pipe.detector.prime(opening)
        period_ns = 1e9 / src.fps
        first_ts = None
        n = 0

        def row(h):
            return {
                "t": round(h.t_arrival_ns * 1e-9, 9),
                "x": round(h.x, 3), "y": round(h.y, 3), "frame": h.onset_index, "n_frames": h.n_frames,
                "x_cam": round(h.x if h.x_cam is None else h.x_cam, 3),
                "y_cam": round(h.y if h.y_cam is None else h.y_cam, 3),
                "peak": round(h.peak, 1), "sigma_score": round(h.sigma_score, 2),
                "uncertainty_px": round(h.uncertainty_px, 4), "streak": int(h.is_streak), "held": int(h.held),
            }

        for frame in src:
            n += 1
            if first_ts is None and frame.t_device_ns is not None:
                first_ts = frame.t_device_ns
            # Offline, "arrival" is the frame's time from the first frame; the
            # latch stamps a hit with it, and we report that time unchanged.
            if frame.t_device_ns is not None and first_ts is not None:
                t_rel = frame.t_device_ns - first_ts
            else:
                t_rel = int(round(frame.index * period_ns))
            frame = dataclasses.replace(frame, t_arrival_ns=t_rel)
            hits.extend(pipe.process(frame))
        hits.extend(pipe.flush())
        if noise is not None:
            tail = pipe.detector.noise_tail
            noise.update(rate=tail.rate, factor=tail.factor, samples=tail.samples)
    # Hits are emitted at their onset and completed in place (n_frames, held)
    # while their pulse lasts: write them once the video is done.
    rows = [row(h) for h in hits]
    if n == 0:
        raise BadInput(f"{video}: the video has no readable frames")
    rows.sort(key=lambda r: r["t"])
    return rows


def run(args) -> int:
    out = output_file(args.out)
    if args.fps is not None and not (0 < args.fps <= 2000):
        raise BadInput(f"--fps {args.fps}: must be a frame rate in (0, 2000]")
    det = {} if args.k_sigma is None else {"k_sigma": args.k_sigma}
    noise: dict = {}
    rows = detect_video(args.video, args.homography, args.fps, det, noise)
    with out.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)
    units = "projector px" if args.homography else "camera px"
    print(f"{len(rows)} hits -> {out} ({units})")
    if noise.get("factor", 1.0) > 1.0:
        from ..noise_tail import REFERENCE_RATE, Z
        # a researcher should know when the video's noise, not the laser, set the bar
        print(f"noise: the residual fell below -{Z:g} sigma {noise['rate']:.1e} of the time (a camera's own MJPG "
              f"stream: ~{REFERENCE_RATE:.0e}); spot thresholds raised x{noise['factor']:.2f} "
              "(a video compressed twice, or hard, as OpenCV's MJPG writer does? "
              "dim pulses near 6 sigma may be missed)")
    return 0


COMMAND = Command(
    "detect",
    help="detect laser hits in a recorded camera video",
    description="Run the laser-hit detector over a recorded NIR camera video and write one CSV row per hit.",
    run=run,
    args=(
        Arg("video", help="video file (any format OpenCV reads)"),
        Arg("--homography", metavar="H.json", help="camera->projector homography (3x3 JSON list) or calibration file"),
        Arg("-o", "--out", required=True, metavar="HITS.csv", help="output CSV"),
        Arg("--fps", type=float, default=None, help="frame rate when the file's own is missing or wrong"),
        Arg("--k-sigma", type=float, default=None, help="candidate threshold in background sigmas (default 4.5, scaled for white noise: sensors/README.md)"),
    ),
)
register = COMMAND.register
