"""Where the detector looks, and what lies around a component: search windows
around the candidate pixels, and whether a component is beside a large one."""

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
    rects = [grow(*r) for r in _cell_boxes(cv2.findNonZero(cand).reshape(-1, 2))]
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
