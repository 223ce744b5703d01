"""Where the picture is busy: large regions that changed against a recent exposure.

Kept at 1/``step`` scale on a sparse grid of the 3x3-filtered frame (each
sample already a 3x3 mean), so it costs tens of microseconds per frame:

* *moving*: samples that differ from the exposure ``lag`` frames ago (gain
  compensated, so a light switched on counts only where it is not uniform)
  by more than ``k_move`` x the noise of that difference;
* *busy*: where at least ``fill`` of a ``window`` x ``window`` neighbourhood
  is moving (a person walking, content moved or switched), or that is
  connected over more than ``long_px`` (beyond any spot's or streak's
  extent: the moving edge of a uniform object), grown by ``beside_px``; and the edges of changed content the background has not
  learned yet (a step in the frame - background bias, averaged over recent
  frames). A laser spot's own onset moves a few samples only, and a recoil
  streak a thin line of them, so neither fills the window;
* *settled*: samples nothing has moved near for ``settle_frames`` frames
  (no large moving region within ``settle_px``: the uniform inside of a
  walking person does not change, but the person is not content that
  stays). Content that changed and then stays (a projected rectangle, a
  lamp's glow, a person standing still) is then learned by the background
  at once instead of slowly (``relearn``), so it leaves no stale patch that
  noise breaks through.
"""

from __future__ import annotations

import collections

import cv2
import numpy as np


class ChangeMask:
    def __init__(self, step: int = 4, lag: int = 4, window: int = 9, fill: float = 0.6, beside_px: int = 12,
                 settle_frames: int = 8, settle_px: int = 48, long_px: int = 96, k_move: float = 4.0, floor_dn: float = 2.0):
        self.step, self.window, self.fill = step, window, fill
        self.settle_frames, self.k_move, self.floor_dn = settle_frames, k_move, floor_dn
        self._beside = _disc(beside_px / step)
        self._near = _disc(settle_px / step)
        self._long = max(2, int(round(long_px / step)))
        self._hist: collections.deque = collections.deque(maxlen=lag + 1)
        self._busy: np.ndarray | None = None  # uint8 (0/255) per sample, see ``busy``
        self._dense_busy: np.ndarray | None = None
        self._step_dn = 2.5
        self._still: np.ndarray | None = None  # frames since the neighbourhood last moved (uint8, saturates)
        self._stale: np.ndarray | None = None  # settled samples the background has not learned (uint8 0/255)
        self._bias: np.ndarray | None = None  # frame - background per sample, averaged over recent frames

    def update(self, filt: np.ndarray, gain: float, noise_sd: float, mean: np.ndarray) -> None:
        """One new exposure (not a duplicate): ``filt`` the 3x3-filtered frame, ``gain``
        the global gain, ``noise_sd`` the typical spread of ``filt`` (grey levels),
        ``mean`` the background (in units of ``filt`` / ``gain``)."""
        o, st = self.step // 2, self.step
        s = filt[o::st, o::st] * np.float32(1.0 / gain)
        self._hist.append(s)
        if self._still is None or self._still.shape != s.shape:
            self._still = np.zeros(s.shape, np.uint8)
            self._bias = np.zeros(s.shape, np.float32)
        self._stale = None
        self._calm = None
        self._step_dn = max(4.0 * noise_sd, 2.5) / gain
        self._busy = None  # (computed when a candidate asks: most frames have none)
        self._diff = np.subtract(s, mean[o::st, o::st])
        if len(self._hist) < self._hist.maxlen:
            return
        k3 = np.ones((3, 3), np.uint8)
        thr = max(self.k_move * 1.41 * noise_sd, self.floor_dn) / gain
        moving = cv2.compare(cv2.absdiff(s, self._hist[0]), thr, cv2.CMP_GT)
        n_moving = cv2.countNonZero(moving)
        dense = self._large(moving) if n_moving else np.zeros_like(moving)
        self.dense = dense
        not_calm = cv2.dilate(moving, k3) if n_moving else moving
        self._dense_busy = None
        if cv2.countNonZero(dense):
            self._dense_busy = cv2.dilate(dense, self._beside)
            not_calm |= cv2.dilate(dense, self._near)
        self._calm = cv2.bitwise_not(not_calm)
        self._still = cv2.bitwise_and(cv2.add(self._still, 1), self._calm)  # (saturates at 255)
        stale = cv2.compare(cv2.absdiff(self._bias, 0.0), max(1.5 * noise_sd, 0.5) / gain, cv2.CMP_GT)
        stale &= cv2.compare(self._still, self.settle_frames, cv2.CMP_GE)
        if cv2.countNonZero(stale):
            # patches, not the odd sample the noise of the average lifts
            stale &= cv2.compare(cv2.blur(stale, (3, 3)), 255.0 * 2.5 / 9, cv2.CMP_GE)
            if cv2.countNonZero(stale):
                self._stale = cv2.dilate(stale, k3)

    def _large(self, moving: np.ndarray) -> np.ndarray:
        dense = cv2.compare(cv2.blur(moving, (self.window, self.window)), 255.0 * self.fill, cv2.CMP_GE)
        long_ = self._long_runs(moving)
        return dense if long_ is None else dense | long_

    def _long_runs(self, moving: np.ndarray) -> np.ndarray | None:
        """Moving samples connected over more than ``long_px``: the moving edge of a
        uniform object (a person in plain clothes walking slowly) is a thin band,
        but longer than any laser spot or recoil streak. Labelled at half this
        resolution (a 2x2 block moves if any sample in it does), ~4x cheaper."""
        if cv2.countNonZero(moving) < self._long:
            return None
        h, w = moving.shape
        half = cv2.compare(cv2.resize(moving, ((w + 1) // 2, (h + 1) // 2), interpolation=cv2.INTER_AREA), 0, cv2.CMP_GT)
        # (BBDT: the default's labels and stats at a third of its time)
        n, labels, stats, _ = cv2.connectedComponentsWithStatsWithAlgorithm(half, 8, cv2.CV_32S, cv2.CCL_BBDT)
        big = np.maximum(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT]) * 2 >= self._long
        big[0] = False
        if not big.any():
            return None
        grown = cv2.resize((big.astype(np.uint8) * 255)[labels], (w, h), interpolation=cv2.INTER_NEAREST)
        return grown & moving

    def _spot_free(self, shape, spots) -> np.ndarray | None:
        if not spots:
            return None
        m = np.full(shape, 255, np.uint8)
        st = self.step
        for sp in spots:
            bx, by, bw, bh = sp.bbox
            m[max(0, (by - 4) // st): (by + bh + 4) // st + 1, max(0, (bx - 4) // st): (bx + bw + 4) // st + 1] = 0
        return m

    @property
    def busy(self) -> np.ndarray | None:
        """uint8 0/255 per sample: large moving regions grown by ``beside_px``, and the
        edges of unlearned content (steps in the bias before this frame's update: a
        spot's onset is no step yet)."""
        if self._busy is None and self._bias is not None:
            k3 = np.ones((3, 3), np.uint8)
            b = self._bias
            rng = cv2.subtract(cv2.dilate(b, k3), cv2.erode(b, k3))
            # an edge steps by much of the bias itself (inside a patch still being learned it varies less)
            edge = cv2.compare(rng, cv2.max(cv2.dilate(cv2.absdiff(b, 0.0), k3) * np.float32(0.5), self._step_dn), cv2.CMP_GT)
            self.edge = edge  # (kept for diagnostics)
            busy = cv2.dilate(edge, k3)
            self._busy = busy if self._dense_busy is None else busy | self._dense_busy
        return self._busy

    def busy_at(self, x: float, y: float) -> bool:
        return self._at(self.busy, x, y)

    def moving_at(self, x: float, y: float) -> bool:
        """Whether a large region is changing there now (not only the edge of content
        the background has not learned yet: the frame itself is then still flat)."""
        return self._at(self._dense_busy, x, y)

    def _at(self, grid: np.ndarray | None, x: float, y: float) -> bool:
        if grid is None:
            return False
        h, w = grid.shape
        i, j = min(max(int(y) // self.step, 0), h - 1), min(max(int(x) // self.step, 0), w - 1)
        return bool(grid[i, j])

    def relearn(self, mean: np.ndarray, filt: np.ndarray, gain: float, alpha: float, spots=(), margin: int = 4) -> None:
        """Learn, in place and on every row, the background where the picture has
        settled on something the background does not hold yet (away from ``spots``):
        the rotating row update would take a second and leave it striped meanwhile.
        Call it once per frame after ``update``, with the frame's accepted spots."""
        if self._bias is None:
            return
        # Averaged over frames, the bias is seen well below the noise of one frame; only
        # what holds still is bias (a spot's onset, or what passes, would read as a step
        # for the next few frames), and an accepted spot's own light never is.
        mask = self._spot_free(self._diff.shape, spots)
        if self._calm is not None:
            mask = self._calm if mask is None else mask & self._calm
        cv2.accumulateWeighted(self._diff, self._bias, 0.3, mask=mask)
        if self._stale is None:
            return
        st = self.step
        bx, by, bw, bh = cv2.boundingRect(self._stale)  # (np.nonzero: ~20x its time)
        H, W = mean.shape
        y0, y1 = by * st, min(H, (by + bh) * st)
        x0, x1 = bx * st, min(W, (bx + bw) * st)
        sub = self._stale[y0 // st: (y1 + st - 1) // st, x0 // st: (x1 + st - 1) // st]
        m = np.ascontiguousarray(_upsample(sub, st)[: y1 - y0, : x1 - x0])
        for sp in spots:
            bx, by, bw, bh = sp.bbox
            m[max(0, by - margin - y0): max(0, by + bh + margin - y0), max(0, bx - margin - x0): max(0, bx + bw + margin - x0)] = 0
        norm = filt[y0:y1, x0:x1] * np.float32(1.0 / gain)
        cv2.accumulateWeighted(norm, mean[y0:y1, x0:x1], alpha, mask=m)


def _upsample(a: np.ndarray, st: int) -> np.ndarray:
    """Each sample of a uint8 image repeated over st x st pixels (what
    cv2.resize with INTER_NEAREST gives at an integer factor; for st = 4 one
    multiply makes each byte four, ~20x faster than the resize)."""
    if st != 4:
        return cv2.resize(a, (a.shape[1] * st, a.shape[0] * st), interpolation=cv2.INTER_NEAREST)
    wide = (a.astype(np.uint32) * np.uint32(0x01010101)).view(np.uint8).reshape(a.shape[0], a.shape[1] * 4)
    return wide.repeat(4, axis=0)


def _disc(r: float) -> np.ndarray:
    """A square of half-width ``r`` (a rectangular kernel: OpenCV dilates with it in
    separable passes, ~10x faster than with a disc of that size)."""
    k = 2 * max(0, int(round(r))) + 1
    return np.ones((k, k), np.uint8)
