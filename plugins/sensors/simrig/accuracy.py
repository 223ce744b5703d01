"""How well did the rig see what the synthetic shooter did? Hits vs ground truth.

Works on the simulated rig's events as they are logged on
``/sensor/<name>/truth`` and ``/sensor/<name>/hit`` (dicts with ``t_ns`` and
``data``) or as ``SensorEvent`` objects, so any pilot run can be checked:
every pulse is paired with the hit nearest to the time of the image the
shooter aimed at (``t_target_ns``, which is what a latency-compensated hit
time estimates), within ``max_dt_s``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

import numpy as np


@dataclass
class RigAccuracy:
    pulses: int
    hits: int
    found: int  # pulses with a matching hit
    false_hits: int  # hits matching no pulse
    position_error_px: dict[str, float]  # mean, p95, max (projector px)
    time_error_s: dict[str, float]  # mean, sd, max_abs: hit t_ns - truth t_target_ns

    @property
    def found_fraction(self) -> float:
        return self.found / self.pulses if self.pulses else float("nan")


def _get(ev: Any) -> tuple[int, dict]:
    if isinstance(ev, dict):
        return int(ev["t_ns"]), ev["data"]
    return int(ev.t_ns), ev.data


def rig_accuracy(truths: Iterable[Any], hits: Iterable[Any], max_dt_s: float = 0.1, max_px: float = 25.0) -> RigAccuracy:
    T = sorted((_get(e) for e in truths), key=lambda p: p[1].get("t_target_ns", p[0]))
    H = sorted((_get(e) for e in hits), key=lambda p: p[0])
    used: set[int] = set()
    d_px, d_t = [], []
    for _, td in T:
        t_aim = td.get("t_target_ns", td.get("t_true_ns"))
        best = None
        for j, (ht, hd) in enumerate(H):
            if j in used:
                continue
            dt = (ht - t_aim) / 1e9
            d = float(np.hypot(hd["x"] - td["x"], hd["y"] - td["y"]))
            if abs(dt) <= max_dt_s and d <= max_px and (best is None or abs(dt) < abs(best[1])):
                best = (j, dt, d)
        if best is not None:
            used.add(best[0])
            d_t.append(best[1])
            d_px.append(best[2])
    dp, dt_ = np.array(d_px), np.array(d_t)
    pos = {"mean": float(dp.mean()), "p95": float(np.percentile(dp, 95)), "max": float(dp.max())} if len(dp) else {}
    tim = {"mean": float(dt_.mean()), "sd": float(dt_.std()), "max_abs": float(np.abs(dt_).max())} if len(dt_) else {}
    return RigAccuracy(len(T), len(H), len(used), len(H) - len(used), pos, tim)
