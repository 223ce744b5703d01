"""How far the camera's noise reaches beyond a Gaussian, read from its dark side.

The detector's acceptance threshold (``k_peak``) was set on MJPG-decoded
noise as a webcam delivers it, compressed once. A video that was decoded and
compressed again (a recorder writing a camera's MJPG stream to a file) has a
heavier tail: its 3x3-filtered residual falls below -4 sigma ~10x as often
(measured 3e-4 against 3e-5), and noise blobs then clear ``k_peak`` every
few dozen frames. A laser only adds light, so the residual's *negative* tail
measures the noise alone, pulses or not; the noise being symmetric, its
positive tail is the same. The meter counts, on quiet frames (no change, no
guard) and a sparse grid of pixels (decorrelated by the 3x3 filter's span),
how often the residual falls below -``Z`` of the learned spread, converts the
rate to the Gaussian level with that tail probability, and reports how much
further than the reference noise the tail reaches: the factor by which the
acceptance thresholds rise (1 for noise like the reference, at most
``MAX_FACTOR``). The reference rate is what the same reading gives on
once-compressed MJPG video (it includes the scatter of the per-pixel spread
estimate itself, which the thresholds were tuned with).
"""

from __future__ import annotations

import numpy as np
from scipy.special import ndtri

Z = 4.5  # level (in learned sigmas) whose exceedance rate is counted
REFERENCE_RATE = 5.0e-5  # rate below -Z on once-compressed MJPG video: measured 3.9-4.6e-5 (plain, shooting, busy room)
MIN_SAMPLES = 400_000  # samples before the reading is used (~21 quiet frames of 640x480 on the grid)
MAX_FACTOR = 1.3
GRID = (slice(2, None, 4), slice(2, None, 4))  # every 4th pixel each way: past the 3x3 filter's reach


class NoiseTailMeter:
    """Counts dark-side exceedances; ``factor`` is 1 until ``MIN_SAMPLES`` are in."""

    def __init__(self) -> None:
        self.samples = 0
        self.below = 0
        self.factor = 1.0

    def add(self, resid: np.ndarray, var: np.ndarray) -> None:
        """``resid``: the frame's filtered residual (grey levels); ``var``: its learned variance."""
        r, v = resid[GRID], var[GRID]
        self.samples += r.size
        self.below += int(np.count_nonzero(r * np.abs(r) < -(Z * Z) * v))
        if self.samples >= MIN_SAMPLES:
            self.factor = factor_for(self.below / self.samples)

    @property
    def rate(self) -> float:
        return self.below / self.samples if self.samples else float("nan")


def factor_for(rate: float) -> float:
    """Threshold factor for a measured exceedance rate below -Z: the ratio of the
    Gaussian levels whose tail has the reference rate and the measured rate."""
    if not rate > REFERENCE_RATE:
        return 1.0
    return float(min(MAX_FACTOR, ndtri(1.0 - REFERENCE_RATE) / ndtri(1.0 - min(rate, 0.4))))
