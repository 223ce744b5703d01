"""Model-free noise level and gross-outlier flags of measured angles.

Both come from the data alone (a local cubic fit over a short window), not
from any model's residuals: so every candidate model is scored on the same
samples, and a model cannot improve its score by calling the samples it
fails on "outliers". A sample is an outlier when it is more than
``OUTLIER_K`` robust sigmas (MAD) from the local fit of its neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

OUTLIER_K = 5.0
MAD_TO_SIGMA = 1.4826
WINDOW_S = 0.15  # local-fit window: short against the swing periods (>= ~1 s), long enough to average noise
MIN_HALF_WINDOW = 6  # neighbours each side at low frame rates, so a cubic still has spare samples around a spike


@dataclass
class NoiseEstimate:
    sigma: float  # rad, robust per-sample noise (pooled over trials and angles)
    sigma_by_output: list[float]  # rad, RMS noise per output (pooled over trials, usable samples)
    masks: list[np.ndarray]  # per trial (M, 2) True = usable sample (finite, not an outlier)
    outlier_fraction: float  # of the finite samples
    gap_fraction: float  # NaN samples over all samples


def _local_residuals(t: np.ndarray, y: np.ndarray, usable: np.ndarray, half: int) -> np.ndarray:
    """Standardised residual of each sample from a cubic fitted to its usable neighbours (itself
    excluded): (y - fit) / sqrt(1 + var(fit)/sigma^2), exact for however many neighbours are left; NaN if < 6."""
    n = t.size
    # Windows of 2*half+1 samples, shifted inward at the ends of the record so an end sample is
    # judged by a full set of neighbours (a short one-sided window extrapolates too loosely to
    # flag anything there).
    start = np.clip(np.arange(n) - half, 0, max(n - 1 - 2 * half, 0))
    idx = start[:, None] + np.arange(2 * half + 1)[None, :]
    inside = idx < n
    idx_c = np.clip(idx, 0, n - 1)
    w = (inside & usable[idx_c] & (idx_c != np.arange(n)[:, None])).astype(float)
    tt = (t[idx_c] - t[:, None]) * np.where(inside, 1.0, 0.0)
    scale = max(float(np.max(np.abs(tt))), 1e-12)
    tt = tt / scale  # well-conditioned normal equations
    V = np.stack([np.ones_like(tt), tt, tt**2, tt**3], axis=-1)  # (n, W, 4)
    yy = np.where(w > 0, y[idx_c], 0.0)
    A = np.einsum("nw,nwi,nwj->nij", w, V, V)
    rhs = np.einsum("nw,nwi,nw->ni", w, V, yy)
    ok = w.sum(axis=1) >= 6
    A[~ok] = np.eye(4)
    rhs[~ok] = 0.0
    e0 = np.zeros((n, 4, 1))
    e0[:, 0, 0] = 1.0
    sol = np.linalg.solve(A + 1e-12 * np.eye(4), np.concatenate([rhs[..., None], e0], axis=2))
    fit_at_0, var_fit = sol[:, 0, 0], sol[:, 0, 1]  # the cubic's value at the sample's own time, its variance / sigma^2
    out = (y - fit_at_0) / np.sqrt(1.0 + np.maximum(var_fit, 0.0))
    out[~ok | ~np.isfinite(y)] = np.nan
    return out


def _local_maxima(a: np.ndarray, half: int) -> np.ndarray:
    """True where |a| is the largest finite value within +-half samples."""
    n = a.size
    idx = np.clip(np.arange(n)[:, None] + np.arange(-half, half + 1)[None, :], 0, n - 1)
    v = np.where(np.isfinite(a), np.abs(a), -1.0)
    return np.isfinite(a) & (v >= v[idx].max(axis=1))


def estimate(ts: list[np.ndarray], ys: list[np.ndarray], periods: tuple[float, ...], passes: int = 5) -> NoiseEstimate:
    """Noise sigma and usable-sample masks for trials with times ``ts[i]`` (M,) and outputs ``ys[i]`` (M, K).

    Repeated passes drop the flagged samples from their neighbours' local
    fits, so one spike does not drag the samples around it over the line.
    """
    cols = []  # (trial, k, t, unwrapped column, finite mask, half window)
    n_finite = n_total = 0
    for i, (t, y) in enumerate(zip(ts, ys)):
        fps = 1.0 / float(np.median(np.diff(t)))
        half = max(MIN_HALF_WINDOW, int(round(WINDOW_S * fps)))
        fin = np.isfinite(y)
        n_finite += int(fin.sum())
        n_total += fin.size
        for k in range(y.shape[1]):
            col = y[:, k].copy()
            if periods[k]:
                col[fin[:, k]] = np.unwrap(col[fin[:, k]], period=periods[k])
            cols.append((i, k, t, col, fin[:, k], half))
    # A spike drags the local fits of its neighbours, so each pass flags only samples that are
    # beyond the threshold AND the worst in their window; a flag is lifted once the sample,
    # judged by clean neighbours, is within the threshold again.
    good = [c[4].copy() for c in cols]
    sigma = float("nan")
    for _ in range(passes):
        res = [_local_residuals(t, col, g, half) for (_, _, t, col, _, half), g in zip(cols, good)]
        pooled = np.concatenate([r[g & np.isfinite(r)] for r, g in zip(res, good)])
        sigma = MAD_TO_SIGMA * float(np.median(np.abs(pooled - np.median(pooled)))) if pooled.size else float("nan")
        new_good = []
        for (_, _, _, _, fin, half), r, g in zip(cols, res, good):
            big = np.isfinite(r) & (np.abs(r) > OUTLIER_K * sigma)
            still_bad = ~g & (big | ~np.isfinite(r))
            new_bad = big & _local_maxima(np.where(g, r, np.nan), half)
            new_good.append(fin & ~still_bad & ~new_bad)
        good = new_good
    masks = [np.isfinite(y) for y in ys]
    for (i, k, *_), g in zip(cols, good):
        masks[i][:, k] = g
    # Per output, the RMS of the usable samples' standardised local residuals: the noise's own RMS,
    # comparable with a model's RMS on the same samples. Outliers are already set aside (beyond 5
    # sigma, which costs a Gaussian nothing), so the plain RMS is safe here, and it is about twice as
    # precise as the MAD (standard error ~1/sqrt(2N) instead of ~1.2/sqrt(N)): the noise-floor
    # verdict compares a model's RMS with this to within 10 %.
    n_out = ys[0].shape[1] if ys else 0
    by_output = []
    for k in range(n_out):
        r = [x[g & np.isfinite(x)] for (_, kk, *_), x, g in zip(cols, res, good) if kk == k]
        r = np.concatenate(r) if r else np.zeros(0)
        by_output.append(float(np.sqrt(np.mean(r**2))) if r.size else float("nan"))
    n_good = sum(int(m.sum()) for m in masks)
    return NoiseEstimate(
        sigma=sigma,
        sigma_by_output=by_output,
        masks=masks,
        outlier_fraction=(n_finite - n_good) / max(n_finite, 1),
        gap_fraction=1.0 - n_finite / max(n_total, 1),
    )
