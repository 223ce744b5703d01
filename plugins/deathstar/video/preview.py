"""The --preview image: what the tracker segmented in one frame, and the fitted geometry.

Left: the frame with the segmented paint tinted (star yellow, arm blue,
anchors magenta), the hub centre, the arm direction, the anchors, the
fitted pivot and the circle the star centre moves on. Right: the raw masks
(star = red channel, arm = green, anchor = blue), so a wrong HSV range is
obvious at a glance.
"""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np

from motorlab.errors import BadInput

from .geometry import Geometry
from .media import iter_frames
from .tracker import TrackSettings, measure_frame


def frame_at(path: Path, tau: float) -> np.ndarray:
    last = None
    for t, bgr in iter_frames(path):
        last = bgr
        if t >= tau:
            break
    if last is None:
        raise BadInput(f"{path}: no frames to preview")
    return last


def write_preview(video: Path, out_png: Path, settings: TrackSettings, tau: float, geom: Geometry | None = None) -> Path:
    bgr = frame_at(video, tau)
    blobs, masks = measure_frame(bgr, settings, want_plates=True)
    x0, y0 = (settings.roi[0], settings.roi[1]) if settings.roi else (0, 0)
    h, w = masks["star"].shape
    full = {k: np.zeros(bgr.shape[:2], np.uint8) for k in masks}
    for k, m in masks.items():
        full[k][y0 : y0 + h, x0 : x0 + w] = m
    left = bgr.astype(np.float32)
    for key, colour in (("star", (0, 220, 255)), ("arm", (255, 80, 0)), ("anchor", (255, 0, 255))):
        sel = full[key] > 0
        left[sel] = 0.5 * left[sel] + 0.5 * np.array(colour, np.float32)
    left = left.astype(np.uint8)
    scale = max(1, int(math.ceil(640 / bgr.shape[1])))
    left = cv2.resize(left, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)

    def pt(u, v):
        return int(round(u * scale)), int(round(v * scale))

    if settings.roi:
        cv2.rectangle(left, pt(x0, y0), pt(x0 + w, y0 + h), (255, 255, 255), 1)
    if math.isfinite(blobs.star[0]):
        cv2.drawMarker(left, pt(*blobs.star[:2]), (0, 0, 255), cv2.MARKER_CROSS, 14, 2)
        if math.isfinite(blobs.arm[0]):
            cv2.line(left, pt(*blobs.star[:2]), pt(*blobs.arm[:2]), (0, 0, 255), 2)
    for u, v, _ in blobs.anchors:
        cv2.drawMarker(left, pt(u, v), (255, 255, 255), cv2.MARKER_SQUARE, 12, 2)
    if geom is not None:
        cv2.drawMarker(left, pt(geom.pivot_u, geom.pivot_v), (0, 255, 0), cv2.MARKER_TILTED_CROSS, 14, 2)
        cv2.circle(left, pt(geom.pivot_u, geom.pivot_v), int(round(geom.L2_px * scale)), (0, 255, 0), 1)
    right = cv2.merge([full["anchor"], full["arm"], full["star"]])
    right = cv2.resize(right, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
    img = np.hstack([left, right])
    cv2.putText(img, f"t_video={tau:.3f}s  star=yellow arm=blue anchor=magenta  pivot=green", (8, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1)
    out_png = Path(out_png)
    if not cv2.imwrite(str(out_png), img):
        raise BadInput(f"--preview {out_png}: could not write the image (the folder must exist and the name end in .png or .jpg)")
    return out_png
