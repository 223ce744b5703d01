"""Which way this session's recoil smears run, learned from the ones whose start
was seen, to orient a uniform smear seen once alone.

A uniform smear (the beam moving at a constant rate) looks the same from both
ends, and its start is the end seen first: with no exposure after it that
continues it, one frame cannot say which end that was, and the hit went to
its centroid or its brighter end, half a smear (5-10 px) from the start about
half the time. But a shooter's muzzle flips the same way shot after shot
(the bore lies above the grip), so the smears whose start *was* found (an
ambiguous one its continuation oriented, a streak or short smear with a clearly
brighter or denser end) say which way this session's run. Learned, not
assumed, so the camera's orientation does not matter; used only while they
agree (their mean direction's length, 0..1, at least ``min_agreement``).
"""

from __future__ import annotations

import math


class RecoilPrior:
    def __init__(self, min_count: int = 5, min_agreement: float = 0.7, max_angle_deg: float = 45.0, min_px: float = 4.0):
        self.min_count, self.min_agreement, self.min_px = min_count, min_agreement, min_px
        self._cos = math.cos(math.radians(max_angle_deg))
        self._sx = self._sy = 0.0
        self.n = 0

    def add(self, start: tuple[float, float], end: tuple[float, float]) -> None:
        """A smear whose start is known ran from ``start`` towards ``end``."""
        dx, dy = end[0] - start[0], end[1] - start[1]
        d = math.hypot(dx, dy)
        if d >= self.min_px:
            self._sx += dx / d
            self._sy += dy / d
            self.n += 1

    def direction(self) -> tuple[float, float] | None:
        """The unit direction smears run in, while enough of them agree; else None."""
        if self.n < self.min_count:
            return None
        r = math.hypot(self._sx, self._sy)
        if r / self.n < self.min_agreement:
            return None
        return self._sx / r, self._sy / r

    def forward(self, axis: tuple[float, float]) -> tuple[float, float] | None:
        """``axis`` (a unit vector, either sign) turned the way smears run, if it lies
        within ``max_angle_deg`` of that way; else None."""
        d = self.direction()
        if d is None:
            return None
        c = axis[0] * d[0] + axis[1] * d[1]
        if abs(c) < self._cos:
            return None
        return (axis[0], axis[1]) if c > 0 else (-axis[0], -axis[1])
