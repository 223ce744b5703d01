"""A synthetic NIR camera looking at the projection screen.

What it models, and why each matters to the detector downstream:

- Frame timing: exposures start every 1/fps s; a frame integrates light over
  ``exposure_s``; it reaches the host ``delay_s`` (readout + USB + driver)
  after its exposure ends, with Gaussian jitter, in order. Dropped frames are
  exposed but never delivered, so the frame counter jumps.
- Light: ambient IR (level, slow sinusoidal drift, a smooth vignette) with
  mains flicker (lamps at 100/120 Hz, integrated over the exposure, so it
  beats with the frame rate); laser spots as Gaussians whose brightness is the
  fraction of the exposure the pulse overlaps, with a wide faint halo
  (blooming) that grows the saturated disc of bright spots; spots move during
  the pulse for a recoil streak; projected patches for the self-test flash.
- Sensor: read noise plus shot noise (variance grows with the signal),
  clipping at 255 (saturation), 8-bit quantisation.

All times are seconds on the rig's clock (the session clock for the live rig).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np

from . import geometry as geom
from .shooter import Pulse


@dataclass(frozen=True)
class CameraConfig:
    fps: float = 30.0
    exposure_s: float = 0.02
    # end of exposure -> arrival at the host (mean): readout + USB + driver; with the display lag and the
    # half period waited for an exposure's end, the paper's ~0.1 s (see simrig.session's camera_delay_s)
    delay_s: float = 0.063
    jitter_s: float = 0.002  # SD of the arrival time
    drop_rate: float = 0.0  # probability that a frame is lost
    read_noise_dn: float = 2.0  # SD of the sensor noise in the dark
    shot_noise_gain: float = 0.05  # shot-noise variance per DN of signal
    ambient_dn: float = 25.0  # ambient IR level at the configured exposure
    drift_fraction: float = 0.1  # slow ambient drift amplitude (fraction of the level)
    drift_period_s: float = 40.0
    flicker_fraction: float = 0.05  # mains-lamp modulation depth of the ambient light
    mains_hz: float = 50.0  # lamps flicker at twice this
    vignette: float = 0.3  # ambient falls by this fraction towards the corners
    spot_peak_dn: float = 500.0  # spot peak when the pulse covers the whole exposure (clipped at 255)
    spot_sigma_px: float = 1.3  # Gaussian core, camera px
    bloom_fraction: float = 0.04  # halo amplitude relative to the core peak
    bloom_sigma_px: float = 4.0

    def __post_init__(self) -> None:
        if not (0 < self.exposure_s <= 1.0 / self.fps + 1e-12):
            raise ValueError(f"camera exposure_s={self.exposure_s} must be > 0 and <= the frame period {1 / self.fps:.4f} s")
        if not 0 <= self.drop_rate < 1:
            raise ValueError(f"camera drop_rate={self.drop_rate} must lie in [0, 1)")

    @property
    def period_s(self) -> float:
        return 1.0 / self.fps


@dataclass(frozen=True)
class Patch:
    """A uniformly lit rectangle of the projection (projector px), on during [t_on, t_off)."""

    x0: float
    y0: float
    x1: float
    y1: float
    t_on_s: float
    t_off_s: float
    level_dn: float = 120.0  # brightness added when it covers the whole exposure


@dataclass(frozen=True)
class FrameTiming:
    """When one frame was exposed and when (if ever) it arrives."""

    index: int  # the camera's frame counter
    t_start_s: float
    t_end_s: float
    t_arrival_s: float
    dropped: bool


def overlap(a0: float, a1: float, b0: float, b1: float) -> float:
    return max(0.0, min(a1, b1) - max(a0, b0))


class FrameClock:
    """The camera's exposure schedule with drops, delay and jitter (seeded)."""

    def __init__(self, config: CameraConfig, t0_s: float, rng: np.random.Generator):
        self.config = config
        self.t0_s = t0_s
        self._rng = rng
        self._k = 0
        self._last_arrival = -math.inf

    def next(self) -> FrameTiming:
        cfg = self.config
        k = self._k
        self._k += 1
        start = self.t0_s + k * cfg.period_s
        end = start + cfg.exposure_s
        arrival = end + cfg.delay_s + cfg.jitter_s * float(self._rng.standard_normal())
        # USB delivers in order; a frame cannot arrive before it is read out.
        arrival = max(arrival, end + 1e-4, self._last_arrival + 1e-4)
        self._last_arrival = arrival
        dropped = bool(self._rng.random() < cfg.drop_rate)
        return FrameTiming(k, start, end, arrival, dropped)


class SyntheticCamera:
    """Renders frames of what the camera sees: ambient, laser spots, patches."""

    def __init__(self, config: CameraConfig, view: geom.ViewGeometry, rng: np.random.Generator):
        self.config = config
        self.view = view
        self.H = view.projector_to_camera()
        self._rng = rng
        cw, ch = view.camera_size
        yy, xx = np.mgrid[0:ch, 0:cw].astype(np.float32)
        r2 = ((xx - cw / 2) / (cw / 2)) ** 2 + ((yy - ch / 2) / (ch / 2)) ** 2
        self._ambient_map = (1.0 - config.vignette * np.clip(r2 / 2.0, 0, 1)).astype(np.float32)
        self._drift_phase = float(rng.uniform(0, 2 * math.pi))
        self._flicker_phase = float(rng.uniform(0, 2 * math.pi))
        self._patch_masks: dict[tuple, np.ndarray] = {}
        self._scale = view.camera_px_per_projector_px()
        # Fresh Gaussian noise for every pixel of every frame costs more than the
        # rest of the rendering; a bank of noise frames read at random offsets is
        # statistically the same for the detector (no pattern repeats in practice).
        self._pad = 32
        self._noise_bank = rng.standard_normal((4, ch + self._pad, cw + self._pad), dtype=np.float32)

    # -- light sources -----------------------------------------------------
    def ambient_factor(self, t0: float, t1: float) -> float:
        """Mean ambient brightness over an exposure, relative to ``ambient_dn``."""
        cfg = self.config
        mid = 0.5 * (t0 + t1)
        drift = 1.0 + cfg.drift_fraction * math.sin(2 * math.pi * mid / cfg.drift_period_s + self._drift_phase)
        w = 2 * math.pi * 2.0 * cfg.mains_hz
        # Exact mean of 1 + m cos(w t + phi) over [t0, t1]: the beat with the exposure.
        flick = 1.0 + cfg.flicker_fraction * (
            math.sin(w * t1 + self._flicker_phase) - math.sin(w * t0 + self._flicker_phase)) / (w * (t1 - t0))
        return drift * flick

    def _add_spot(self, img: np.ndarray, cx: float, cy: float, amp: float) -> None:
        cfg = self.config
        ch, cw = img.shape
        r = int(math.ceil(4 * max(cfg.bloom_sigma_px, cfg.spot_sigma_px)))
        xi, yi = int(round(cx)), int(round(cy))
        x0, x1 = max(0, xi - r), min(cw, xi + r + 1)
        y0, y1 = max(0, yi - r), min(ch, yi + r + 1)
        if x0 >= x1 or y0 >= y1:
            return
        dx2 = (np.arange(x0, x1, dtype=np.float32) - cx) ** 2
        dy2 = (np.arange(y0, y1, dtype=np.float32) - cy) ** 2
        d2 = dy2[:, None] + dx2[None, :]
        core = np.exp(-d2 / (2 * cfg.spot_sigma_px**2))
        halo = np.exp(-d2 / (2 * cfg.bloom_sigma_px**2))
        light = amp * (core + cfg.bloom_fraction * halo)
        shot = np.sqrt(cfg.shot_noise_gain * light) * self._rng.standard_normal(light.shape, dtype=np.float32)
        img[y0:y1, x0:x1] += light + shot

    def _patch_mask(self, p: Patch) -> np.ndarray:
        key = (p.x0, p.y0, p.x1, p.y1)
        m = self._patch_masks.get(key)
        if m is None:
            import cv2

            cw, ch = self.view.camera_size
            quad = geom.apply(self.H, np.array([[p.x0, p.y0], [p.x1, p.y0], [p.x1, p.y1], [p.x0, p.y1]], float))
            m8 = np.zeros((ch, cw), np.uint8)
            cv2.fillConvexPoly(m8, np.round(quad).astype(np.int32), 1)
            m = m8.astype(np.float32)
            self._patch_masks[key] = m
        return m

    def _noise(self, rng: np.random.Generator) -> np.ndarray:
        ch, cw = self.view.camera_size[1], self.view.camera_size[0]
        while True:
            k = int(rng.integers(len(self._noise_bank)))
            dy, dx = (int(v) for v in rng.integers(0, self._pad, size=2))
            # Never the previous frame's draw (1 in 4096): two frames with the same noise and
            # light would be byte-identical, which a detector rightly takes for a duplicated frame.
            if (k, dy, dx) != getattr(self, "_last_noise", None):
                break
        self._last_noise = (k, dy, dx)
        return self._noise_bank[k, dy:dy + ch, dx:dx + cw]

    # -- frames --------------------------------------------------------------
    def projection_light(self, image: np.ndarray, level_dn: float = 120.0) -> np.ndarray:
        """The light (DN per camera pixel) a whole projector image (uint8, projector px)
        adds when it covers an exposure: white adds ``level_dn``. Pass it to ``render``
        as ``extra``.

        The projector image is low-passed to the camera's sampling first (a
        camera pixel covers several projector px), then warped by the view's
        homography.
        """
        import cv2

        cw, ch = self.view.camera_size
        src = np.asarray(image, np.float32) * np.float32(level_dn / 255.0)
        if self._scale < 0.8:
            src = cv2.GaussianBlur(src, (0, 0), 0.5 / self._scale)
        return cv2.warpPerspective(src, self.H, (cw, ch), flags=cv2.INTER_LINEAR, borderValue=0)

    def render(self, t0: float, t1: float, pulses: Iterable[Pulse] = (), patches: Sequence[Patch] = (),
               extra: np.ndarray | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
        """The uint8 image integrated over the exposure [t0, t1] (``extra``: more light, DN per pixel;
        ``rng``: draw this frame's noise from it, leaving the camera's own stream untouched)."""
        cfg = self.config
        exp = t1 - t0
        img = self._ambient_map * np.float32(cfg.ambient_dn * self.ambient_factor(t0, t1))
        if extra is not None:
            img = img + extra
        for p in patches:
            ov = overlap(t0, t1, p.t_on_s, p.t_off_s)
            if ov > 0:
                img = img + self._patch_mask(p) * np.float32(p.level_dn * ov / exp)
        for p in pulses:
            a, b = max(t0, p.t_on_s), min(t1, p.t_on_s + p.duration_s)
            if b <= a:
                continue
            amp = cfg.spot_peak_dn * (b - a) / exp
            # Recoil: the muzzle starts from rest and accelerates, so the spot
            # moves as (time fraction)^2 along the streak and dwells longest at
            # its start. Sample about two points per core sigma of travel.
            fa, fb = (a - p.t_on_s) / p.duration_s, (b - p.t_on_s) / p.duration_s
            length = math.hypot(p.dx, p.dy) * (fb * fb - fa * fa) * self._scale
            n = max(1, int(math.ceil(2 * length / cfg.spot_sigma_px)))
            f = fa + (fb - fa) * (np.arange(n) + 0.5) / n
            pts = geom.apply(self.H, np.column_stack([p.x + f * f * p.dx, p.y + f * f * p.dy]))
            for c in pts:
                self._add_spot(img, float(c[0]), float(c[1]), amp / n)
        # Read noise plus the shot noise of the ambient light everywhere (the
        # vignette changes the latter by < 15 %); spots add their own shot noise.
        sd = math.sqrt(cfg.read_noise_dn**2 + cfg.shot_noise_gain * cfg.ambient_dn * self.ambient_factor(t0, t1))
        img += np.float32(sd) * self._noise(self._rng if rng is None else rng)
        np.clip(img, 0, 255, out=img)
        return (img + 0.5).astype(np.uint8)
