"""``check_sensor``: a sensor plugin run on a session clock once, then judged by small named checks.

The ``session`` check configures, starts, polls for a while and stops the
sensor, recording what it saw; the others judge that recording: events,
timestamps, order, event_data, poll_nonblocking, health, stop, stall_detection.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, field
from typing import Any

from ..api import Param, Sensor, SensorContext, SensorEvent, SensorHealth, Shape, defaults
from ..clock import SessionClock
from .runner import (Check, CheckFailed, CheckReport, check_declared_params, check_identity, declared_class,
                     run_checks, to_json)

_CLOCK_SLACK_NS = 10 * 10**9  # events may predate start() by this much (a device's buffered frames)


class _StaticView:
    def __init__(self, size: tuple[int, int]):
        w, h = size
        self.shapes = [Shape("activator", w * 0.2, h * 0.5, 30.0), Shape("plate1", w * 0.6, h * 0.5, 30.0)]

    def __call__(self, t_s: float | None = None) -> list[Shape]:
        return list(self.shapes)


@dataclass
class Poll:
    seconds: float  # how long poll() took
    now_ns: int  # session time right after it returned
    got: Any  # what it returned
    health: Any  # health() right after


@dataclass
class SensorCheck:
    cls: type
    instance: Sensor | None
    settings: dict[str, Any]
    given: dict[str, Any]
    seconds: float
    poll_hz: float
    max_poll_s: float
    context: SensorContext | None
    report: CheckReport
    polls: list[Poll] = field(default_factory=list)
    start_ns: int = 0
    stop_s: float = 0.0
    threads_left: list[str] = field(default_factory=list)

    def events(self) -> list[tuple[Poll, SensorEvent]]:
        return [(p, ev) for p in self.polls if isinstance(p.got, list) for ev in p.got if isinstance(ev, SensorEvent)]


def _context(c: SensorCheck) -> SensorContext:
    if c.context is not None:
        return c.context
    clock = SessionClock()
    t0 = clock.now_ns()
    return SensorContext(clock=clock, target_view=_StaticView((1280, 720)), trial_time_s=lambda t_ns: (t_ns - t0) / 1e9)


def check_session(c: SensorCheck) -> str:
    """configure, start, begin_trial, poll at poll_hz for ``seconds``, end_trial, stop: recorded."""
    inst = c.instance if c.instance is not None else c.cls()
    ctx = _context(c)
    inst.configure(dict(c.settings), ctx)
    threads_before = set(threading.enumerate())
    c.start_ns = ctx.clock.now_ns()
    inst.start()
    try:
        inst.begin_trial(0, ctx.clock.now_ns())
        end = time.perf_counter() + c.seconds
        while time.perf_counter() < end:
            a = time.perf_counter()
            got = inst.poll()
            took = time.perf_counter() - a
            c.polls.append(Poll(took, ctx.clock.now_ns(), got, inst.health()))
            time.sleep(1.0 / c.poll_hz)
    finally:
        inst.end_trial()
        a = time.perf_counter()
        inst.stop()
        c.stop_s = time.perf_counter() - a
    time.sleep(0.05)
    c.threads_left = [t.name for t in set(threading.enumerate()) - threads_before if t.is_alive()]
    return f"configure/start/poll/stop ran for {c.seconds:g} s ({len(c.polls)} polls)"


def check_events(c: SensorCheck) -> str:
    for p in c.polls:
        if not isinstance(p.got, list):
            raise CheckFailed(f"poll() must return a list of SensorEvent, got {type(p.got).__name__}")
        for ev in p.got:
            if not isinstance(ev, SensorEvent):
                raise CheckFailed(f"poll() returned {ev!r:.80}, not a motorlab.api.SensorEvent")
    return f"poll() returned lists of SensorEvent ({len(c.events())} events)"


def check_timestamps(c: SensorCheck) -> str:
    for p, ev in c.events():
        if not isinstance(ev.t_ns, int) or isinstance(ev.t_ns, bool):
            raise CheckFailed(f"event {ev.kind!r}: t_ns must be an int (session-clock ns), got {ev.t_ns!r}")
        if ev.t_ns > p.now_ns or ev.t_ns < c.start_ns - _CLOCK_SLACK_NS:
            raise CheckFailed(f"event {ev.kind!r}: t_ns={ev.t_ns} is not on the session clock (now {p.now_ns}, started "
                              f"{c.start_ns}); use context.clock.now_ns() or clock.to_ns(perf_counter_ns)")
        if ev.t_arrival_ns is not None and not (ev.t_ns - 10**6 <= ev.t_arrival_ns <= p.now_ns):
            raise CheckFailed(f"event {ev.kind!r}: t_arrival_ns={ev.t_arrival_ns} must lie between t_ns={ev.t_ns} "
                              f"and now ({p.now_ns})")
    return "event timestamps on the session clock"


def check_order(c: SensorCheck) -> str:
    last_by_kind: dict[str, int] = {}
    for _, ev in c.events():
        order = ev.t_arrival_ns if ev.t_arrival_ns is not None else ev.t_ns
        if order < last_by_kind.get(ev.kind, -(2**62)):
            raise CheckFailed(f"{ev.kind!r} events go back in time ({order} after {last_by_kind[ev.kind]}); "
                              "poll() must return events oldest first")
        last_by_kind[ev.kind] = order
    return "events of each kind oldest first"


def check_event_data(c: SensorCheck) -> str:
    for _, ev in c.events():
        to_json(f"event {ev.kind!r} data", ev.data)
    return "event data JSON-serialisable"


def check_poll_nonblocking(c: SensorCheck) -> str:
    worst = max((p.seconds for p in c.polls), default=0.0)
    if worst > c.max_poll_s:
        raise CheckFailed(f"poll() took {worst * 1e3:.1f} ms; it must not block (limit {c.max_poll_s * 1e3:.0f} ms)")
    return (f"poll() never blocked (worst {worst * 1e3:.2f} ms), {len(c.events())} events, timestamps on the "
            "session clock, oldest first")


def check_health(c: SensorCheck) -> str:
    for p in c.polls:
        h = p.health
        if not isinstance(h, SensorHealth):
            raise CheckFailed(f"health() must return motorlab.api.SensorHealth, got {type(h).__name__}")
        if h.last_frame_ns is not None and not (c.start_ns - _CLOCK_SLACK_NS <= h.last_frame_ns <= p.now_ns):
            raise CheckFailed(f"health().last_frame_ns={h.last_frame_ns} is not a session-clock time (now {p.now_ns})")
    return "health() returns SensorHealth on the session clock"


def check_stop(c: SensorCheck) -> str:
    problems = []
    if c.stop_s > 2.0:
        problems.append(f"stop() took {c.stop_s:.1f} s; it must return within 2 s")
    if c.threads_left:
        problems.append(f"threads still running after stop(): {', '.join(c.threads_left)}")
    if problems:
        raise CheckFailed("; ".join(problems))
    return "stop() returned promptly and left no threads running"


def check_stall_detection(c: SensorCheck) -> str:
    frames = [p.health.last_frame_ns for p in c.polls if isinstance(p.health, SensorHealth) and p.health.last_frame_ns is not None]
    if not frames:
        c.report.warnings.append("health().last_frame_ns is None: the runtime cannot detect a stall of this sensor")
        return "health().last_frame_ns not reported (no stall detection)"
    if frames[-1] <= frames[0] and c.seconds >= 0.5:
        raise CheckFailed("health().last_frame_ns never advanced while running; the runtime would abort every trial as a stall")
    return "health().last_frame_ns advances while running"


_RAN = ("session",)
SENSOR_CHECKS = (
    Check("declaration", lambda c: check_identity(c.cls, Sensor)),
    Check("settings", lambda c: check_declared_params(getattr(c.cls, "settings", None), "settings", c.given)),
    Check("session", check_session, needs=("settings",)),
    Check("events", check_events, needs=_RAN),
    Check("timestamps", check_timestamps, needs=_RAN),
    Check("order", check_order, needs=_RAN),
    Check("event_data", check_event_data, needs=_RAN),
    Check("poll_nonblocking", check_poll_nonblocking, needs=_RAN),
    Check("health", check_health, needs=_RAN),
    Check("stop", check_stop, needs=_RAN),
    Check("stall_detection", check_stall_detection, needs=_RAN),
)


def check_sensor(sensor: Any, settings: dict[str, Any] | None = None, seconds: float = 1.0, poll_hz: float = 100.0,
                 max_poll_s: float = 0.005, context: SensorContext | None = None,
                 raise_on_failure: bool = True) -> CheckReport:
    """Run every named sensor check on a Sensor class or instance and report them together.

    Raises PluginCheckError (its ``report`` holds every finding) when any check failed,
    unless ``raise_on_failure`` is False.
    """
    cls = declared_class(sensor)
    rep = CheckReport(str(getattr(cls, "name", cls.__name__)), kind="sensor")
    declared = getattr(cls, "settings", ())
    valid = [q for q in declared if isinstance(q, Param)] if isinstance(declared, (tuple, list)) else []
    ctx = SensorCheck(cls, None if isinstance(sensor, type) else sensor, {**defaults(valid), **(settings or {})},
                      dict(settings or {}), seconds, poll_hz, max_poll_s, context, rep)
    return run_checks(SENSOR_CHECKS, ctx, rep, raise_on_failure)
