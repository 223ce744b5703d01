"""Hit resolution against the past.

A hit is tested against the target *as it was at the hit's own time*, not as
it is when the event arrives: a camera frame is exposed, read out, processed
and queued before the host sees it (tens of ms), and a fast target has moved
by then. Testing against the present misses shots on trailing edges.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..api import HitResult, SensorEvent, Target

ACTIVATOR_ID = "activator"


@dataclass
class ResolvedHit:
    result: HitResult
    message: dict[str, Any]
    counts: bool  # True when it changes the trial (activator hit, or an element knocked down in motion)


def resolve_hit(
    target: Target,
    event: SensorEvent,
    *,
    sensor: str,
    trial_index: int,
    phase: str,
    t0_ns: int | None,
    now_ns: int,
) -> ResolvedHit:
    """Test one sensor hit event against ``target`` at the hit's time.

    ``phase`` is "activator" (before motion: the target is at rest, only the
    activator counts), "delay" (the activator was hit; the target is held in
    its pose at trial time 0 until motion starts) or "motion"; in the last
    two ``t0_ns`` is the session time of trial time 0 and any active element
    but the activator counts. ``t_trial`` is the hit's own trial time, negative
    before motion start; such a hit is tested against the pose at 0, which
    the target holds until then.
    """
    x, y = float(event.data["x"]), float(event.data["y"])
    if phase in ("motion", "delay"):
        assert t0_ns is not None
        t_trial = (event.t_ns - t0_ns) / 1e9
    else:
        t_trial = 0.0
    res = target.hit_test(x, y, max(0.0, t_trial))
    if phase in ("motion", "delay"):
        counts = res.target_id is not None and res.target_id != ACTIVATOR_ID
    else:
        counts = res.target_id == ACTIVATOR_ID
    arrival = event.t_arrival_ns if event.t_arrival_ns is not None else now_ns
    msg = {
        "trial_index": trial_index,
        "phase": phase,
        "t_ns": int(event.t_ns),
        "t_trial": t_trial,
        "x": x,
        "y": y,
        "target_id": res.target_id,
        "miss_distance_px": float(res.miss_distance_px),
        "nearest_id": res.nearest_id,
        "sensor": sensor,
        "latency_s": (arrival - event.t_ns) / 1e9,
    }
    return ResolvedHit(res, msg, counts)
