"""The session clock and LSL's clock, one mapping for both directions.

LSL stamps samples with ``pylsl.local_clock()`` (a steady clock, in s) of the
machine that sends them; ``StreamInlet.time_correction()`` is what to add to a
remote stamp to put it on this machine's LSL clock. The session clock is
``perf_counter_ns`` from session start. Both are monotonic clocks of this
host, so their offset is measured once (and may be measured again: on Linux
both are CLOCK_MONOTONIC and it stays put).
"""

from __future__ import annotations

from typing import Any

from ..errors import PluginError


def import_pylsl() -> Any:
    """pylsl, or a PluginError saying how to get it (its wheel bundles liblsl for glibc >= 2.35 only)."""
    try:
        import pylsl
    except (ImportError, RuntimeError, OSError) as exc:
        raise PluginError(
            f"Lab Streaming Layer is not available: importing pylsl failed ({type(exc).__name__}: {exc}). "
            "Install it with `pip install pylsl` (its wheel bundles liblsl on x86_64 Linux with glibc >= 2.35); "
            "elsewhere install liblsl and set PYLSL_LIB to its path, or remove the LSL settings from the protocol."
        ) from exc
    return pylsl


class LslClockMap:
    """Session ns <-> this host's LSL seconds."""

    def __init__(self, clock: Any, pylsl: Any, tries: int = 7):
        self.clock = clock
        self._local_clock = pylsl.local_clock
        self.offset_s = self.measure(tries)

    def measure(self, tries: int = 7) -> float:
        """LSL time minus session time, s: the reading taken between the closest pair of session-clock reads."""
        best = None
        for _ in range(tries):
            a = self.clock.now_ns()
            lsl = self._local_clock()
            b = self.clock.now_ns()
            if best is None or b - a < best[0]:
                best = (b - a, lsl - (a + b) / 2e9)
        return best[1]

    def to_lsl(self, t_ns: int) -> float:
        return t_ns / 1e9 + self.offset_s

    def to_session_ns(self, lsl_local_s: float) -> int:
        return int(round((lsl_local_s - self.offset_s) * 1e9))


