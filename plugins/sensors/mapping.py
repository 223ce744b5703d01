"""Camera px -> projector px: a 3x3 homography, optionally after undoing
radial lens distortion, and the calibration file that stores it.

File format (JSON), what ``platform calibrate`` writes and protocols
reference; ``platform detect --homography`` also accepts a bare
``[[h11,h12,h13],[h21,h22,h23],[h31,h32,h33]]``::

    {"homography": [[...],[...],[...]],        # camera px -> projector px
     "distortion": {"k1": .., "k2": .., "cx": .., "cy": .., "f_norm": ..} | null,
     "camera_size": [w, h], "projector_size": [w, h],
     "residual_px": {"mean": .., "p95": .., "max": ..}, "n_corners": ..,
     "latency_s": .. | null, "created": "...", "software": "..."}
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from motorlab.cliargs import read_json_file
from motorlab.errors import BadInput


@dataclass
class Distortion:
    """Radial distortion about (cx, cy), coordinates normalised by f_norm:
    distorted = c + u (1 + k1 r^2 + k2 r^4) f_norm, with u the ideal normalised point."""

    k1: float
    k2: float
    cx: float
    cy: float
    f_norm: float

    def undistort(self, pts: np.ndarray) -> np.ndarray:
        c = np.array([self.cx, self.cy])
        d = (pts - c) / self.f_norm
        u = d.copy()
        for _ in range(30):
            r2 = (u**2).sum(axis=1, keepdims=True)
            u = d / (1 + self.k1 * r2 + self.k2 * r2 * r2)
        return c + u * self.f_norm

    def distort(self, pts: np.ndarray) -> np.ndarray:
        c = np.array([self.cx, self.cy])
        u = (pts - c) / self.f_norm
        r2 = (u**2).sum(axis=1, keepdims=True)
        return c + u * (1 + self.k1 * r2 + self.k2 * r2 * r2) * self.f_norm


@dataclass
class CameraToProjector:
    homography: np.ndarray  # 3x3, (undistorted) camera px -> projector px
    distortion: Distortion | None = None
    camera_size: tuple[int, int] | None = None
    projector_size: tuple[int, int] | None = None
    meta: dict[str, Any] = field(default_factory=dict)

    def __call__(self, pts) -> np.ndarray:
        """Map camera points (N x 2, or a single (x, y)) to projector px."""
        p = np.asarray(pts, float).reshape(-1, 2)
        if self.distortion is not None:
            p = self.distortion.undistort(p)
        return cv2.perspectiveTransform(p.reshape(-1, 1, 2), self.homography).reshape(-1, 2)

    def inverse(self, pts) -> np.ndarray:
        """Projector px -> camera px."""
        p = np.asarray(pts, float).reshape(-1, 2)
        q = cv2.perspectiveTransform(p.reshape(-1, 1, 2), np.linalg.inv(self.homography)).reshape(-1, 2)
        return q if self.distortion is None else self.distortion.distort(q)

    def projection_mask(self, camera_size=None, projector_size=None, inset_px: float = 0.0) -> np.ndarray | None:
        """uint8 camera-size mask, 255 inside the projected area (None if sizes unknown)."""
        cs = camera_size or self.camera_size
        ps = projector_size or self.projector_size
        if cs is None or ps is None:
            return None
        pw, ph = ps
        a = inset_px
        t = np.linspace(0, 1, 33)
        edge = np.concatenate([
            np.stack([a + t * (pw - 2 * a), np.full_like(t, a)], 1),
            np.stack([np.full_like(t, pw - a), a + t * (ph - 2 * a)], 1),
            np.stack([pw - a - t * (pw - 2 * a), np.full_like(t, ph - a)], 1),
            np.stack([np.full_like(t, a), ph - a - t * (ph - 2 * a)], 1),
        ])
        poly = np.rint(self.inverse(edge)).astype(np.int32)
        mask = np.zeros((cs[1], cs[0]), np.uint8)
        cv2.fillPoly(mask, [poly], 255)
        return mask

    def to_json(self) -> dict[str, Any]:
        out = dict(self.meta)
        out["homography"] = [[float(v) for v in row] for row in self.homography]
        out["distortion"] = None if self.distortion is None else self.distortion.__dict__.copy()
        out["camera_size"] = None if self.camera_size is None else list(self.camera_size)
        out["projector_size"] = None if self.projector_size is None else list(self.projector_size)
        return out

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n")


def check_homography(value: Any, where: str) -> np.ndarray:
    """A finite, non-singular 3x3 matrix, or BadInput saying what is wrong."""
    shape_msg = f"{where}: the homography must be a JSON list of 3 lists of 3 finite numbers"
    if not (isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 3 for r in value)):
        raise BadInput(f"{shape_msg}; got {json.dumps(value)[:80]}")
    for r in value:
        for v in r:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BadInput(f"{shape_msg}; {v!r} is not a finite number")
    H = np.array(value, float)
    # Scale-free singularity test: condition number of the normalised matrix.
    s = np.linalg.svd(H / np.abs(H).max(), compute_uv=False) if np.abs(H).max() > 0 else np.zeros(3)
    if s[-1] <= 1e-12 * max(s[0], 1e-300):
        raise BadInput(f"{where}: the homography is singular (determinant ~0); it cannot map camera to projector pixels")
    return H


def load_mapping(path: str | Path) -> CameraToProjector:
    """Read a calibration JSON file (or a bare 3x3 list) -> CameraToProjector; BadInput on any problem."""
    p = Path(path)
    data = read_json_file(p, "homography file", fix="expected a 3x3 list or a calibration file")
    if isinstance(data, list):
        return CameraToProjector(check_homography(data, str(p)))
    if not isinstance(data, dict) or "homography" not in data:
        raise BadInput(f"{p}: expected a JSON list of 3 lists of 3 numbers, or an object with a 'homography' field")
    H = check_homography(data["homography"], f"{p}: field 'homography'")
    dist = None
    if data.get("distortion"):
        d = data["distortion"]
        try:
            dist = Distortion(**{k: float(d[k]) for k in ("k1", "k2", "cx", "cy", "f_norm")})
        except (KeyError, TypeError, ValueError):
            raise BadInput(f"{p}: field 'distortion' needs numbers k1, k2, cx, cy, f_norm (or null)") from None
        if not all(math.isfinite(v) for v in dist.__dict__.values()) or dist.f_norm <= 0:
            raise BadInput(f"{p}: field 'distortion' must be finite with f_norm > 0")

    def size(name):
        v = data.get(name)
        if v is None:
            return None
        if not (isinstance(v, list) and len(v) == 2 and all(isinstance(x, int) and x > 0 for x in v)):
            raise BadInput(f"{p}: field '{name}' must be [width, height] in px, positive integers")
        return (v[0], v[1])

    meta = {k: v for k, v in data.items() if k not in ("homography", "distortion", "camera_size", "projector_size")}
    if meta.get("latency_s") is not None:
        lat = meta["latency_s"]
        if isinstance(lat, bool) or not isinstance(lat, (int, float)) or not (0 <= lat < 5):
            raise BadInput(f"{p}: field 'latency_s' must be a number of seconds in [0, 5) or null")
    return CameraToProjector(H, dist, size("camera_size"), size("projector_size"), meta)
