"""Latency: compensating hits, and estimating the delay from a session's own hits.

A hit is stamped with its first frame's exposure midpoint minus the
calibrated round-trip latency (``HitLatch``). When no calibration exists, or
to check one, ``estimate_latency_from_hits`` finds the extra delay that best
aligns the hits with the plates: a shooter aims at plate centres, so the
right delay minimises the median distance from each hit to the nearest
plate centre as it was at (hit time - delay). The median ignores the
genuine misses.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np


@dataclass
class LatencyEstimate:
    delay_s: float  # subtract this from the hits' times
    median_miss_px: float  # at the best delay
    n_hits: int
    delays_s: np.ndarray = field(repr=False, default=None)
    median_miss_curve: np.ndarray = field(repr=False, default=None)


def _hit_arrays(hits) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if hasattr(hits, "columns"):  # pandas DataFrame
        tcol = "t" if "t" in hits.columns else "t_trial"
        return hits[tcol].to_numpy(float), hits["x"].to_numpy(float), hits["y"].to_numpy(float)
    t, x, y = [], [], []
    for h in hits:
        if isinstance(h, Mapping):
            t.append(h["t"] if "t" in h else h["t_trial"])
            x.append(h["x"])
            y.append(h["y"])
        elif hasattr(h, "x"):
            t.append(getattr(h, "t", None) if hasattr(h, "t") else h.t_onset_ns * 1e-9)
            x.append(h.x)
            y.append(h.y)
        else:
            t.append(h[0])
            x.append(h[1])
            y.append(h[2])
    return np.asarray(t, float), np.asarray(x, float), np.asarray(y, float)


def _plate_arrays(plate_tracks) -> list[np.ndarray]:
    """-> list of (M, 3) arrays [t, x, y] sorted by t, one per plate."""
    if hasattr(plate_tracks, "columns"):
        idcol = "id" if "id" in plate_tracks.columns else "target_id"
        out = []
        for _, g in plate_tracks.groupby(idcol):
            a = g[["t", "x", "y"]].to_numpy(float)
            out.append(a[np.argsort(a[:, 0])])
        return out
    out = []
    for tr in (plate_tracks.values() if isinstance(plate_tracks, Mapping) else plate_tracks):
        a = np.asarray(tr, float).reshape(-1, 3)
        out.append(a[np.argsort(a[:, 0])])
    return out


def _median_miss(t, x, y, plates, delay) -> float:
    te = t - delay
    best = np.full(t.shape, np.inf)
    for p in plates:
        inside = (te >= p[0, 0]) & (te <= p[-1, 0])
        px = np.interp(te, p[:, 0], p[:, 1])
        py = np.interp(te, p[:, 0], p[:, 2])
        d = np.where(inside, np.hypot(px - x, py - y), np.inf)
        best = np.minimum(best, d)
    best = best[np.isfinite(best)]
    return float(np.median(best)) if best.size else float("inf")


def estimate_latency_from_hits(hits: Any, plate_tracks: Any, max_delay_s: float = 0.5,
                               min_delay_s: float = -0.1, coarse_step_s: float = 0.002,
                               fine_step_s: float = 0.0001) -> LatencyEstimate:
    """The delay (s) that best aligns hits with plate centres.

    ``hits``: (t, x, y) rows, dicts with t/x/y (or t_trial), ``Hit`` objects,
    or a DataFrame. ``plate_tracks``: {plate_id: [(t, x, y), ...]} or a
    DataFrame with t, id, x, y (the ``/target/shapes`` topic). Times in
    seconds on one clock, positions in one pixel frame.
    """
    t, x, y = _hit_arrays(hits)
    plates = _plate_arrays(plate_tracks)
    if len(t) == 0 or not plates:
        raise ValueError("estimate_latency_from_hits: need at least one hit and one plate track")
    coarse = np.arange(min_delay_s, max_delay_s + 1e-12, coarse_step_s)
    curve = np.array([_median_miss(t, x, y, plates, d) for d in coarse])
    d0 = coarse[int(np.argmin(curve))]
    fine = np.arange(d0 - 2 * coarse_step_s, d0 + 2 * coarse_step_s + 1e-12, fine_step_s)
    fcurve = np.array([_median_miss(t, x, y, plates, d) for d in fine])
    k = int(np.argmin(fcurve))
    return LatencyEstimate(float(fine[k]), float(fcurve[k]), int(len(t)), coarse, curve)
