"""One participant session (or one part of it, after --resume) from plan to log.

The runner knows the plan only as a sequence of items: a trial is an item
with ``target_params`` (``motorlab.protocol.TrialSpec``), anything else is a
screen (``Screen``: ``text``, optional ``duration_s``). Plugins are found by
name through entry points.
"""

from __future__ import annotations

import dataclasses

import json
import os
import platform as _stdlib_platform
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from .. import __version__, registry
from ..api import SensorContext, defaults
from ..clock import SessionClock
from ..display import Display, FramePacer, drop_realtime_priority, request_realtime_priority
from ..logging import schemas
from ..logging.writer import SessionLog
from .rig import Rig, TargetView
from .sensors import DEFAULT_STALL_S, SensorFailure, SensorHub
from .trial import TrialResult, TrialRunner, _sensor_list

NS = 1_000_000_000


def is_trial(item: Any) -> bool:
    return hasattr(item, "target_params")


@dataclass
class SessionConfig:
    study: str
    participant: str
    items: list[Any]
    out_path: Path
    part: int = 1
    finished: dict[int, Any] = field(default_factory=dict)  # trials done in earlier parts
    earlier_parts: list[str] = field(default_factory=list)
    seed: int = 0
    protocol_json: Any = None
    protocol_yaml: bytes | None = None
    protocol_path: str = ""
    sensors: list[tuple[str, dict[str, Any]]] | None = None  # default: the first trial's
    projector_size: tuple[int, int] = (1280, 720)
    fullscreen: bool = False
    headless: bool | None = None
    frame_rate_hz: float = 60.0
    calibration: dict[str, Any] | None = None
    stall_s: float = DEFAULT_STALL_S
    headless_screen_s: float = 0.5  # a screen waits this long when no one can press a key
    threaded_log: bool = False
    realtime: bool = True  # ask for SCHED_FIFO for the frame loop (best effort)
    session: int = 1  # session number of a multi-session study (`platform run --session N`)
    scene: dict[str, Any] | None = field(default_factory=dict)  # SceneRecorder options (protocol `scene:`); None: no scene
    lsl_markers: bool = False  # publish events as an LSL marker stream (protocol `lsl: {markers: true}`)
    lsl_wait_s: float = 0.0  # wait this long for a recorder to connect to the marker stream before the session starts
    clock: Any = None  # default: a new SessionClock; a motorlab.clock.VirtualClock runs faster than real time


def context_for(ctx: SensorContext, sensor: str, calibration: dict[str, Any] | None) -> SensorContext:
    """The context one sensor is configured with: ``calibration`` is the content of
    that sensor's own calibration file (``{plugin: {path, content}}`` from the
    protocol), or None when the protocol names none for it."""
    own = (calibration or {}).get(sensor)
    return dataclasses.replace(ctx, calibration=dict(own["content"]) if own else None)


@dataclass
class SessionResult:
    path: Path
    part: int
    trials: list[TrialResult]
    frames: int
    dropped: int
    status: str  # completed | interrupted | error
    skipped: list[int] = field(default_factory=list)
    latency: dict[str, Any] = field(default_factory=dict)  # hit_latency.HitLatency.summary()


def git_revision() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    try:
        r = subprocess.run(["git", "-C", here, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5)
        return r.stdout.strip() if r.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def items_to_run(items: list[Any], finished: set[int]) -> list[Any]:
    """Items from the first unfinished trial on (preceded by its latest screen), finished trials dropped."""
    first = next((i for i, it in enumerate(items) if is_trial(it) and int(it.index) not in finished), None)
    if first is None:
        return []
    screens_before = [i for i in range(first) if not is_trial(items[i])]
    start = screens_before[-1] if finished and screens_before else (0 if not finished else first)
    return [it for it in items[start:] if not (is_trial(it) and int(it.index) in finished)]


class SessionRunner:
    def __init__(self, cfg: SessionConfig, on_trial: Callable[[TrialResult, int, int], None] | None = None):
        self.cfg = cfg
        self.on_trial = on_trial
        self._targets: dict[str, tuple[Any, Any]] = {}

    def _target(self, name: str) -> tuple[Any, Any]:
        if name not in self._targets:
            cls = registry.load("target", name)
            self._targets[name] = (cls, cls())
        return self._targets[name]

    def _plugin_versions(self, trials: list[Any], sensors: list[tuple[str, dict]]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for kind, names in (("target", sorted({str(t.target) for t in trials})), ("sensor", sorted({n for n, _ in sensors}))):
            avail = registry.available(kind)
            for n in names:
                info = avail.get(n)
                out[f"{kind}:{n}"] = {"distribution": info.distribution if info else "?", "version": info.version if info else "?"}
        return out

    def run(self) -> SessionResult:
        cfg = self.cfg
        trials = [it for it in cfg.items if is_trial(it)]
        todo = items_to_run(cfg.items, set(cfg.finished))
        sensors = cfg.sensors if cfg.sensors is not None else (_sensor_list(trials[0]) if trials else [])
        cfg.out_path.parent.mkdir(parents=True, exist_ok=True)
        # Real-time priority before any thread exists, so that every thread (log fsync, sensors)
        # inherits it: a normal-priority thread preempted while holding the GIL would stall the
        # frame loop (measured: 3-5 % dropped frames on a loaded machine instead of ~0.1 %).
        prio = request_realtime_priority() if cfg.realtime else "normal priority (--no-realtime)"
        clock = cfg.clock if cfg.clock is not None else SessionClock()
        view = TargetView()
        ctx = SensorContext(
            clock=clock, projector_size=cfg.projector_size, seed=cfg.seed, target_view=view, trial_time_s=view.trial_time_s, calibration=cfg.calibration
        )
        hub = SensorHub(None, stall_s=cfg.stall_s, clock=clock)  # type: ignore[arg-type]  # log attached below
        display = self._open_plugins(trials, sensors, hub, ctx)
        self.headless = os.environ.get("SDL_VIDEODRIVER") == "dummy"
        log = SessionLog(cfg.out_path, threaded=cfg.threaded_log)
        hub.log = log
        results: list[TrialResult] = []
        status = "error"
        rig = None
        scene = markers = None
        try:
            markers = self._marker_outlet(clock, log)
            self._log_session_start(log, clock, trials, sensors)
            rig = Rig(clock, display, FramePacer(clock, cfg.frame_rate_hz), log, hub, view)
            if cfg.scene is not None:
                from .scene import SceneRecorder

                rig.scene = scene = SceneRecorder(log, cfg.projector_size, **cfg.scene)
            self._warm_up(rig, trials)
            hub.start()
            rig.log_line("info", "frame loop priority: " + prio)
            self._run_items(rig, todo, len(trials), results)
            status = "completed"
        except KeyboardInterrupt:
            status = "interrupted"
            raise
        except BaseException as exc:
            status = f"error: {type(exc).__name__}: {exc}"
            raise
        finally:
            if cfg.realtime:
                drop_realtime_priority()
            hub.stop()
            try:
                if scene is not None:
                    scene.close()
                log.write("/session", {"event": "end", "study": cfg.study, "participant": cfg.participant, "part": cfg.part, "reason": status}, clock.now_ns())
            finally:
                if markers is not None:
                    markers.close()
                log.close()
                if display is not None:
                    display.close()
        return SessionResult(cfg.out_path, cfg.part, results, rig.frames if rig else 0, rig.dropped if rig else 0, status,
                             latency=hub.latency.summary())

    def _open_plugins(self, trials: list[Any], sensors: list[tuple[str, dict]], hub: SensorHub, ctx: SensorContext) -> Display:
        """Targets, sensors, then the window. If one fails (unknown plugin, no camera), no empty log is
        left behind to block the next `platform run`."""
        cfg = self.cfg
        display = None
        try:
            for name in sorted({str(t.target) for t in trials}):
                self._target(name)
            for name, settings in sensors:
                hub.add(name, registry.load("sensor", name), settings, context_for(ctx, name, cfg.calibration))
            display = Display(cfg.projector_size, cfg.fullscreen, title=f"{cfg.study} - {cfg.participant}", headless=cfg.headless)
        except BaseException:
            if display is not None:
                display.close()
            if cfg.realtime:
                drop_realtime_priority()
            raise
        return display

    def _marker_outlet(self, clock: Any, log: SessionLog) -> Any:
        """The LSL marker stream (protocol ``lsl: {markers: true}``), or None."""
        cfg = self.cfg
        if not cfg.lsl_markers:
            return None
        from ..lsl.markers import MarkerOutlet

        markers = MarkerOutlet(cfg.study, clock, log)  # taps the log: it publishes what is logged from here on
        if cfg.lsl_wait_s > 0 and not markers.wait_for_recorder(cfg.lsl_wait_s):
            log.log_line("warning", f"no LSL recorder connected to the marker stream within {cfg.lsl_wait_s:g} s; "
                         "publishing anyway", clock.now_ns(), clock.wall_time_of_zero_ns + clock.now_ns(), name="motorlab.lsl")
        return markers

    def _log_session_start(self, log: SessionLog, clock: Any, trials: list[Any], sensors: list[tuple[str, dict]]) -> None:
        """Session and protocol metadata, the protocol file, the /session start (or resume) message."""
        cfg = self.cfg
        log.metadata(
            schemas.METADATA_SESSION,
            {
                "study": cfg.study,
                "participant": cfg.participant,
                "session": str(cfg.session),
                "part": str(cfg.part),
                "earlier_parts": cfg.earlier_parts,
                "seeds": {"session": cfg.seed},
                "trial_seeds": [[int(t.index), str(t.key), int(t.seed)] for t in trials],
                "wall_time_of_zero_ns": str(clock.wall_time_of_zero_ns),
                "software_version": __version__,
                "python": sys.version.split()[0],
                "host": _stdlib_platform.node(),
                "plugin_versions": self._plugin_versions(trials, sensors),
                "git_revision": git_revision(),
                "calibration": cfg.calibration,
                "frame_rate_hz": cfg.frame_rate_hz,
                "projector_size": list(cfg.projector_size),
            },
        )
        if cfg.protocol_json is not None:
            import hashlib

            log.metadata(
                schemas.METADATA_PROTOCOL,
                {
                    "resolved": json.dumps(cfg.protocol_json, default=str),
                    "path": cfg.protocol_path,
                    "sha256": hashlib.sha256(cfg.protocol_yaml or b"").hexdigest(),
                },
            )
        if cfg.protocol_yaml is not None:
            log.attach(schemas.ATTACHMENT_PROTOCOL_YAML, "application/yaml", cfg.protocol_yaml, clock.now_ns())
        log.write(
            "/session",
            {
                "event": "start" if cfg.part == 1 else "resume",
                "study": cfg.study,
                "participant": cfg.participant,
                "part": cfg.part,
                "planned_trials": len(trials),
                "finished_trials": sorted(int(i) for i in cfg.finished),
            },
            clock.now_ns(),
        )
        log.checkpoint()

    def _run_items(self, rig: Rig, todo: list[Any], planned: int, results: list[TrialResult]) -> None:
        done = len(self.cfg.finished)
        for item in todo:
            if not is_trial(item):
                self._screen(rig, item)
                continue
            # A trial that was not started (no activator hit in time) is tried again,
            # at most activator_repeats more times, then the session goes on without it.
            for attempt in range(int(getattr(item, "activator_repeats", 0)) + 1):
                res = self._trial(rig, item)
                results.append(res)
                if self.on_trial:
                    self.on_trial(res, done + 1, planned)
                self._blank(rig, float(item.iti_s), int(item.index))
                if res.status != "not_started":
                    break
            done += 1

    def _warm_up(self, rig: Rig, trials: list[Any]) -> None:
        """Exercise each target once before the clock matters: first calls may compile (numba) or load assets.

        Measured: the first Death Star step took ~0.5 s, a burst of dropped frames in trial 1 otherwise.
        """
        seen: set[str] = set()
        for spec in trials:
            name = str(spec.target)
            if name in seen:
                continue
            seen.add(name)
            cls, tg = self._target(name)
            a = time.perf_counter()
            tg.reset({**defaults(getattr(cls, "parameters", ())), **dict(spec.target_params or {})}, int(spec.seed))
            for k in (1, 2, 3):
                tg.step(k / 60.0)
            tg.shapes(1 / 60.0)
            tg.hit_test(0.0, 0.0, 1 / 60.0)
            tg.render(rig.display.surface, 3 / 60.0)
            rig.display.clear()
            rig.log_line("info", f"target {name!r} warmed up in {time.perf_counter() - a:.3f} s")

    def _trial(self, rig: Rig, spec: Any) -> TrialResult:
        name = str(spec.target)
        cls, target = self._target(name)
        params = {**defaults(getattr(cls, "parameters", ())), **dict(spec.target_params or {})}
        return TrialRunner(rig, target, spec, name, params).run()

    def _poll_between_trials(self, rig: Rig) -> list[Any]:
        """Poll outside a trial: a failing sensor is logged and restarted, never fatal."""
        try:
            return rig.hub.poll()
        except SensorFailure as exc:
            rig.log_line("error", f"{exc} (between trials); restarting it")
            try:
                rig.hub.restart(exc.sensor)
            except Exception as exc2:
                rig.log_line("error", f"restarting sensor {exc.sensor!r} failed: {type(exc2).__name__}: {exc2}")
            return []

    def _blank(self, rig: Rig, seconds: float, trial_index: int | None) -> None:
        """Inter-trial interval: a blank screen, sensors still polled and logged."""
        end = rig.clock.now_ns() + int(seconds * NS)

        def prepare(deadline: int) -> None:
            self._poll_between_trials(rig)
            rig.display.clear()

        while rig.pacer.next_deadline() < end:
            rig.frame(prepare, None)

    def _screen(self, rig: Rig, screen: Any) -> None:
        """Instruction/break screen: until a key or any sensor hit, or its duration; headless: briefly."""
        text = str(getattr(screen, "text", "") or "")
        kind = str(getattr(screen, "kind", "screen") or "screen")
        duration = getattr(screen, "duration_s", None)
        wait_for_hit = bool(getattr(screen, "wait_for_hit", duration is None))
        if duration is None and self.headless:
            duration = self.cfg.headless_screen_s
        rig.log_line("info", f"{kind} screen: {text[:200]}")
        start = rig.clock.now_ns()
        keys0 = rig.key_presses
        advanced = False

        def prepare(deadline: int) -> None:
            nonlocal advanced
            if any(ev.kind == "hit" for _, ev in self._poll_between_trials(rig)) and wait_for_hit:
                advanced = True
            rig.display.clear()
            rig.display.text(text)

        while not advanced:
            rig.frame(prepare, None)
            if rig.key_presses > keys0:
                advanced = True
            if duration is not None and rig.clock.now_ns() - start >= float(duration) * NS:
                advanced = True
