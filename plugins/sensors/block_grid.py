"""Where a JPEG-compressed video's 8x8 blocks lie, read from its own noise.

JPEG quantises each 8x8 block on its own, so a block's light says nothing of
its neighbour's: a hard-compressed dim spot that straddles a block edge keeps
its light on one side and loses it, quantised away, on the other (measured on
videos written by OpenCV's MJPG writer: a 12-level spot cut to 0 one pixel
across the edge). Tests that compare a pixel with its neighbours must then
look only within its block. The grid is found, not assumed: noise jumps more
across block edges than inside blocks (mean |difference| 1.6-1.7x at a webcam's
q90, ~4.6x once OpenCV's writer has compressed the frames, 1.0 for raw
frames), and a video that was cropped after decoding has its grid elsewhere
(found), one scaled after decoding blocks 12 or 16 px apart (no 8 px grid:
none).
"""

from __future__ import annotations

import numpy as np

BLOCK = 8
MIN_CONTRAST = 1.3  # edge jumps / the largest in-block phase's below which no grid is taken to be there


def block_phase(diff: np.ndarray) -> tuple[int, int] | None:
    """(column, row) mod 8 where blocks begin, from the difference of two frames of
    a still scene (noise only); None where no grid shows."""
    d = np.asarray(diff, np.float32)
    px = _phase(np.abs(np.diff(d, axis=1)).mean(axis=0))
    py = _phase(np.abs(np.diff(d, axis=0)).mean(axis=1))
    return None if px is None or py is None else (px, py)


def _phase(jumps: np.ndarray) -> int | None:
    """``jumps[j]``: mean |difference| between columns j and j+1."""
    n = (jumps.size // BLOCK) * BLOCK
    if n < 2 * BLOCK:
        return None
    per = jumps[:n].reshape(-1, BLOCK).mean(axis=0)
    k = int(np.argmax(per))
    inside = float(np.max(np.delete(per, k)))  # one phase, well above every other
    if not per[k] > MIN_CONTRAST * inside:
        return None  # (also for two identical frames: no noise, no grid to read)
    # every 8th edge, not every 16th or 24th (a video scaled after decoding has its
    # blocks 12 or 16 px apart, and an 8 px fold of them still shows a peak)
    edges = jumps[k:n:BLOCK]
    if np.mean(edges > MIN_CONTRAST * inside) < 0.8:
        return None
    return (k + 1) % BLOCK  # the jump lies between column k and k+1: a block starts at k+1


def block_span(phase: int, i: int) -> tuple[int, int]:
    """[start, end) of the block holding pixel index ``i`` along one axis."""
    start = (i - phase) // BLOCK * BLOCK + phase
    return start, start + BLOCK
