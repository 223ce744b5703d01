"""The spread the detector's thresholds use: a pixel's own running estimate,
never below the mean of its 5 x 5 neighbourhood's.

A running variance (learning rate 0.05 on every 4th frame) averages ~40
samples, so a pixel's learned spread scatters by ~11 % around the truth and
a few percent of pixels sit 20-25 % low. A spot's score is the *largest*
excess / spread over its pixels, so it picks those pixels: on MJPG noise of
a plain room, single-frame noise blobs then reached 5.5-7.4 sigmas (6 in
1,300 frames, where Gaussian noise gives ~1e-9 per trial above 6). Sensor
noise changes smoothly across the picture, so the neighbourhood's mean
estimates the same spread from 25x the samples; the pixel's own stays where
it is higher (a flickering patch, a textured edge).
"""

from __future__ import annotations

import cv2
import numpy as np

POOL = 5  # neighbourhood (px) whose mean variance is the floor of a pixel's


class PooledSpread:
    """The neighbourhood means of the variance, refreshed one horizontal band per
    frame (the variance changes slowly: a band lags it by at most ``bands``
    frames), so a frame costs a ``bands``-th of the whole blur."""

    def __init__(self, bands: int = 4):
        self.bands = bands
        self.pooled: np.ndarray | None = None
        self._next = 0

    def refresh(self, var: np.ndarray, everything: bool = False) -> None:
        if everything or self.pooled is None or self.pooled.shape != var.shape:
            self.pooled = _pool(var)
            return
        H = var.shape[0]
        b = self._next
        self._next = (b + 1) % self.bands
        y0, y1 = b * H // self.bands, (b + 1) * H // self.bands
        h = POOL // 2
        a0, a1 = max(0, y0 - h), min(H, y1 + h)
        # the band and its margin: inside the band the same as the whole-frame blur
        # (its margin is cut only at the image's top or bottom, replicated there alike)
        band = _pool(var[a0:a1])
        self.pooled[y0:y1] = band[y0 - a0: y1 - a0]

    def floor(self, var: np.ndarray, rows: slice) -> np.ndarray:
        """max(var, the neighbourhood's mean) over ``rows``."""
        return cv2.max(var[rows], self.pooled[rows])


def pooled_floor(var: np.ndarray) -> np.ndarray:
    """max(var, POOL x POOL mean of var) over the whole frame."""
    return cv2.max(var, _pool(var))


def _pool(var: np.ndarray) -> np.ndarray:
    """POOL x POOL means, the image's edge replicated."""
    return cv2.blur(var, (POOL, POOL), borderType=cv2.BORDER_REPLICATE)


def noise_ratio(raw: np.ndarray, filt: np.ndarray) -> float:
    """Raw pixel sigma / 3x3-filtered sigma over a frame stack (3 for white noise,
    ~2 for MJPG-decoded noise, which is spatially correlated)."""
    r = np.median(raw.std(axis=0))
    f = np.median(filt.std(axis=0))
    return float(np.clip(r / f, 1.0, 3.0)) if f > 0 else 3.0
