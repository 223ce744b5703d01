"""An independent engagement: the simulated rig's own shooter against the real-time target plugin, one trial at a time.

Nothing of motorlab_analysis.strategy is used: the shooter is
``sensors.simrig.shooter.SyntheticShooter`` (its own planning, random
stream and rules), the star is ``deathstar.target.DeathStarTarget`` stepped
by its per-trial integrator (``deathstar.live.LiveStar``), hits are the
target's own ``hit_test`` and ``apply_hit``, polled at ``POLL_HZ``.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from deathstar.target import DeathStarTarget
from sensors.simrig.shooter import SyntheticShooter

POLL_HZ = 120.0  # the rig polls at the frame rate (60 Hz); finer keeps the first look within 8 ms


def brute_trial(sc, policy: str, seed: int, record: list | None = None, poll_hz: float = POLL_HZ) -> tuple[float, int, int]:
    """(completion s or NaN on time-out, shots, misses) of one shooter under ``policy``
    (a fixed order like "4,3,2,1,5", or "highest_first"/"nearest_next", the rig's own adaptive rules).

    ``record``: each shot is appended as (pulse, HitResult, what apply_hit returned or None)."""
    if policy == "highest_first":
        cfg = replace(sc.shooter, strategy="highest_first", plate4_first=True)
    elif policy == "nearest_next":
        cfg = replace(sc.shooter, strategy="nearest", plate4_first=True)
    else:
        cfg = replace(sc.shooter, strategy="fixed_order", order=tuple(f"plate{p}" for p in policy.split(",")), plate4_first=True)
    target = DeathStarTarget()
    target.reset(dict(sc.target_params), 0)
    shooter = SyntheticShooter(cfg, seed, rest_aim=sc.start_aim_px)
    lag = sc.display_lag_s

    def view(t):
        if t - lag < 0:
            return []  # motion not on the screen yet
        return [s for s in target.shapes(t - lag) if s.id != "activator"]

    pending, shots, misses, k = [], 0, 0, 0
    while True:
        k += 1
        t = k / poll_hz
        if t > sc.timeout_s:
            return math.nan, shots, misses
        target.step(t)
        for p in [p for p in pending if p.t_on_s <= t]:
            pending.remove(p)
            shots += 1
            res = target.hit_test(p.x, p.y, p.t_on_s)
            effect = None
            if res.target_id is None:
                misses += 1
            else:
                effect = target.apply_hit(res.target_id, p.t_on_s)
            if record is not None:
                record.append((p, res, effect))
        if target.finished():
            return float(np.max(target.live.departures)), shots, misses
        pending.extend(shooter.advance(t, view))
