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


class VirtualClock:
    """A session clock that only moves when told to: the frame loop's waits jump
    it forward instead of sleeping, so whole sessions run as fast as the
    machine computes them (tests, benchmarks). ``virtual`` tells sensors to do
    their device work inside ``poll`` rather than in a thread on real time.
    """

    virtual = True

    def __init__(self, wall_time_of_zero_ns: int = 0, limit_ns: int | None = None) -> None:
        self._t_ns = 0
        self.wall_time_of_zero_ns = wall_time_of_zero_ns
        self.limit_ns = limit_ns  # waiting past it raises VirtualTimeExceeded: a hang, found in seconds

    def now_ns(self) -> int:
        return self._t_ns

    def now_s(self) -> float:
        return self._t_ns * 1e-9

    def to_ns(self, perf_counter_ns: int) -> int:
        raise TypeError("a VirtualClock has no relation to perf_counter_ns")

    def wait_until(self, t_ns: int) -> None:
        if self.limit_ns is not None and t_ns > self.limit_ns:
            raise VirtualTimeExceeded(f"still running at {self.limit_ns / 1e9:.1f} s of session time (the limit)")
        self._t_ns = max(self._t_ns, int(t_ns))


class VirtualTimeExceeded(RuntimeError):
    """A session on a VirtualClock ran past its limit."""


NS_PER_S = 1_000_000_000


def s_to_ns(t_s: float) -> int:
    return int(round(t_s * NS_PER_S))


def ns_to_s(t_ns: int) -> float:
    return t_ns / NS_PER_S
