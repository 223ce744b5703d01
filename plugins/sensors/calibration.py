"""Camera-to-projector calibration from a projected ChArUco board.

The projector shows ``board_image``; the camera photographs it; every
ChArUco corner the detector finds (OpenCV 5 ``cv2.aruco.CharucoDetector``)
pairs a camera point with its known projector point. From those pairs we
fit a homography (RANSAC, then refined), optionally together with radial
lens distortion, and refuse the result, saying why, when

* too few corners were found (board not visible, out of focus, exposure),
* the corners cover too little of the projection (the fit would be
  extrapolated over the rest),
* too many corners disagree with the fit (a misdetected corner, a warped
  screen), or
* the residual exceeds the limits (mean, 95th percentile, projector px).

The ChArUco ids make the pairing independent of the camera's orientation,
so a camera mounted upside down calibrates like any other.
Coordinates are pixel-centre based: pixel (0, 0) covers [-0.5, 0.5]^2.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.optimize import least_squares

from motorlab.errors import BadInput

from .mapping import CameraToProjector, Distortion


class CalibrationRefused(BadInput):
    """The calibration was computed but is not good enough to use; the message says why."""


@dataclass(frozen=True)
class BoardLayout:
    """A ChArUco board filling the projector with a white margin."""

    projector_size: tuple[int, int] = (1280, 720)
    squares: tuple[int, int] = (11, 6)
    marker_ratio: float = 0.7
    dictionary: int = cv2.aruco.DICT_5X5_250

    @property
    def square_px(self) -> int:
        pw, ph = self.projector_size
        nx, ny = self.squares
        # ~5 % margin each side keeps the outer markers inside the projection
        return int(min(pw * 0.9 / nx, ph * 0.9 / ny))

    @property
    def offset(self) -> tuple[int, int]:
        pw, ph = self.projector_size
        s = self.square_px
        return ((pw - s * self.squares[0]) // 2, (ph - s * self.squares[1]) // 2)

    def board(self) -> cv2.aruco.CharucoBoard:
        d = cv2.aruco.getPredefinedDictionary(self.dictionary)
        return cv2.aruco.CharucoBoard(self.squares, 1.0, self.marker_ratio, d)

    def image(self) -> np.ndarray:
        """The projector image (uint8, white margin) to show during calibration."""
        s = self.square_px
        nx, ny = self.squares
        img = self.board().generateImage((s * nx, s * ny), marginSize=0, borderBits=1)
        pw, ph = self.projector_size
        canvas = np.full((ph, pw), 255, np.uint8)
        ox, oy = self.offset
        canvas[oy: oy + s * ny, ox: ox + s * nx] = img
        return canvas

    def corner_projector_px(self, ids=None) -> np.ndarray:
        """Projector px of the inner chessboard corners (all, or by ChArUco id)."""
        c = self.board().getChessboardCorners()[:, :2]
        if ids is not None:
            c = c[np.asarray(ids).ravel()]
        return c * self.square_px + np.array(self.offset, float) - 0.5


@dataclass
class CalibrationLimits:
    min_corners: int = 20
    min_coverage: float = 0.6  # hull of found corners / hull of all corners (projector px)
    min_inlier_fraction: float = 0.85
    ransac_px: float = 4.0  # projector px
    max_mean_px: float = 1.0
    max_p95_px: float = 2.0


@dataclass
class CalibrationResult:
    mapping: CameraToProjector
    residuals_px: np.ndarray = field(repr=False)
    n_corners: int = 0
    coverage: float = 0.0
    inlier_fraction: float = 1.0
    upside_down: bool = False

    @property
    def mean_px(self) -> float:
        return float(np.mean(self.residuals_px))

    @property
    def p95_px(self) -> float:
        return float(np.percentile(self.residuals_px, 95))


def detect_corners(image: np.ndarray, layout: BoardLayout) -> tuple[np.ndarray, np.ndarray]:
    """ChArUco corners in a camera image -> (camera px N x 2, ids N)."""
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    det = cv2.aruco.CharucoDetector(layout.board())
    cc, ids, _, _ = det.detectBoard(image)
    if cc is None or ids is None or len(ids) == 0:
        return np.zeros((0, 2)), np.zeros(0, int)
    return cc.reshape(-1, 2).astype(float), ids.ravel().astype(int)


def _hull_area(pts) -> float:
    if len(pts) < 3:
        return 0.0
    return float(cv2.contourArea(cv2.convexHull(np.asarray(pts, np.float32))))


def _apply(H, dist: Distortion | None, pts):
    p = pts if dist is None else dist.undistort(pts)
    return cv2.perspectiveTransform(p.reshape(-1, 1, 2), H).reshape(-1, 2)


def _fit_with_distortion(cam, proj, H0, camera_size):
    """Jointly refine the homography and radial k1, k2 (about the image centre)."""
    w, h = camera_size
    c = (w / 2 - 0.5, h / 2 - 0.5)
    f = float(max(w, h))

    def unpack(p):
        H = np.append(p[:8], 1.0).reshape(3, 3)
        return H, Distortion(float(p[8]), float(p[9]), c[0], c[1], f)

    def resid(p):
        H, d = unpack(p)
        # distortion applied forward: undistorting camera points then H
        return (_apply(H, d, cam) - proj).ravel()

    p0 = np.concatenate([(H0 / H0[2, 2]).ravel()[:8], [0.0, 0.0]])
    sol = least_squares(resid, p0, method="lm", x_scale="jac")
    return unpack(sol.x)


def calibrate_from_image(image: np.ndarray, layout: BoardLayout | None = None, *, distortion: bool = False,
                         limits: CalibrationLimits | None = None, source: str = "image") -> CalibrationResult:
    """Fit and check camera -> projector from one camera image of the projected board.

    Raises ``CalibrationRefused`` (a BadInput) with the reason when the
    result is not good enough.
    """
    layout = layout or BoardLayout()
    limits = limits or CalibrationLimits()
    cam, ids = detect_corners(image, layout)
    n_total = len(layout.corner_projector_px())
    if len(ids) < limits.min_corners:
        raise CalibrationRefused(
            f"{source}: only {len(ids)} of {n_total} ChArUco corners found (need >= {limits.min_corners}); "
            "check that the board is projected, in focus and within the camera view, and that the exposure "
            "shows its black and white squares"
        )
    proj = layout.corner_projector_px(ids)
    coverage = _hull_area(proj) / _hull_area(layout.corner_projector_px())
    if coverage < limits.min_coverage:
        raise CalibrationRefused(
            f"{source}: the {len(ids)} corners found cover only {coverage * 100:.0f}% of the board "
            f"(need >= {limits.min_coverage * 100:.0f}%); the mapping would be extrapolated over the rest. "
            "Make the whole projection visible to the camera"
        )
    H, inl = cv2.findHomography(cam, proj, cv2.RANSAC, limits.ransac_px)
    if H is None:
        raise CalibrationRefused(f"{source}: no homography fits the {len(ids)} corners found")
    inl = inl.ravel().astype(bool)
    frac = float(inl.mean())
    if frac < limits.min_inlier_fraction:
        raise CalibrationRefused(
            f"{source}: only {frac * 100:.0f}% of the corners agree with one homography "
            f"(need >= {limits.min_inlier_fraction * 100:.0f}%); the screen may be curved or the lens strongly "
            "distorted (try --distortion), or corners were misdetected"
        )
    cam_i, proj_i = cam[inl], proj[inl]
    h, w = image.shape[:2]
    dist = None
    if distortion:
        H, dist = _fit_with_distortion(cam_i, proj_i, H, (w, h))
    else:
        H, _ = cv2.findHomography(cam_i, proj_i, 0)  # least squares on the inliers
    res = np.hypot(*(_apply(H, dist, cam_i) - proj_i).T)
    # Upside down: the camera's x axis runs against the projector's.
    J = H[:2, :2] - np.outer(H[:2, 2], H[2, :2])  # sign pattern of the local Jacobian at the origin
    upside_down = bool(np.trace(J) < 0)
    mapping = CameraToProjector(H / H[2, 2], dist, (w, h), tuple(layout.projector_size))
    result = CalibrationResult(mapping, res, int(inl.sum()), coverage, frac, upside_down)
    if result.mean_px > limits.max_mean_px or result.p95_px > limits.max_p95_px:
        raise CalibrationRefused(
            f"{source}: residual {result.mean_px:.2f} px mean, {result.p95_px:.2f} px p95 "
            f"(limits {limits.max_mean_px:g} and {limits.max_p95_px:g} projector px)"
            + ("" if distortion else "; if the lens is wide-angle, try fitting lens distortion (--distortion)")
        )
    mapping.meta.update(
        {
            "kind": "motorlab.camera_to_projector",
            "residual_px": {"mean": result.mean_px, "p95": result.p95_px, "max": float(res.max())},
            "n_corners": result.n_corners,
            "coverage": coverage,
            "inlier_fraction": frac,
            "camera_upside_down": upside_down,
            "board": {"squares": list(layout.squares), "square_px": layout.square_px, "offset": list(layout.offset)},
            "source": source,
            "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
            "latency_s": None,
        }
    )
    return result
