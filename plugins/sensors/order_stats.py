"""Median and percentile of a small 1-D array, equal to numpy's to the bit.

``np.median`` and ``np.percentile`` cost 15-40 us per call in argument handling
alone; the detector calls them several times per candidate on rings of 30-150
pixels. These do one ``np.partition`` and the same arithmetic, in the array's
dtype, as numpy's defaults (the mean of the two middle values; the 'linear'
method), so a decision taken on them is the one numpy's would give.
"""

from __future__ import annotations

import numpy as np


def median(x: np.ndarray):
    """``np.median(x)`` for a non-empty 1-D array without NaN."""
    n = x.size
    k = n // 2
    if n % 2:
        return np.partition(x, k)[k]
    p = np.partition(x, (k - 1, k))
    return (p[k - 1] + p[k]) / 2  # numpy: the mean of the two, in the array's dtype


def percentile(x: np.ndarray, q: float):
    """``np.percentile(x, q)`` (method 'linear') for a non-empty 1-D array without NaN."""
    n = x.size
    v = (n - 1) * (q / 100)
    i = int(np.floor(v))
    i = min(max(i, 0), n - 1)
    j = min(i + 1, n - 1)
    t = v - i
    p = np.partition(x, (i, j)) if j != i else np.partition(x, i)
    a, b = p[i], p[j]
    d = b - a
    # numpy's _lerp: from the nearer end, so t = 1 gives b exactly
    return b - d * (1 - t) if t >= 0.5 else a + d * t


def robust_sd(x: np.ndarray, centre) -> float:
    """1.4826 x the median absolute deviation of ``x`` from ``centre``: the sd of
    Gaussian noise, unmoved by the few samples that are something else."""
    return 1.4826 * float(median(np.abs(x - centre)))
