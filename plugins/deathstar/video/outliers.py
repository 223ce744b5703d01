"""Automatic rejection of gross tracking errors: flagged samples become gaps (NaN).

Two independent tests, each counted separately so a user can see why data
went missing:

* blob gate: a blob whose area jumps away from its running median (smoke
  hiding part of the star, a hull merging with it, dust) gives a biased
  centroid even when the angle looks plausible;
* angle gate: a Hampel-style test against a robust local quadratic fitted
  to the neighbours (excluding the sample itself). A quadratic, not a
  median, because at 24 fps the star turns fast enough that a running
  median lags a smooth but curved track.

Nothing is interpolated: a rejected sample stays empty.
"""

from __future__ import annotations

import warnings

import numpy as np

MAD_TO_SIGMA = 1.4826


def running_median(x: np.ndarray, window: int) -> np.ndarray:
    """Median over a centred window, ignoring NaN (returns NaN where the window is empty)."""
    x = np.asarray(x, dtype=float)
    half = window // 2
    padded = np.pad(x, half, mode="constant", constant_values=np.nan)
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half + 1)
    with warnings.catch_warnings():  # all-NaN windows are expected at long gaps
        warnings.simplefilter("ignore", RuntimeWarning)
        return np.nanmedian(windows, axis=1)


def area_gate(area: np.ndarray, window: int, tolerance: float) -> np.ndarray:
    """True where a blob's area is within +-tolerance (fraction) of its running median."""
    ref = running_median(area, window)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.abs(area / ref - 1.0)
    return np.isfinite(rel) & (rel <= tolerance)


def local_quadratic_residuals(t: np.ndarray, x: np.ndarray, half: int, tolerance: float) -> np.ndarray:
    """x[k] minus a quadratic fitted to its neighbours within +-half samples (itself left out).

    A bad neighbour would bend the fit towards itself, so the neighbour that
    fits worst (by deleted residual) is dropped while it misses by more than ``tolerance``
    (up to three times, keeping at least four): a run of two or three bad
    samples cannot vouch for each other.
    """
    n = x.size
    res = np.full(n, np.nan)
    ok = np.isfinite(x)
    # Frames are (nearly) evenly spaced, so a fit depends only on which neighbours it uses:
    # cache its pseudo-inverse and leverages by their offsets.
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    cache: dict[tuple[int, ...], tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def design(offsets: np.ndarray):
        key = tuple(offsets.tolist())
        if key not in cache:
            tt = offsets * dt
            A = np.column_stack([np.ones_like(tt), tt, tt * tt])
            pinv = np.linalg.pinv(A)
            cache[key] = (A, pinv, np.clip(np.einsum("ij,ji->i", A, pinv), 0.0, 0.999))
        return cache[key]

    for k in range(n):
        if not ok[k]:
            continue
        # Widen the window (up to twice) beside gaps, where the neighbours are few.
        for reach in (half, 2 * half):
            lo, hi = max(0, k - reach), min(n, k + reach + 1)
            idx = np.arange(lo, hi)
            idx = idx[(idx != k) & ok[lo:hi]]
            if idx.size >= 4:
                break
        if idx.size < 4:
            continue
        offsets = idx - k
        xx = x[idx]
        for _ in range(4):
            A, pinv, lev = design(offsets)
            coef = pinv @ xx
            # Deleted residuals r_i / (1 - h_ii): how far each neighbour is from the fit made
            # without it. Plain residuals hide a bad sample at the window's edge (high leverage).
            r = np.abs(xx - A @ coef) / (1.0 - lev)
            worst = int(np.argmax(r))
            if r[worst] <= tolerance or offsets.size <= 4:
                break
            offsets, xx = np.delete(offsets, worst), np.delete(xx, worst)
        res[k] = x[k] - coef[0]
    return res


def angle_gate(t: np.ndarray, x: np.ndarray, half: int, n_sigma: float, floor: float) -> tuple[np.ndarray, float]:
    """True where the sample agrees with its neighbours. Returns (keep, threshold in rad).

    The threshold is n_sigma robust standard deviations of all residuals of
    the track, but never below ``floor`` (rad): on clean data the noise is
    tiny and a bare n-sigma rule would reject perfectly good samples.
    """
    res = local_quadratic_residuals(t, x, half, floor)
    finite = np.isfinite(res)
    sigma = MAD_TO_SIGMA * np.median(np.abs(res[finite])) if finite.any() else 0.0
    thr = max(n_sigma * sigma, floor)
    # A sample with too few neighbours to be judged (an island between gaps) is not kept:
    # islands are where partial occlusions begin and end.
    keep = finite & (np.abs(res) <= thr)
    return keep, float(thr)


def frames(seconds: float, fps: float, minimum: int) -> int:
    return max(minimum, int(round(seconds * fps)))

