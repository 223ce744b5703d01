"""Did a spot's surroundings change by one uniform step (content switched), or did
something move there (a person)?

Projected content switching on or off, or a light, changes a flat screen by
the same amount everywhere around a spot: the 3x3-filtered frame minus the one
``change_lag_frames`` before is then one number plus noise. A person passing
moves texture, outlines and reflective dots through the same neighbourhood, so
the difference varies by many noise sigmas across it. The change mask cannot
tell the two apart (both are large moving regions), and a laser pulse that
lands inside content within a few frames of its switching was lost
(`changed_region`, or the ring "moved"): 9 of 13 busy-room misses on seeds
44/45.
"""

from __future__ import annotations

import numpy as np

from .order_stats import median, robust_sd

REACH_PX = 12  # how far round the spot the difference's spread is measured (the change mask's beside_px)
NEAR_PX = 4  # how far round it no sample may leave the step (beyond: content's own edge may lie there)
K_SPREAD = 1.5  # robust spread of the difference, in its noise sigmas (noise alone: ~1)
K_MAX = 6.0  # no sample further than this from the step (a person's reflective dot: 10+)
K_STEP = 2.5  # the step itself, in its noise sigmas (its median over ~450 samples: noise alone ~0.06); smaller is no switch (a stale background, not content)
K_RISE = 4.0  # the spot above the step (and above its frame's surroundings), in noise sigmas: it is in the frame, not a flaw of the stale background


def stepped_uniformly(now: np.ndarray, then: np.ndarray, ratio: float, var: np.ndarray,
                      bbox: tuple[int, int, int, int], core_px: float) -> bool:
    """Whether ``now - ratio x then`` (3x3-filtered frames, ``ratio`` the gain
    ratio between them) is one step plus noise within ``REACH_PX`` of the
    component ``bbox`` (x, y, w, h), outside its box grown by ``core_px`` (the
    spot's own light and wings). ``var``: the background variance of one
    filtered frame, per pixel."""
    H, W = now.shape
    x, y, w, h = bbox
    r = int(np.ceil(core_px)) + REACH_PX
    x0, y0, x1, y1 = max(0, x - r), max(0, y - r), min(W, x + w + r), min(H, y + h + r)
    if x1 - x0 < 2 * REACH_PX or y1 - y0 < 2 * REACH_PX:
        return False  # at the image's edge: too little to judge
    d = now[y0:y1, x0:x1] - then[y0:y1, x0:x1] * np.float32(ratio)
    # most candidates asked are on a person (spread 5-18 sigmas): a quarter of the
    # samples and the spot's own pixel's variance tell at a quarter of the cost
    sub = d[::2, ::2].ravel()
    sd0 = float(np.sqrt(2.0 * var[min(H - 1, y + h // 2), min(W - 1, x + w // 2)]))
    if robust_sd(sub, median(sub)) > 2.0 * K_SPREAD * sd0:
        return False
    c = int(np.ceil(core_px))
    keep = np.ones(d.shape, bool)
    keep[max(0, y - c - y0): y + h + c - y0, max(0, x - c - x0): x + w + c - x0] = False
    box = (slice(y - y0, y + h - y0), slice(x - x0, x + w - x0))
    rise = float(d[box].max())
    # and a peak in this frame against its own surroundings (not a mark the content covered)
    peak = float(now[y0:y1, x0:x1][box].max()) - float(median(now[y0:y1, x0:x1][keep]))
    n = REACH_PX - NEAR_PX
    near = np.zeros(d.shape, bool)
    near[max(0, y - r + n - y0): y + h + r - n - y0, max(0, x - r + n - x0): x + w + r - n - x0] = True
    near = near[keep]
    d = d[keep]
    sd = float(np.sqrt(2.0 * median(var[y0:y1, x0:x1][keep])))  # two frames' noise
    if d.size < 100 or sd <= 0:
        return False
    md = float(median(d))
    dev = np.abs(d - np.float32(md))
    # (after a switch the background is stale: its own fine structure shows through
    # as spot-like residuals where the frame is flat; a pulse rises in the frame)
    return (abs(md) >= K_STEP * sd and rise - md >= K_RISE * sd and peak >= K_RISE * sd / np.sqrt(2.0)
            and 1.4826 * float(median(dev)) <= K_SPREAD * sd and float(dev[near].max()) <= K_MAX * sd)
