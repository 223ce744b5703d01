"""End-to-end hit latency of a session, for the run summary.

Every resolved hit (``/hits``) knows its reported time and, through
``latency_s``, when it arrived. A sensor that knows the ground truth (the
simulated rig) also reports each pulse as a "truth" event (``t_true_ns``,
``x``, ``y`` in projector px); each hit is paired with the nearest unused
pulse in time, within ``MAX_DT_S`` and ``MAX_PX``, so the summary can say how
far the reported hit time lies from the true pulse and how long after the
pulse the hit reached the host. ``late_by_s`` (the departure rule) is
summarised for every hit that knocked something off.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

import numpy as np

MAX_DT_S = 0.25  # a hit this far from every pulse is not that pulse's (the rig's hits are ~0.02 s from it)
MAX_PX = 25.0


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    a = np.asarray(values, float)
    return {"n": int(a.size), "median": float(np.median(a)), "p5": float(np.percentile(a, 5)),
            "p95": float(np.percentile(a, 95)), "max": float(a.max())}


class HitLatency:
    def __init__(self) -> None:
        self._truth: list[tuple[int, float, float]] = []  # (t_true_ns, x, y), sorted
        self._used: set[int] = set()
        self.hit_minus_pulse_s: list[float] = []
        self.arrival_minus_pulse_s: list[float] = []
        self.arrival_minus_hit_s: list[float] = []
        self.late_by_s: list[float] = []
        self.hits = 0

    def add_truth(self, data: dict[str, Any]) -> None:
        if "t_true_ns" not in data or "x" not in data or "y" not in data:
            return
        bisect.insort(self._truth, (int(data["t_true_ns"]), float(data["x"]), float(data["y"])))

    def add_hit(self, message: dict[str, Any]) -> None:
        """A /hits message (after the target applied it)."""
        self.hits += 1
        t = int(message["t_ns"])
        arrival = None if message.get("latency_s") is None else t + int(round(message["latency_s"] * 1e9))
        if arrival is not None:
            self.arrival_minus_hit_s.append((arrival - t) / 1e9)
        if message.get("late_by_s") is not None:
            self.late_by_s.append(float(message["late_by_s"]))
        k = self._pulse_for(t, float(message["x"]), float(message["y"]))
        if k is None:
            return
        self._used.add(k)
        t_true = self._truth[k][0]
        self.hit_minus_pulse_s.append((t - t_true) / 1e9)
        if arrival is not None:
            self.arrival_minus_pulse_s.append((arrival - t_true) / 1e9)

    def _pulse_for(self, t_ns: int, x: float, y: float) -> int | None:
        lo = bisect.bisect_left(self._truth, (t_ns - int(MAX_DT_S * 1e9), -math.inf, -math.inf))
        hi = bisect.bisect_right(self._truth, (t_ns + int(MAX_DT_S * 1e9), math.inf, math.inf))
        best, best_dt = None, math.inf
        for k in range(lo, hi):
            tt, tx, ty = self._truth[k]
            if k in self._used or math.hypot(tx - x, ty - y) > MAX_PX:
                continue
            if abs(tt - t_ns) < best_dt:
                best, best_dt = k, abs(tt - t_ns)
        return best

    def summary(self) -> dict[str, Any]:
        return {
            "hits": self.hits,
            "pulses": len(self._truth),
            "matched": len(self.hit_minus_pulse_s),
            "hit_minus_pulse_s": _stats(self.hit_minus_pulse_s),
            "arrival_minus_pulse_s": _stats(self.arrival_minus_pulse_s),
            "arrival_minus_hit_s": _stats(self.arrival_minus_hit_s),
            "late_by_s": _stats(self.late_by_s),
            "late_by_zero": sum(1 for v in self.late_by_s if v == 0.0),
        }


def describe(summary: dict[str, Any], frame_rate_hz: float) -> list[str]:
    """Human-readable lines for the run summary."""
    def fmt(s):
        return f"median {s['median'] * 1e3:.1f} ms (p5 {s['p5'] * 1e3:.1f}, p95 {s['p95'] * 1e3:.1f}, n {s['n']})"

    out = []
    if summary.get("hit_minus_pulse_s"):
        out.append(f"hit time - true pulse: {fmt(summary['hit_minus_pulse_s'])}; "
                   f"{summary['matched']} of {summary['hits']} hits matched to {summary['pulses']} pulses")
    if summary.get("arrival_minus_pulse_s"):
        out.append(f"arrival - true pulse: {fmt(summary['arrival_minus_pulse_s'])}")
    if summary.get("arrival_minus_hit_s"):
        out.append(f"arrival - hit time: {fmt(summary['arrival_minus_hit_s'])}")
    lb = summary.get("late_by_s")
    if lb:
        frame = 1.0 / frame_rate_hz
        out.append(f"departures late_by_s: {fmt(lb)}, max {lb['max'] * 1e3:.1f} ms; {summary['late_by_zero']} on time; "
                   f"median {lb['median'] / frame:.2f} display frames")
    return out
