"""The session clock: integer nanoseconds on a monotonic clock.

Every message in a session log carries its log time on this clock. The
wall-clock time of its zero is recorded once, in the log's metadata, so that
sessions can be aligned with other recordings afterwards.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field


@dataclass
class SessionClock:
    """Monotonic session clock. ``now_ns()`` is 0 at construction."""

    _origin_ns: int = field(default_factory=time.perf_counter_ns)
    wall_time_of_zero_ns: int = field(default_factory=time.time_ns)

    def now_ns(self) -> int:
        return time.perf_counter_ns() - self._origin_ns

    def now_s(self) -> float:
        return self.now_ns() * 1e-9

    def to_ns(self, perf_counter_ns: int) -> int:
        """Convert a raw ``time.perf_counter_ns()`` reading to session time."""
        return perf_counter_ns - self._origin_ns


NS_PER_S = 1_000_000_000


def s_to_ns(t_s: float) -> int:
    return int(round(t_s * NS_PER_S))


def ns_to_s(t_ns: int) -> float:
    return t_ns / NS_PER_S
