"""Conformance checks a plugin author runs on their own plugin (cf. Gymnasium's ``check_env``).

    from motorlab.checks import check_target, check_sensor
    check_target(MyTarget)            # raises PluginCheckError naming the plugin and the problem
    check_sensor(MySensor, seconds=1)

Each returns a ``CheckReport`` (what was checked, warnings) when the plugin
conforms. The checks exercise the plugin the way the runtime does: reset with
declared defaults, step at 60 Hz, query shapes and hits at past times, apply
hits, render to a pygame surface; for sensors, configure/start/poll/stop on a
session clock.
"""

from __future__ import annotations

import json
import math
import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from .api import Param, Sensor, SensorContext, SensorEvent, SensorHealth, Shape, Target, defaults
from .clock import SessionClock
from .errors import PluginError

PARAM_KINDS = ("float", "int", "bool", "str", "choice", "path", "floats")


class PluginCheckError(PluginError):
    """A plugin does not honour the motorlab plugin API."""


@dataclass
class CheckReport:
    plugin: str
    passed: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def ok(self, what: str) -> None:
        self.passed.append(what)


def _fail(kind: str, name: str, msg: str) -> PluginCheckError:
    return PluginCheckError(f"{kind} plugin {name!r}: {msg}")


def _as_class(obj: Any, base: type) -> type:
    return obj if isinstance(obj, type) else type(obj)


def _check_params(kind: str, name: str, params: Any, attr: str, report: CheckReport) -> None:
    if not isinstance(params, (tuple, list)):
        raise _fail(kind, name, f"{attr} must be a tuple of motorlab.api.Param, got {type(params).__name__}")
    seen = set()
    for p in params:
        if not isinstance(p, Param):
            raise _fail(kind, name, f"{attr} holds {p!r}, which is not a motorlab.api.Param")
        if not p.name.isidentifier():
            raise _fail(kind, name, f"{attr}: parameter name {p.name!r} is not an identifier (letters, digits, _)")
        if p.name in seen:
            raise _fail(kind, name, f"{attr}: parameter {p.name!r} is declared twice")
        seen.add(p.name)
        if p.kind not in PARAM_KINDS:
            raise _fail(kind, name, f"{attr}: parameter {p.name!r} has kind {p.kind!r}; valid kinds: {', '.join(PARAM_KINDS)}")
        if p.low is not None and p.high is not None and p.low > p.high:
            raise _fail(kind, name, f"{attr}: parameter {p.name!r} has low {p.low} > high {p.high}")
        if p.kind == "choice" and not p.choices:
            raise _fail(kind, name, f"{attr}: choice parameter {p.name!r} declares no choices")
        bad = p.check(p.default)
        if bad is not None:
            raise _fail(kind, name, f"{attr}: the default of {p.name!r} ({p.default!r}) is {bad}; valid: {p.describe_valid()}")
    report.ok(f"{len(seen)} declared {attr} well formed, defaults valid")


def _json(kind: str, name: str, what: str, value: Any) -> str:
    try:
        return json.dumps(value, sort_keys=True, allow_nan=False)
    except ValueError as exc:
        raise _fail(kind, name, f"{what} contains NaN or infinity ({exc}); the simulation diverged or a value is undefined") from exc
    except TypeError as exc:
        raise _fail(kind, name, f"{what} is not JSON-serialisable ({exc}); return plain dict/list/str/int/float/bool/None") from exc


def _shapes(name: str, target: Target, t: float | None, when: str) -> list[Shape]:
    shapes = target.shapes(t) if t is not None else target.shapes()
    if not isinstance(shapes, list) or not all(isinstance(s, Shape) for s in shapes):
        raise _fail("target", name, f"shapes({when}) must return a list of motorlab.api.Shape, got {shapes!r:.100}")
    ids = [s.id for s in shapes]
    if len(set(ids)) != len(ids):
        raise _fail("target", name, f"shapes({when}) has duplicate ids: {ids}")
    for s in shapes:
        if not all(math.isfinite(v) for v in (s.x, s.y, s.radius)):
            raise _fail("target", name, f"shapes({when}): {s.id!r} has a non-finite position or radius ({s.x}, {s.y}, r={s.radius}); NaN means the simulation diverged")
        if s.radius <= 0:
            raise _fail("target", name, f"shapes({when}): {s.id!r} has radius {s.radius}; must be > 0")
    return shapes


def check_target(target: Any, params: dict[str, Any] | None = None, seed: int = 0, seconds: float = 2.0, rate_hz: float = 60.0,
                 surface_size: tuple[int, int] = (1280, 720), history_tol_px: float = 0.5) -> CheckReport:
    """Check a Target class (or instance) against the API; raise PluginCheckError on the first problem."""
    cls = _as_class(target, Target)
    name = str(getattr(cls, "name", cls.__name__))
    rep = CheckReport(name)
    if not issubclass(cls, Target):
        raise _fail("target", name, f"{cls.__module__}.{cls.__qualname__} does not subclass motorlab.api.Target")
    for attr in ("name", "version"):
        if not isinstance(getattr(cls, attr, None), str) or not getattr(cls, attr):
            raise _fail("target", name, f"class attribute {attr!r} must be a non-empty string")
    _check_params("target", name, getattr(cls, "parameters", None), "parameters", rep)
    p = {**defaults(cls.parameters), **(params or {})}
    for k, v in (params or {}).items():
        decl = {q.name: q for q in cls.parameters}.get(k)
        if decl is None:
            raise _fail("target", name, f"check parameter {k!r} is not declared; declared: {', '.join(sorted(defaults(cls.parameters)))}")

    def fresh() -> Target:
        try:
            return cls()
        except Exception as exc:
            raise _fail("target", name, f"cannot be constructed without arguments: {type(exc).__name__}: {exc}") from exc

    times = [i / rate_hz for i in range(int(seconds * rate_hz) + 1)]
    runs = []
    for _ in range(2):  # determinism: two fresh instances, same seed
        tg = fresh()
        tg.reset(dict(p), seed)
        states = [_json("target", name, "state() after reset", tg.state())]
        for t in times[1:]:
            tg.step(t)
            states.append(_json("target", name, f"state() at t={t:.3f}", tg.state()))
            _shapes(name, tg, None, f"t={t:.3f}")
        runs.append(states)
    if runs[0] != runs[1]:
        i = next(i for i, (a, b) in enumerate(zip(*runs)) if a != b)
        raise _fail("target", name, f"not deterministic: two runs with seed {seed} differ at step {i} (t={times[i]:.3f}): {runs[0][i][:80]} vs {runs[1][i][:80]}")
    rep.ok(f"reset/step/state JSON-serialisable, finite and deterministic over {len(times)} steps")
    schema = getattr(cls, "state_schema", None)
    if schema:
        try:
            import jsonschema

            jsonschema.validate(json.loads(runs[0][-1]), schema)
            rep.ok("state() matches state_schema")
        except ImportError:
            rep.warnings.append("jsonschema not installed: state_schema not checked")
        except Exception as exc:
            raise _fail("target", name, f"state() does not match its state_schema: {str(exc).splitlines()[0]}") from exc

    # Geometry now and in the past.
    tg = fresh()
    tg.reset(dict(p), seed)
    rest = _shapes(name, tg, 0.0, "t=0")
    if not any(s.active for s in rest):
        raise _fail("target", name, "no active shape at rest: nothing can be hit")
    if not any(s.id == "activator" for s in rest):
        rep.warnings.append("no 'activator' shape at rest: the runtime starts a trial on a hit on any element")
    t_past = times[len(times) // 2]
    past = None
    for t in times[1:]:
        tg.step(t)
        if t == t_past:
            past = _shapes(name, tg, None, f"t={t:.3f}")
    assert past is not None
    later = _shapes(name, tg, t_past, f"t={t_past:.3f} queried at t={times[-1]:.3f}")
    by_id = {s.id: s for s in later}
    for s in past:
        q = by_id.get(s.id)
        if q is None or math.hypot(q.x - s.x, q.y - s.y) > history_tol_px or q.active != s.active:
            raise _fail("target", name, f"shapes({t_past:.3f}) asked later does not give where {s.id!r} was at that time "
                        f"(then ({s.x:.2f}, {s.y:.2f}) active={s.active}, recalled {q}); keep a history for past-time queries")
    rep.ok(f"shapes at a past time (t={t_past:.3f}) recalled within {history_tol_px} px")
    for s in past:
        if not s.active:
            continue
        r = tg.hit_test(s.x, s.y, t_past)
        if r.target_id != s.id or not (r.miss_distance_px <= 0):
            raise _fail("target", name, f"hit_test at the centre of {s.id!r} at t={t_past:.3f} gave target_id={r.target_id!r}, "
                        f"miss_distance_px={r.miss_distance_px}; expected {s.id!r} with miss distance <= 0")
    far = tg.hit_test(-1e6, -1e6, t_past)
    if far.target_id is not None:
        raise _fail("target", name, f"hit_test far outside the screen hit {far.target_id!r}; expected a miss (target_id None)")
    rep.ok("hit_test hits every active shape at its centre (past time) and misses far away")

    # Hits: knock every element down; "all down" must become true.
    now = times[-1]
    for s in _shapes(name, tg, now, f"t={now:.3f}"):
        if s.active and s.id != "activator":
            tg.apply_hit(s.id, now)
    t = now
    for _ in range(int(3 * rate_hz)):
        t += 1 / rate_hz
        tg.step(t)
        _json("target", name, f"state() after hits at t={t:.3f}", tg.state())
        if tg.finished():
            break
    if not isinstance(tg.finished(), bool):
        raise _fail("target", name, f"finished() must return a bool, got {tg.finished()!r}")
    if not tg.finished():
        raise _fail("target", name, "finished() stays False for 3 s after every element was hit; the 'all_down' end condition could never end a trial")
    rep.ok("apply_hit on every element makes finished() true")

    # Rendering.
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # a conformance report, not pygame's banner
    import pygame

    surf = pygame.Surface(surface_size)
    tg2 = fresh()
    tg2.reset(dict(p), seed)
    tg2.step(times[1])
    surf.fill((0, 0, 0))
    try:
        tg2.render(surf, times[1])
    except Exception as exc:
        raise _fail("target", name, f"render(surface, t) failed: {type(exc).__name__}: {exc}") from exc
    if not pygame.surfarray.array3d(surf).any():
        rep.warnings.append("render() drew nothing visible on a black surface")
    else:
        rep.ok(f"render() draws on a {surface_size[0]}x{surface_size[1]} pygame Surface")
    return rep


class _StaticView:
    def __init__(self, size: tuple[int, int]):
        w, h = size
        self.shapes = [Shape("activator", w * 0.2, h * 0.5, 30.0), Shape("plate1", w * 0.6, h * 0.5, 30.0)]

    def __call__(self, t_s: float | None = None) -> list[Shape]:
        return list(self.shapes)


def check_sensor(sensor: Any, settings: dict[str, Any] | None = None, seconds: float = 1.0, poll_hz: float = 100.0,
                 max_poll_s: float = 0.005, context: SensorContext | None = None) -> CheckReport:
    """Check a Sensor class (or instance): configure/start/poll/stop/health on the session clock."""
    cls = _as_class(sensor, Sensor)
    name = str(getattr(cls, "name", cls.__name__))
    rep = CheckReport(name)
    if not issubclass(cls, Sensor):
        raise _fail("sensor", name, f"{cls.__module__}.{cls.__qualname__} does not subclass motorlab.api.Sensor")
    for attr in ("name", "version"):
        if not isinstance(getattr(cls, attr, None), str) or not getattr(cls, attr):
            raise _fail("sensor", name, f"class attribute {attr!r} must be a non-empty string")
    _check_params("sensor", name, getattr(cls, "settings", None), "settings", rep)
    inst = sensor if not isinstance(sensor, type) else cls()
    clock = context.clock if context is not None else SessionClock()
    if context is None:
        view = _StaticView((1280, 720))
        t0 = clock.now_ns()
        context = SensorContext(clock=clock, target_view=view, trial_time_s=lambda t_ns: (t_ns - t0) / 1e9)
    inst.configure({**defaults(cls.settings), **(settings or {})}, context)
    threads_before = set(threading.enumerate())
    start_ns = clock.now_ns()
    inst.start()
    inst.begin_trial(0, clock.now_ns())
    events: list[SensorEvent] = []
    worst_poll = 0.0
    last_by_kind: dict[str, int] = {}
    frames_seen: list[int] = []
    try:
        end = time.perf_counter() + seconds
        while time.perf_counter() < end:
            a = time.perf_counter()
            got = inst.poll()
            worst_poll = max(worst_poll, time.perf_counter() - a)
            now = clock.now_ns()
            if not isinstance(got, list):
                raise _fail("sensor", name, f"poll() must return a list of SensorEvent, got {type(got).__name__}")
            for ev in got:
                if not isinstance(ev, SensorEvent):
                    raise _fail("sensor", name, f"poll() returned {ev!r:.80}, not a motorlab.api.SensorEvent")
                if not isinstance(ev.t_ns, int) or isinstance(ev.t_ns, bool):
                    raise _fail("sensor", name, f"event {ev.kind!r}: t_ns must be an int (session-clock ns), got {ev.t_ns!r}")
                if ev.t_ns > now or ev.t_ns < start_ns - 10 * 10**9:
                    raise _fail("sensor", name, f"event {ev.kind!r}: t_ns={ev.t_ns} is not on the session clock (now {now}, started {start_ns}); "
                                "use context.clock.now_ns() or clock.to_ns(perf_counter_ns)")
                if ev.t_arrival_ns is not None and not (ev.t_ns - 10**6 <= ev.t_arrival_ns <= now):
                    raise _fail("sensor", name, f"event {ev.kind!r}: t_arrival_ns={ev.t_arrival_ns} must lie between t_ns={ev.t_ns} and now ({now})")
                order = ev.t_arrival_ns if ev.t_arrival_ns is not None else ev.t_ns
                if order < last_by_kind.get(ev.kind, -(2**62)):
                    raise _fail("sensor", name, f"{ev.kind!r} events go back in time ({order} after {last_by_kind[ev.kind]}); poll() must return events oldest first")
                last_by_kind[ev.kind] = order
                _json("sensor", name, f"event {ev.kind!r} data", ev.data)
            events.extend(got)
            h = inst.health()
            if not isinstance(h, SensorHealth):
                raise _fail("sensor", name, f"health() must return motorlab.api.SensorHealth, got {type(h).__name__}")
            if h.last_frame_ns is not None:
                if not (start_ns - 10 * 10**9 <= h.last_frame_ns <= clock.now_ns()):
                    raise _fail("sensor", name, f"health().last_frame_ns={h.last_frame_ns} is not a session-clock time (now {clock.now_ns()})")
                frames_seen.append(h.last_frame_ns)
            time.sleep(1.0 / poll_hz)
    finally:
        inst.end_trial()
        a = time.perf_counter()
        inst.stop()
        stop_s = time.perf_counter() - a
    if worst_poll > max_poll_s:
        raise _fail("sensor", name, f"poll() took {worst_poll * 1e3:.1f} ms; it must not block (limit {max_poll_s * 1e3:.0f} ms)")
    rep.ok(f"poll() never blocked (worst {worst_poll * 1e3:.2f} ms), {len(events)} events, timestamps on the session clock, oldest first")
    if stop_s > 2.0:
        raise _fail("sensor", name, f"stop() took {stop_s:.1f} s; it must return within 2 s")
    time.sleep(0.05)
    left = [t for t in set(threading.enumerate()) - threads_before if t.is_alive()]
    if left:
        raise _fail("sensor", name, f"threads still running after stop(): {', '.join(t.name for t in left)}")
    rep.ok("stop() returned promptly and left no threads running")
    if frames_seen:
        if frames_seen[-1] <= frames_seen[0] and seconds >= 0.5:
            raise _fail("sensor", name, "health().last_frame_ns never advanced while running; the runtime would abort every trial as a stall")
        rep.ok("health().last_frame_ns advances while running")
    else:
        rep.warnings.append("health().last_frame_ns is None: the runtime cannot detect a stall of this sensor")
    return rep
