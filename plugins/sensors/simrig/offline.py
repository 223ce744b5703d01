"""Run the simulated rig on a simulated clock, faster than real time.

``run_trials`` plays the host's part of a trial the way the scheduler does
(activator shown -> activator hit -> delay -> motion with hits resolved
against the target as it was at the hit's own time -> all down or timeout),
on a tiny analytic target (``SwingingStar``), so tests and the benchmark can
measure the rig end to end with ground truth and no display. The live
plugin (``sensors.simulated_rig``) drives the same ``RigSession`` in real time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from motorlab.api import SensorEvent, Shape
from motorlab.scheduler.rig import TargetView

from .camera_rig import NS
from .session import RigSession


class SwingingStar:
    """Five plates on a ring that swings like a pendulum once motion starts,
    plus a static activator; a hit removes a plate. Projector px."""

    def __init__(self, centre=(640.0, 330.0), ring_px=170.0, plate_radius=36.0,
                 swing_px=160.0, swing_hz=0.45, spin_rad_s=0.6, activator=(150.0, 120.0)):
        self.centre, self.ring, self.r = centre, ring_px, plate_radius
        self.swing_px, self.w, self.spin = swing_px, 2 * math.pi * swing_hz, spin_rad_s
        self.activator = activator
        self.down: dict[str, float] = {}  # plate -> trial time it went down

    def plate_xy(self, i: int, t: float) -> tuple[float, float]:
        cx = self.centre[0] + self.swing_px * math.sin(self.w * t)
        ang = self.spin * t + (i - 1) * 2 * math.pi / 5
        return cx + self.ring * math.sin(ang), self.centre[1] - self.ring * math.cos(ang)

    def shapes(self, t: float | None = None) -> list[Shape]:
        t = 0.0 if t is None else max(0.0, t)
        out = [Shape("activator", *self.activator, 40.0, active=True)]
        for i in range(1, 6):
            pid = f"plate{i}"
            out.append(Shape(pid, *self.plate_xy(i, t), self.r, active=not (pid in self.down and self.down[pid] <= t)))
        return out

    def hit_test(self, x: float, y: float, t: float) -> str | None:
        best = None
        for s in self.shapes(t):
            if s.id != "activator" and s.active and math.hypot(x - s.x, y - s.y) <= s.radius:
                best = s.id
        return best

    def finished(self) -> bool:
        return len(self.down) == 5


@dataclass
class TrialRecord:
    index: int
    t0_ns: int | None = None
    activator_hit_ns: int | None = None
    hits: list[tuple[SensorEvent, str | None]] = field(default_factory=list)  # (event, plate hit)
    truths: list[SensorEvent] = field(default_factory=list)
    events: list[SensorEvent] = field(default_factory=list)
    finished: bool = False


def run_trials(settings: dict[str, Any], n_trials: int = 1, seed: int = 0, activator_delay_s: float = 0.5,
               timeout_s: float = 8.0, iti_s: float = 0.5, step_s: float = 1.0 / 60.0,
               target_factory=SwingingStar) -> tuple[RigSession, list[TrialRecord]]:
    """Play ``n_trials`` trials on a simulated clock; every event is kept."""
    view = TargetView()  # the host's: the activator goes inactive once its hit is registered
    t = 0.0
    rig = RigSession(settings, view, seed=seed, t_start_ns=0)
    records = []

    def tick() -> list[SensorEvent]:
        now = int(round(t * NS))
        rig.on_main(now)
        rig.on_camera(now)
        return rig.drain()

    for k in range(n_trials):
        rec = TrialRecord(k)
        target = target_factory()
        view.set(target, "activator")
        t_end_act = t + timeout_s
        while rec.activator_hit_ns is None and t < t_end_act:
            for ev in tick():
                rec.events.append(ev)
                if ev.kind == "truth":
                    rec.truths.append(ev)
                if ev.kind == "hit":
                    ax, ay = target.activator
                    if math.hypot(ev.data["x"] - ax, ev.data["y"] - ay) <= 40.0:
                        rec.activator_hit_ns = ev.t_ns
            t += step_s
        if rec.activator_hit_ns is None:
            records.append(rec)
            break
        t0_ns = rec.activator_hit_ns + int(round(activator_delay_s * NS))
        view.set(target, "delay")  # the star is held still; its plates count when shot
        rec.t0_ns = t0_ns
        while t * NS < t0_ns:
            for ev in tick():
                _take(ev, rec, target, t0_ns, t)
            t += step_s
        view.set(target, "motion", t0_ns)
        rig.begin_trial(k, t0_ns)
        while t * NS < t0_ns + timeout_s * NS and not target.finished():
            for ev in tick():
                _take(ev, rec, target, t0_ns, t)
            t += step_s
        rec.finished = target.finished()
        view.set(None, "idle")
        rig.end_trial()
        t_iti = t + iti_s
        while t < t_iti:
            rec.events.extend(tick())
            t += step_s
        records.append(rec)
    return rig, records


def _take(ev: SensorEvent, rec: TrialRecord, target: SwingingStar, t0_ns: int, t_now: float) -> None:
    """Keep one event; a hit on a plate takes it down (tested against the target at the hit's
    own time, the held pose before motion start)."""
    rec.events.append(ev)
    if ev.kind == "truth":
        rec.truths.append(ev)
    if ev.kind == "hit":
        t_hit = (ev.t_ns - t0_ns) / NS
        plate = target.hit_test(ev.data["x"], ev.data["y"], t_hit)
        if plate is not None:
            # departs now; the hit itself happened at t_hit
            target.down[plate] = max(t_hit, (t_now * NS - t0_ns) / NS)
        rec.hits.append((ev, plate))
