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


def pooled_floor(var: np.ndarray, rows: slice) -> np.ndarray:
    """max(var, POOL x POOL mean of var) over the rows ``rows`` (a slice with a
    step, or all rows): only those rows' neighbourhoods are read, so refreshing
    a quarter of the rows costs a quarter of the frame."""
    if rows == slice(None):
        return cv2.max(var, cv2.blur(var, (POOL, POOL), borderType=cv2.BORDER_REPLICATE))
    H = var.shape[0]
    idx = np.arange(H)[rows]
    h = POOL // 2
    acc = var[idx].copy()
    for d in range(1, h + 1):
        acc += var[np.minimum(idx + d, H - 1)]
        acc += var[np.maximum(idx - d, 0)]
    pooled = cv2.blur(acc, (POOL, 1), borderType=cv2.BORDER_REPLICATE)
    return cv2.max(var[rows], cv2.multiply(pooled, 1.0 / POOL))
