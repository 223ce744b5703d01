"""Where the synthetic camera sees the projection: a projector-to-camera homography.

A real camera looks at the screen from slightly off-axis (keystone), covers
the projection with a margin, and is sometimes mounted upside down. The
homography maps projector px -> camera px; its inverse is what a perfect
calibration would give the detection pipeline.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np


@dataclass(frozen=True)
class ViewGeometry:
    projector_size: tuple[int, int] = (1280, 720)
    camera_size: tuple[int, int] = (320, 240)
    margin: float = 0.06  # fraction of the camera frame left around the projection
    keystone: float = 0.04  # the far edge appears this fraction narrower (perspective)
    upside_down: bool = False

    def projector_to_camera(self) -> np.ndarray:
        """3x3 homography, projector px -> camera px."""
        pw, ph = self.projector_size
        cw, ch = self.camera_size
        # Fit the projector's aspect ratio inside the camera frame, with a margin.
        scale = min(cw * (1 - 2 * self.margin) / pw, ch * (1 - 2 * self.margin) / ph)
        w, h = pw * scale, ph * scale
        x0, y0 = (cw - w) / 2, (ch - h) / 2
        k = self.keystone * w / 2
        # The top edge is farther away (camera below the screen): narrower.
        quad = np.array([[x0 + k, y0], [x0 + w - k, y0], [x0 + w, y0 + h], [x0, y0 + h]], np.float32)
        if self.upside_down:
            quad = np.array([[cw - 1, ch - 1]], np.float32) - quad
        src = np.array([[0, 0], [pw, 0], [pw, ph], [0, ph]], np.float32)
        return cv2.getPerspectiveTransform(src, quad).astype(float)

    def camera_to_projector(self) -> np.ndarray:
        return np.linalg.inv(self.projector_to_camera())

    def projection_mask(self) -> np.ndarray:
        """uint8 camera-sized mask, 1 where the projection is seen."""
        cw, ch = self.camera_size
        pw, ph = self.projector_size
        corners = apply(self.projector_to_camera(), np.array([[0, 0], [pw, 0], [pw, ph], [0, ph]], float))
        mask = np.zeros((ch, cw), np.uint8)
        cv2.fillConvexPoly(mask, np.round(corners).astype(np.int32), 1)
        return mask

    def camera_px_per_projector_px(self) -> float:
        """Rough linear scale (for converting spot sizes and tolerances)."""
        H = self.projector_to_camera()
        pw, ph = self.projector_size
        c = apply(H, np.array([[pw / 2, ph / 2], [pw / 2 + 1, ph / 2]], float))
        return float(np.hypot(*(c[1] - c[0])))


def apply(H: np.ndarray, pts) -> np.ndarray:
    """Apply a homography to points shaped (..., 2)."""
    pts = np.asarray(pts, dtype=float)
    flat = pts.reshape(-1, 2)
    hom = np.column_stack([flat, np.ones(len(flat))]) @ np.asarray(H, float).T
    return (hom[:, :2] / hom[:, 2:3]).reshape(pts.shape)
