"""Synthetic camera images with known ground truth, for tests and benchmarks.

Two things are rendered here:

* NIR laser frames: a smooth ambient-IR background, Gaussian sensor noise,
  laser spots (a Gaussian point-spread function integrated over each pixel,
  with saturation and blooming), recoil streaks, a moving person-sized
  blob and lamp flicker. ``SpotScene`` composes them frame by frame.
* The projected ChArUco board seen through a simulated camera
  (``SimulatedCamera``): a perspective map, radial lens distortion, blur,
  noise, optionally upside down. Its ``camera_to_projector`` is the truth a
  fitted calibration is scored against.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy.special import erf

_SQRT2 = np.sqrt(2.0)


# ---------------------------------------------------------------------------
# Laser frames
# ---------------------------------------------------------------------------


def ambient_background(shape=(480, 640), level=40.0, gradient=25.0, seed=0) -> np.ndarray:
    """A smooth float background: a level, a diagonal gradient and soft bright patches."""
    rng = np.random.default_rng(seed)
    h, w = shape
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    bg = level + gradient * (xx / w + 0.5 * yy / h)
    for _ in range(3):
        cx, cy, r, a = rng.uniform(0, w), rng.uniform(0, h), rng.uniform(40, 120), rng.uniform(5, 20)
        bg += a * np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * r * r))
    return bg.astype(np.float32)


def add_gaussian_spot(img: np.ndarray, x: float, y: float, amplitude: float, sigma: float = 1.3) -> None:
    """Add a pixel-integrated Gaussian spot (peak ``amplitude`` of the continuous PSF), in place."""
    h, w = img.shape
    r = int(np.ceil(4 * sigma)) + 1
    x0, x1 = max(0, int(x) - r), min(w, int(x) + r + 2)
    y0, y1 = max(0, int(y) - r), min(h, int(y) + r + 2)
    if x0 >= x1 or y0 >= y1:
        return
    # pixel i covers [i - 0.5, i + 0.5]; integrate the Gaussian over it
    ex = np.arange(x0, x1 + 1) - 0.5
    ey = np.arange(y0, y1 + 1) - 0.5
    ix = np.diff(erf((ex - x) / (_SQRT2 * sigma))) / 2
    iy = np.diff(erf((ey - y) / (_SQRT2 * sigma))) / 2
    norm = 2 * np.pi * sigma * sigma  # integral of a unit-peak Gaussian
    img[y0:y1, x0:x1] += amplitude * norm * np.outer(iy, ix)


def add_streak(img, start, end, amplitude, sigma=1.3, end_brightness=0.5, step=0.25) -> None:
    """A recoil streak from ``start`` to ``end``: the beam dwells longest at the
    start, so brightness falls linearly to ``end_brightness`` x at the end."""
    (x0, y0), (x1, y1) = start, end
    L = float(np.hypot(x1 - x0, y1 - y0))
    n = max(2, int(L / step) + 1)
    for k, u in enumerate(np.linspace(0.0, 1.0, n)):
        a = amplitude * (1 - (1 - end_brightness) * u) * (step / (np.sqrt(2 * np.pi) * sigma))
        add_gaussian_spot(img, x0 + u * (x1 - x0), y0 + u * (y1 - y0), a, sigma)


def add_blob(img, cx, cy, width=120.0, height=300.0, delta=30.0, soft=8.0) -> None:
    """A person-sized soft-edged ellipse, brighter (``delta`` > 0) or darker."""
    h, w = img.shape
    m = 6 * soft  # the logistic edge is negligible beyond this
    x0, x1 = max(0, int(cx - width / 2 - m)), min(w, int(cx + width / 2 + m) + 1)
    y0, y1 = max(0, int(cy - height / 2 - m)), min(h, int(cy + height / 2 + m) + 1)
    if x0 >= x1 or y0 >= y1:
        return
    yy, xx = np.ogrid[y0:y1, x0:x1]
    r = np.sqrt(((xx - cx) / (width / 2)) ** 2 + ((yy - cy) / (height / 2)) ** 2)
    img[y0:y1, x0:x1] += (delta / (1 + np.exp((r - 1) * (width / 2) / soft))).astype(np.float32)


def finish(img: np.ndarray, noise_sd: float, rng: np.random.Generator | None = None, bloom: bool = True) -> np.ndarray:
    """Add sensor noise, bloom saturated charge into neighbours, clip and quantise to uint8.

    With ``rng=None`` the noise comes from OpenCV's (global, seedable with
    ``cv2.setRNGSeed``) generator, 3x faster than numpy's for long runs.
    """
    if rng is None:
        noise = np.empty(img.shape, np.float32)
        cv2.randn(noise, 0.0, float(noise_sd))
        out = img + noise
    else:
        out = img + rng.normal(0.0, noise_sd, img.shape).astype(np.float32)
    if bloom and out.max() > 255:
        over = np.clip(out - 255, 0, None)
        out += cv2.GaussianBlur(over, (0, 0), 2.0) * 0.5
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


@dataclass
class SpotScene:
    """Frame-by-frame composition of ambient light, flicker, a blob and spots."""

    shape: tuple[int, int] = (480, 640)
    noise_sd: float = 2.0
    level: float = 40.0
    seed: int = 0
    flicker_amplitude: float = 0.0  # relative amplitude of lamp flicker
    flicker_hz: float = 7.0  # apparent (aliased) flicker frequency at the frame rate
    fps: float = 30.0
    ambient_drift: float = 0.0  # relative change of the ambient level over ``drift_period_s``
    drift_period_s: float = 20.0
    blob_speed_px_s: float = 0.0  # a person walking across the view; 0 = no blob
    blob_delta: float = 35.0
    fast_noise: bool = True  # OpenCV's generator (seeded here) instead of numpy's
    rng: np.random.Generator = field(init=False)

    def __post_init__(self):
        self.rng = np.random.default_rng(self.seed)
        if self.fast_noise:
            cv2.setRNGSeed(int(self.seed))
        self.base = ambient_background(self.shape, self.level, seed=self.seed)

    def background(self, i: int) -> np.ndarray:
        t = i / self.fps
        g = 1.0 + self.flicker_amplitude * np.sin(2 * np.pi * self.flicker_hz * t)
        g *= 1.0 + self.ambient_drift * np.sin(2 * np.pi * t / self.drift_period_s)
        img = self.base * np.float32(g)
        if self.blob_speed_px_s:
            w = self.shape[1]
            span = w + 400
            cx = (t * self.blob_speed_px_s) % span - 200
            add_blob(img, cx, self.shape[0] * 0.55, delta=self.blob_delta)
        return img

    def frame(self, i: int, spots=(), streaks=()) -> np.ndarray:
        """spots: (x, y, amplitude[, sigma]); streaks: (start, end, amplitude[, sigma])."""
        img = self.background(i)
        for s in spots:
            add_gaussian_spot(img, *s)
        for s in streaks:
            add_streak(img, *s)
        return finish(img, self.noise_sd, None if self.fast_noise else self.rng)


# ---------------------------------------------------------------------------
# Projected ChArUco board through a simulated camera
# ---------------------------------------------------------------------------


@dataclass
class SimulatedCamera:
    """A camera looking at the projection: projector px -> camera px.

    ``H`` maps projector px to ideal (undistorted) camera px; radial distortion
    ``k1, k2`` acts on camera coordinates normalised by ``f_norm`` about the
    image centre. ``upside_down`` rotates the camera 180 degrees.
    """

    camera_size: tuple[int, int] = (640, 480)  # w, h
    projector_size: tuple[int, int] = (1280, 720)
    H: np.ndarray = None  # 3x3, projector -> ideal camera
    k1: float = 0.0
    k2: float = 0.0
    f_norm: float = 500.0
    blur_sigma: float = 0.8
    noise_sd: float = 2.0
    contrast: float = 0.6  # projected white vs black as seen in NIR
    black: float = 30.0
    upside_down: bool = False

    def __post_init__(self):
        if self.H is None:
            self.H = default_view_homography(self.projector_size, self.camera_size)
        self.H = np.asarray(self.H, float)
        if self.upside_down:
            w, h = self.camera_size
            R = np.array([[-1, 0, w - 1], [0, -1, h - 1], [0, 0, 1.0]])
            self.H = R @ self.H

    # distortion acts about the image centre in units of f_norm
    def _distort(self, pts):
        c = np.array(self.camera_size, float) / 2 - 0.5
        u = (pts - c) / self.f_norm
        r2 = (u**2).sum(axis=1, keepdims=True)
        return c + u * (1 + self.k1 * r2 + self.k2 * r2 * r2) * self.f_norm

    def _undistort(self, pts):
        c = np.array(self.camera_size, float) / 2 - 0.5
        d = (pts - c) / self.f_norm
        u = d.copy()
        for _ in range(30):  # fixed point: u = d / (1 + k1 r^2 + k2 r^4)
            r2 = (u**2).sum(axis=1, keepdims=True)
            u = d / (1 + self.k1 * r2 + self.k2 * r2 * r2)
        return c + u * self.f_norm

    def projector_to_camera(self, pts) -> np.ndarray:
        pts = np.asarray(pts, float).reshape(-1, 2)
        ideal = cv2.perspectiveTransform(pts.reshape(-1, 1, 2), self.H).reshape(-1, 2)
        return self._distort(ideal)

    def camera_to_projector(self, pts) -> np.ndarray:
        pts = np.asarray(pts, float).reshape(-1, 2)
        ideal = self._undistort(pts)
        return cv2.perspectiveTransform(ideal.reshape(-1, 1, 2), np.linalg.inv(self.H)).reshape(-1, 2)

    def view(self, projector_image: np.ndarray, seed: int = 0) -> np.ndarray:
        """Render what the camera sees of a projector image (uint8 grey)."""
        w, h = self.camera_size
        ys, xs = np.mgrid[0:h, 0:w]
        cam = np.stack([xs.ravel(), ys.ravel()], axis=1).astype(float)
        pp = self.camera_to_projector(cam).reshape(h, w, 2).astype(np.float32)
        src = projector_image.astype(np.float32) / 255.0
        # area-average the projector image first: the camera pixel covers several projector px
        scale = max(1.0, projector_image.shape[1] / w)
        if scale > 1.2:
            src = cv2.GaussianBlur(src, (0, 0), 0.5 * scale)
        seen = cv2.remap(src, pp[..., 0], pp[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        img = self.black + self.contrast * 200.0 * seen
        if self.blur_sigma > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.blur_sigma)
        rng = np.random.default_rng(seed)
        img = img + rng.normal(0, self.noise_sd, img.shape)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def default_view_homography(projector_size=(1280, 720), camera_size=(640, 480), tilt=0.08) -> np.ndarray:
    """A plausible oblique view: the projection fills ~80 % of the camera, keystoned."""
    pw, ph = projector_size
    cw, ch = camera_size
    src = np.array([[0, 0], [pw, 0], [pw, ph], [0, ph]], np.float32)
    dst = np.array(
        [
            [cw * (0.10 + tilt), ch * 0.14],
            [cw * (0.92 - tilt / 2), ch * 0.10],
            [cw * 0.95, ch * 0.88],
            [cw * 0.06, ch * 0.92],
        ],
        np.float32,
    )
    return cv2.getPerspectiveTransform(src, dst)
