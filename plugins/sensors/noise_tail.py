"""How far the camera's noise reaches beyond a Gaussian, read from its dark side.

The detector's acceptance threshold (``k_peak``) was set on MJPG-decoded
noise as a webcam delivers it, compressed once. A video that was decoded and
compressed again (a recorder writing a camera's MJPG stream to a file) has a
heavier tail: its 3x3-filtered residual falls below -4 sigma ~10x as often
(measured 4.5e-4 against 4.0e-5), and noise blobs then clear ``k_peak`` every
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
estimate itself, which ``spread.PooledSpread`` keeps small).
"""

from __future__ import annotations

import numpy as np
from scipy.special import gammaincinv, ndtri

Z = 4.0  # level (in learned sigmas) whose exceedance rate is counted
REFERENCE_RATE = 5.0e-5  # rate below -Z on once-compressed MJPG video: measured 4.0-5.1e-5 (plain, shooting, busy room; Gaussian 3.2e-5)
MIN_SAMPLES = 400_000  # samples before the reading is used (~21 quiet frames of 640x480 on the grid)
MAX_FACTOR = 1.3  # of one reading: the meter's, or a cell's beyond it (their product reaches 1.69)
GRID = (slice(2, None, 4), slice(2, None, 4))  # every 4th pixel each way: past the 3x3 filter's reach
CELL = (15, 20)  # grid samples per map cell (60 x 80 px)
MAP_FRAMES = 60.0  # the map's memory (exponential, in frames)
CONFIDENCE = 0.1  # the map uses the rate's lower 90 % bound: a cell's few chance counts raise nothing


class DarkExceedances:
    """On the grid: where the filtered residual (grey levels) lies below -Z x the
    learned spread. Read by the meter and the map. The spread changes slowly, so
    its grid threshold is refreshed every ``REFRESH`` frames (a strided copy of
    the variance costs as much as the comparison)."""

    REFRESH = 8

    def __init__(self) -> None:
        self._thr: np.ndarray | None = None
        self._age = 0

    def __call__(self, resid: np.ndarray, var: np.ndarray) -> np.ndarray:
        if self._thr is None or self._age >= self.REFRESH or self._thr.shape != resid[GRID].shape:
            self._thr = np.ascontiguousarray(var[GRID]) * np.float32(-(Z * Z))
            self._age = 0
        self._age += 1
        r = np.ascontiguousarray(resid[GRID])
        return r * np.abs(r) < self._thr


def dark_exceedances(resid: np.ndarray, var: np.ndarray) -> np.ndarray:
    """``DarkExceedances`` of one frame, the spread read afresh."""
    return DarkExceedances()(resid, var)


class NoiseTailMeter:
    """Counts dark-side exceedances; ``factor`` is 1 until ``MIN_SAMPLES`` are in."""

    def __init__(self) -> None:
        self.samples = 0
        self.below = 0
        self.factor = 1.0

    def add(self, below: np.ndarray) -> None:
        """``below``: ``dark_exceedances`` of one frame."""
        self.samples += below.size
        self.below += int(np.count_nonzero(below))
        if self.samples >= MIN_SAMPLES:
            self.factor = factor_for(self.below / self.samples)

    @property
    def rate(self) -> float:
        return self.below / self.samples if self.samples else float("nan")


class NoiseTailMap:
    """The same reading per 60 x 80 px cell over the last ~``MAP_FRAMES`` frames.

    Where the picture changed (projected content that appeared or vanished, a
    room light switched on) the learned spread lags the picture: measured on a
    busy room, the local residual fell below -4.5 learned sigmas 3.4e-3 of the
    time inside recently changed content and 2.2e-3 in the 1.5 s after a light
    switch, against 5e-5 elsewhere (per-pixel spread, before ``spread``'s
    pooled floor); noise blobs there made most of the room's
    false hits. A cell's factor comes from its rate's lower confidence bound
    (Poisson), so a calm cell stays at 1 and a cell with a real excess rises
    within ~10 frames. Guarded frames (the light switch itself) are not counted.
    """

    def __init__(self) -> None:
        self._below: np.ndarray | None = None  # exponentially weighted counts per cell
        self._n: np.ndarray | None = None
        self._factors: np.ndarray | None = None
        self._reference = REFERENCE_RATE
        self._cell_px = (CELL[0] * GRID[0].step, CELL[1] * GRID[1].step)

    def add(self, below: np.ndarray) -> None:
        """``below``: ``dark_exceedances`` of one frame."""
        cy, cx = below.shape[0] // CELL[0], below.shape[1] // CELL[1]
        if cy == 0 or cx == 0:
            return
        # exceedances are rare: count them where they are (~5x cheaper than summing the cells)
        iy, ix = np.divmod(np.flatnonzero(below), below.shape[1])
        inside = (iy < cy * CELL[0]) & (ix < cx * CELL[1])  # (a ragged edge of the grid is left out)
        counts = np.bincount((iy[inside] // CELL[0]) * cx + ix[inside] // CELL[1], minlength=cy * cx).reshape(cy, cx)
        a = 1.0 / MAP_FRAMES
        if self._below is None or self._below.shape != counts.shape:
            self._below = np.zeros(counts.shape)
            self._n = np.zeros(counts.shape)
        self._below += a * (counts - self._below)
        self._n += a * (CELL[0] * CELL[1] - self._n)
        self._factors = None  # computed when a candidate asks (most frames have none)

    @property
    def reference(self) -> float:
        """The rate a cell's is measured against: the video's own (``NoiseTailMeter.rate``,
        at least ``REFERENCE_RATE``), so that only a local excess raises a cell's
        thresholds beyond what the whole video's tail already did."""
        return self._reference

    @reference.setter
    def reference(self, rate: float) -> None:
        rate = max(REFERENCE_RATE, float(rate))
        if rate != self._reference:
            self._reference, self._factors = rate, None

    @property
    def factors(self) -> np.ndarray | None:
        """Per cell, >= 1 (None before the first frame)."""
        if self._factors is None and self._below is not None:
            k, n = self._below * MAP_FRAMES, self._n * MAP_FRAMES  # counts and samples in the memory
            lower = np.where(k > 0, gammaincinv(np.maximum(k, 1e-9), CONFIDENCE), 0.0) / np.maximum(n, 1.0)
            self._factors = factors_for(lower, reference=self._reference)
        return self._factors

    def factor_at(self, x: float, y: float) -> float:
        f = self.factors
        if f is None:
            return 1.0
        i = min(max(int(y) // self._cell_px[0], 0), f.shape[0] - 1)
        j = min(max(int(x) // self._cell_px[1], 0), f.shape[1] - 1)
        return float(f[i, j])


def factors_for(rates: np.ndarray, reference: float = REFERENCE_RATE) -> np.ndarray:
    """Threshold factors for measured exceedance rates below -Z: the ratio of the
    Gaussian levels whose tail has the reference rate and the measured rate
    (1 at or below the reference, or for NaN; at most ``MAX_FACTOR``)."""
    rates = np.asarray(rates, float)
    hot = rates > reference
    f = np.ones_like(rates)
    if hot.any():
        f[hot] = np.minimum(MAX_FACTOR, ndtri(1.0 - reference) / ndtri(1.0 - np.minimum(rates[hot], 0.4)))
    return f


def factor_for(rate: float) -> float:
    """``factors_for`` of one rate."""
    return float(factors_for(np.array([rate]))[0])
