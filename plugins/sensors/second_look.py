"""A second look, on the frame alone, where the learned background cannot be trusted.

In a busy room the background lags what the screen shows: content that
vanished or changed a moment ago is still in it, so the residual (frame -
background) has the old content's edges and plateaus although the frame
itself is flat there. A laser spot that lands on or beside such a stale
patch was turned down (``too_large``, ``beside_large``, ``changed_region``
from an unlearned edge): 12 of 40 busy-room misses over six videos.

The frame alone still shows the spot: brighter than its ring on a flat
screen. So those candidates are looked at again with the local level taken
from the frame's own ring around each pixel instead of from the background,
through the same component and shape tests. Where a large region is moving
now (a person, content switching) the second look does not apply: the
frame is not flat there, and a person's reflective badge is spot-shaped.
"""

from __future__ import annotations

import cv2
import numpy as np

from .components import merge_overlapping
from .detection_types import Candidate, Reject, Spot, stamp
from .frames import exposure_midpoint_ns

# Rejections that can come from a stale background rather than from the frame.
STALE_REASONS = (Reject.TOO_LARGE, Reject.BESIDE_LARGE, Reject.CHANGED_REGION)
# The frame's ring around a pixel: between these box sizes (px), beyond the
# wings of the widest declared spot after the 3x3 filter (~5 % of its peak at 4.5 px).
_RING_INNER, _RING_OUTER = 9, 17


class SecondLook:
    """Part of ``SpotDetector``: spots among candidates a stale background hid."""

    def _second_look(self, img, resid, level, gain, rejected: list[Candidate], found: list[Spot]) -> list[Spot]:
        """Spots in the boxes of ``rejected`` candidates turned down where only the
        background, not the frame, has changed, measured against the frame's own
        ring. ``level`` is overwritten there; found candidates leave ``rejected``."""
        change = self._change
        stale = [c for c in rejected if c.reason in STALE_REASONS and c.bbox is not None
                 and not change.moving_at(c.bbox[0] + c.bbox[2] / 2, c.bbox[1] + c.bbox[3] / 2)]
        if not stale:
            return []
        H, W = img.shape
        m = self.config.isolation_margin_px
        windows = merge_overlapping([(max(0, x - m), max(0, y - m), min(W, x + w + m), min(H, y + h + m))
                                     for x, y, w, h in (c.bbox for c in stale)])
        spots: list[Spot] = []
        again: list[Candidate] = []
        for rect in windows:
            self._frame_level(gain, level, rect)
            spots += self._components(img, resid, level, gain, rect, again, busy_at=change.moving_at)

        def inside(s: Spot, c: Candidate, pad: int = 3) -> bool:
            x, y, w, h = c.bbox
            return x - pad <= s.x <= x + w + pad and y - pad <= s.y <= y + h + pad

        # a spot the first look found already, or one not among the stale candidates
        # (the first look's verdict on those stands)
        spots = [s for s in spots if any(inside(s, c) for c in stale)
                 and not any(p.distance_to(s.x, s.y) <= 3.0 for p in found)]
        for s in spots:
            s.frame_level = True
        taken = {id(c) for c in stale if any(inside(s, c) for s in spots)}
        rejected[:] = [c for c in rejected if id(c) not in taken]
        return spots

    def _frame_level(self, gain, level, rect) -> None:
        """``level`` over the window such that resid - level = the filtered frame
        minus the mean of its own ring (``_RING_INNER`` .. ``_RING_OUTER``)."""
        _, _, filt = self._history[-1]
        H, W = filt.shape
        xa, ya, xb, yb = rect
        r = _RING_OUTER // 2
        px0, py0, px1, py1 = max(0, xa - r), max(0, ya - r), min(W, xb + r), min(H, yb + r)
        f = filt[py0:py1, px0:px1]
        a_out, a_in = float(_RING_OUTER ** 2), float(_RING_INNER ** 2)
        outer = cv2.boxFilter(f, -1, (_RING_OUTER, _RING_OUTER), normalize=False, borderType=cv2.BORDER_REFLECT)
        inner = cv2.boxFilter(f, -1, (_RING_INNER, _RING_INNER), normalize=False, borderType=cv2.BORDER_REFLECT)
        ring = (outer - inner) * np.float32(1.0 / (a_out - a_in))
        cut = (slice(ya - py0, yb - py0), slice(xa - px0, xb - px0))
        level[ya:yb, xa:xb] = ring[cut] - self._bg.mean[ya:yb, xa:xb] * np.float32(gain)

    def _guarded_look(self, img, resid, level, gain, frame) -> tuple[list[Spot], list[Candidate]]:
        """Spots while the illumination guard holds (a light switched on: the gain and
        the background are both off for a few frames), on the frame alone over the
        whole picture: a lamp's glow and a global step are smooth on a spot's scale.
        Only onsets strong enough to need no second exposure (``k_confirm``): the
        background that would confirm a weak one is what the guard distrusts."""
        H, W = img.shape
        rejected: list[Candidate] = []
        self._frame_level(gain, level, (0, 0, W, H))
        # risen since the last exposure alone: the one before may be the frame that
        # tripped the guard, before what came on with the light
        spots = self._components(img, resid, level, gain, (0, 0, W, H), rejected, busy_at=self._change.moving_at, back=1)
        strong = []
        for s in spots:
            # (the guard distrusts the background that would confirm a weaker one)
            if self._strong(s):
                s.frame_level, s.confirmed = True, True
                strong.append(s)
            else:
                rejected.append(Candidate(0, s.x, s.y, Reject.UNCONFIRMED, round(s.sigma_score, 2), bbox=s.bbox))
        stamp(rejected, exposure_midpoint_ns(frame), frame.index, self.config.max_rejected)
        return strong, rejected
