"""Frame -> hits in projector pixels: detector, latch, then the mapping.

Only the hit's centroid is mapped (never the frame), so detection runs at
camera resolution and the lens/perspective model costs a few microseconds
per hit.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .detection import Detections, DetectorConfig, SpotDetector
from .frames import Frame
from .latch import Hit, HitLatch, LatchConfig
from .mapping import CameraToProjector, check_homography, load_mapping


def as_mapping(homography: Any) -> CameraToProjector | None:
    """None, a 3x3 array/list, a CameraToProjector or a calibration file path."""
    if homography is None or isinstance(homography, CameraToProjector):
        return homography
    if isinstance(homography, (str, Path)):
        return load_mapping(homography)
    H = np.asarray(homography, float)
    return CameraToProjector(check_homography(H.tolist(), "homography"))


class LaserPipeline:
    """``process(frame) -> list[Hit]`` with x, y in projector px (camera px if no homography).

    ``config``: None or {"detector": {...DetectorConfig fields}, "latch": {...LatchConfig fields}}.
    The projection mask comes from ``mask`` or, when the calibration knows the
    camera and projector sizes, from the calibration itself.
    """

    def __init__(self, config: dict | None = None, homography: Any = None, latency_s: float = 0.0,
                 mask: np.ndarray | None = None, refine: bool = False):
        config = dict(config or {})
        self.mapping = as_mapping(homography)
        if mask is None and self.mapping is not None:
            mask = self.mapping.projection_mask()
        self.detector = SpotDetector(DetectorConfig.from_dict(config.get("detector")), mask=mask)
        latch_cfg = dict(config.get("latch") or {})
        latch_cfg["latency_s"] = latency_s
        if refine:
            # smoothing a pulse's frames back to its onset needs the whole pulse
            latch_cfg.setdefault("emit", "pulse_end")
        self.latch = HitLatch(LatchConfig(**latch_cfg))
        self.refine = refine
        self.last_detections: Detections | None = None

    def process(self, frame: Frame) -> list[Hit]:
        d = self.detector.process(frame)
        self.last_detections = d
        return [self._finish(h) for h in self.latch.update(d, frame)]

    def flush(self) -> list[Hit]:
        return [self._finish(h) for h in self.latch.flush()]

    def _finish(self, hit: Hit) -> Hit:
        # In place: the latch keeps completing an onset hit (n_frames, held) while its pulse lasts.
        if self.refine and len(hit.track) >= 2:
            from .tracking import refine_pulse

            hit.x, hit.y, hit.uncertainty_px, _ = refine_pulse(hit.track)
        if self.mapping is None:
            return hit
        p = self.mapping([(hit.x, hit.y), (hit.x + 1.0, hit.y), (hit.x, hit.y + 1.0)])
        # local scale: projector px per camera px, for the uncertainty
        scale = 0.5 * (np.hypot(*(p[1] - p[0])) + np.hypot(*(p[2] - p[0])))
        hit.x_cam, hit.y_cam = hit.x, hit.y
        hit.x, hit.y = float(p[0, 0]), float(p[0, 1])
        hit.uncertainty_px *= float(scale)
        return hit
