"""Where the detector looks and what it reads off the components there: search
windows around the candidate pixels, each component's peak, and whether it lies
beside a large one. Over all of a window's components at once where that is
cheaper (a busy frame has dozens), with the same answers as one by one."""

from __future__ import annotations

import functools

import cv2
import numpy as np


def search_windows(cand: np.ndarray, n_cand: int, m: int) -> list[tuple[int, int, int, int]]:
    """Disjoint windows (x0, y0, x1, y1) holding every candidate plus the
    isolation margin ``m``. A few scattered candidates (the usual frame: a spot,
    or a noise pixel) get small windows each instead of one window
    spanning the image, which keeps connected components cheap."""
    H, W = cand.shape

    def grow(x0, y0, x1, y1):
        return (max(0, x0 - m), max(0, y0 - m), min(W, x1 + m), min(H, y1 + m))

    if n_cand > 64:
        x, y, w, h = cv2.boundingRect(cand)
        return [grow(x, y, x + w, y + h)]
    return merge_overlapping([grow(*r) for r in _cell_boxes(cv2.findNonZero(cand).reshape(-1, 2))])


def merge_overlapping(rects: list) -> list[tuple[int, int, int, int]]:
    """Rectangles (x0, y0, x1, y1) merged until none overlap (each pixel searched once)."""
    rects = list(rects)
    merged = True
    while merged and len(rects) > 1:
        merged = False
        for i in range(len(rects)):
            for j in range(i + 1, len(rects)):
                a, b = rects[i], rects[j]
                if a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]:
                    rects[i] = (min(a[0], b[0]), min(a[1], b[1]), max(a[2], b[2]), max(a[3], b[3]))
                    del rects[j]
                    merged = True
                    break
            if merged:
                break
    return rects


def _cell_boxes(pts: np.ndarray) -> list[list[int]]:
    """Bounding boxes [x0, y0, x1, y1] of the points (x, y) in each 64 x 64 px
    cell, cells in the order their first point comes. (On Python ints: looping
    over the numpy rows cost ~5 us a point, 0.3 ms for the 64 a frame may have.)"""
    cells: dict[tuple[int, int], list[int]] = {}
    for x, y in pts.tolist():
        r = cells.get((x >> 6, y >> 6))
        if r is None:
            cells[(x >> 6, y >> 6)] = [x, y, x + 1, y + 1]
        else:
            r[0], r[1], r[2], r[3] = min(r[0], x), min(r[1], y), max(r[2], x + 1), max(r[3], y + 1)
    return list(cells.values())


def label_window(loc, exc, cand, k_low: float):
    """The components of ``loc > k_low x exc`` over a window and, per label, its
    candidate pixels: (n, labels, stats, seeds, candidate points (x, y)), or
    None without a component holding a candidate."""
    low = cv2.compare(loc, exc * k_low, cv2.CMP_GT)
    # BBDT: the same labels and stats as the default (Spaghetti) at a third of its time here
    n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(low, 8, cv2.CV_32S, cv2.CCL_BBDT)
    if n <= 1:
        return None
    pts = cv2.findNonZero(cand)  # (the few candidate pixels: a boolean index of the window cost ~8x)
    if pts is None:
        return None
    pts = pts.reshape(-1, 2)
    seeds = np.bincount(labels[pts[:, 1], pts[:, 0]], minlength=n)
    seeds[0] = 0
    return n, labels, stats, seeds, pts


def peak_ratios(loc, exc, labels, n, pts) -> np.ndarray:
    """Per label, the largest ``loc / exc`` over its pixels, for the labels of
    the points ``pts`` (x, y): all pixels with ``loc > exc`` must be among them.
    (Those are the only ones above 1, so the maximum over a component that has
    any is theirs: the same float32 quotients as dividing the whole window.)"""
    px, py = pts[:, 0], pts[:, 1]
    best = np.zeros(n, np.float32)
    np.maximum.at(best, labels[py, px], loc[py, px] / exc[py, px])
    return best


def maybe_beside(lut, labels, n, count, g) -> np.ndarray | None:
    """Per label, whether it may lie within ``g`` px of a large structure: a
    dilation by the square around ``beside_large``'s disc (separable, ~10x
    cheaper) at its pixels; False is sure, True needs ``beside_large``. None
    when ``count`` components are too few for the pass over the window to pay."""
    if count * 10_000 < labels.size:  # ~50 us per component's box vs ~2 ns per window pixel
        return None
    near = cv2.dilate(lut[labels], cv2.getStructuringElement(cv2.MORPH_RECT, (2 * g + 1, 2 * g + 1)))
    return np.bincount(labels[near > 0], minlength=n) > 0


def beside_large(lut, labels, i, bbox, g) -> bool:
    """Whether component ``i`` lies within ``g`` px of a large structure's own
    pixels (``lut[label]`` > 0; not of its bounding box: a spot inside a
    projected rectangle is not beside its edge). The disc dilation is done
    only over the component's box plus ``g``, all it can reach (the same
    answer as dilating the whole window, at a fraction of the cost)."""
    bx, by, bw, bh = bbox
    H, W = labels.shape
    x0, y0, x1, y1 = max(0, bx - g), max(0, by - g), min(W, bx + bw + g), min(H, by + bh + g)
    large = lut[labels[y0:y1, x0:x1]]
    if not large.any():
        return False
    near = cv2.dilate(large, _disc(g))
    own = labels[by: by + bh, bx: bx + bw] == i
    return bool(near[by - y0: by - y0 + bh, bx - x0: bx - x0 + bw][own].any())


@functools.lru_cache(maxsize=4)
def _disc(g: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1))
