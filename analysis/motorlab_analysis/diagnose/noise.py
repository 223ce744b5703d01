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


@dataclass
class NoiseEstimate:
    sigma: float  # rad, robust per-sample noise (pooled over trials and angles)
    masks: list[np.ndarray]  # per trial (M, 2) True = usable sample (finite, not an outlier)
    outlier_fraction: float  # of the finite samples
    gap_fraction: float  # NaN samples over all samples


def _local_residuals(t: np.ndarray, y: np.ndarray, usable: np.ndarray, half: int) -> np.ndarray:
    """Residual of each sample from a cubic fitted to its usable neighbours (itself excluded); NaN if < 5."""
    n = t.size
    offsets = np.arange(-half, half + 1)
    idx = np.arange(n)[:, None] + offsets[None, :]  # (n, W) window positions
    inside = (idx >= 0) & (idx < n)
    idx_c = np.clip(idx, 0, n - 1)
    w = (inside & usable[idx_c] & (offsets[None, :] != 0)).astype(float)
    tt = (t[idx_c] - t[:, None]) * np.where(inside, 1.0, 0.0)
    scale = max(float(np.max(np.abs(tt))), 1e-12)
    tt = tt / scale  # well-conditioned normal equations
    V = np.stack([np.ones_like(tt), tt, tt**2, tt**3], axis=-1)  # (n, W, 4)
    yy = np.where(w > 0, y[idx_c], 0.0)
    A = np.einsum("nw,nwi,nwj->nij", w, V, V)
    rhs = np.einsum("nw,nwi,nw->ni", w, V, yy)
    ok = w.sum(axis=1) >= 5
    A[~ok] = np.eye(4)
    rhs[~ok] = 0.0
    coef = np.linalg.solve(A + 1e-12 * np.eye(4), rhs[..., None])[..., 0]
    out = y - coef[:, 0]  # the cubic's value at the sample's own time
    out[~ok | ~np.isfinite(y)] = np.nan
    return out


def _leave_one_out_inflation(t: np.ndarray, half: int) -> float:
    """Var(leave-one-out residual) / sigma^2 for a cubic on a symmetric, uniform window."""
    dt = np.median(np.diff(t)) if t.size > 1 else 1.0
    tt = np.concatenate([np.arange(-half, 0), np.arange(1, half + 1)]) * dt
    A = np.vander(tt, 4)
    e0 = np.linalg.pinv(A)[-1]  # weights of the fitted value at 0
    return 1.0 + float(e0 @ e0)


def estimate(ts: list[np.ndarray], ys: list[np.ndarray], periods: tuple[float, ...], passes: int = 3) -> NoiseEstimate:
    """Noise sigma and usable-sample masks for trials with times ``ts[i]`` (M,) and outputs ``ys[i]`` (M, K).

    Repeated passes drop the flagged samples from their neighbours' local
    fits, so one spike does not drag the samples around it over the line.
    """
    cols = []  # (trial, k, t, unwrapped column, finite mask, inflation, half window)
    n_finite = n_total = 0
    for i, (t, y) in enumerate(zip(ts, ys)):
        fps = 1.0 / float(np.median(np.diff(t)))
        half = max(4, int(round(WINDOW_S * fps)))
        fin = np.isfinite(y)
        n_finite += int(fin.sum())
        n_total += fin.size
        infl = np.sqrt(_leave_one_out_inflation(t, half))
        for k in range(y.shape[1]):
            col = y[:, k].copy()
            if periods[k]:
                col[fin[:, k]] = np.unwrap(col[fin[:, k]], period=periods[k])
            cols.append((i, k, t, col, fin[:, k], infl, half))
    good = [c[4].copy() for c in cols]
    sigma = float("nan")
    for _ in range(passes):
        res = [_local_residuals(t, col, g, half) / infl for (_, _, t, col, _, infl, half), g in zip(cols, good)]
        pooled = np.concatenate([r[g & np.isfinite(r)] for r, g in zip(res, good)])
        sigma = MAD_TO_SIGMA * float(np.median(np.abs(pooled - np.median(pooled)))) if pooled.size else float("nan")
        good = [c[4] & ~(np.isfinite(r) & (np.abs(r) > OUTLIER_K * sigma)) for c, r in zip(cols, res)]
    masks = [np.isfinite(y) for y in ys]
    for (i, k, *_), g in zip(cols, good):
        masks[i][:, k] = g
    n_good = sum(int(m.sum()) for m in masks)
    return NoiseEstimate(
        sigma=sigma,
        masks=masks,
        outlier_fraction=(n_finite - n_good) / max(n_finite, 1),
        gap_fraction=1.0 - n_finite / max(n_total, 1),
    )
