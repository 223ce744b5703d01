"""One trial's state machine.

prepare (reset the target, log parameters) -> activator (shown until a hit
on the target's "activator" element, at most ``activator_timeout_s``: else
the trial is ``not_started``) -> delay (activator delay; the activator is
gone from the screen and from what sensors see, the feedback that the hit
counted; the target is held in its pose at trial time 0 and hits on its
elements count, with negative trial times) -> motion (``target.step(t)`` every frame; hits resolved against the
past) -> end (all elements down, or timeout) or aborted (a sensor stalled)
-> inter-trial interval. Trial time 0 is the activator hit's own time plus
the delay, so the target's motion is locked to the shot, not to when the
host heard of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..api import SensorEvent, Target
from ..protocol.models import DEFAULT_ACTIVATOR_TIMEOUT_S  # for specs built in code without one
from .hits import ACTIVATOR_ID, resolve_hit
from .rig import Rig
from .sensors import SensorFailure

NS = 1_000_000_000


@dataclass
class TrialResult:
    index: int
    key: str
    status: str  # "end" | "aborted" | "not_started"
    outcome: dict[str, Any] = field(default_factory=dict)
    reason: str = ""
    spec: Any = None


class TrialAborted(Exception):
    pass


class ActivatorTimeout(Exception):
    """No activator hit within the trial's activator_timeout_s."""


def first_nonfinite(obj: Any, path: str = "state") -> str | None:
    """Path of the first NaN/inf number in a state snapshot, or None (divergence detection)."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else path
    if isinstance(obj, dict):
        for k, v in obj.items():
            bad = first_nonfinite(v, f"{path}.{k}")
            if bad:
                return bad
    elif isinstance(obj, (list, tuple)):
        for i, v in enumerate(obj):
            bad = first_nonfinite(v, f"{path}[{i}]")
            if bad:
                return bad
    return None


def _condition_name(spec: Any) -> str:
    c = getattr(spec, "condition", "")
    return str(getattr(c, "name", c) or "")


def trial_fields(spec: Any) -> dict[str, Any]:
    """The identifying fields every /trial event carries."""
    return {
        "trial_index": int(spec.index),
        "trial_key": str(spec.key),
        "participant": str(spec.participant),
        "block": str(getattr(spec, "block", "")),
        "block_index": int(getattr(spec, "block_index", 0)),
        "condition": _condition_name(spec),
        "practice": bool(getattr(spec, "practice", False)),
        "repetition": int(getattr(spec, "repetition", 0)),
        "seed": int(spec.seed),
    }


class TrialRunner:
    def __init__(self, rig: Rig, target: Target, spec: Any, target_name: str, params: dict[str, Any]):
        self.rig, self.target, self.spec = rig, target, spec
        self.target_name, self.params = target_name, params
        self.fields = trial_fields(spec)
        self.index = int(spec.index)
        self.hits = 0
        self.misses = 0
        self.first_hit_s: float | None = None
        self.elements_down: list[str] = []

    # -- helpers -------------------------------------------------------------
    def _event(self, event: str, t_ns: int, **extra: Any) -> None:
        self.rig.log.write("/trial", {**self.fields, "event": event, "t_ns": int(t_ns), **extra}, self.rig.clock.now_ns())

    def _check_stall(self, now_ns: int) -> None:
        stall = self.rig.hub.stalled(now_ns)
        if stall is not None:
            self.stalled_sensor = stall[0]
            raise TrialAborted(stall[1])

    def _hits(self, events: list[tuple[str, SensorEvent]], phase: str, t0_ns: int | None,
              frame_t: float | None = None) -> list[tuple[str, SensorEvent, Any]]:
        """Resolve each hit event once, against the target at the hit's own time. With
        ``frame_t`` (motion), apply the ones that count now, the target standing at trial
        time ``frame_t``: the first frame the hit may still change; log what it did."""
        out = []
        now = self.rig.clock.now_ns()
        for name, ev in events:
            if ev.kind != "hit" or "x" not in ev.data or "y" not in ev.data:
                continue
            with self.rig.view.lock:
                r = resolve_hit(self.target, ev, sensor=name, trial_index=self.index, phase=phase, t0_ns=t0_ns, now_ns=now)
                if frame_t is not None:
                    r.message.update(self._apply_one(r, frame_t))
            self.rig.log.write("/hits", r.message, now)
            self.rig.hub.latency.add_hit(r.message)
            out.append((name, ev, r))
        return out

    def _draw(self, t: float) -> None:
        d = self.rig.display
        d.clear()
        with self.rig.view.lock:
            self.target.render(d.surface, t)

    # -- phases ----------------------------------------------------------------
    def run(self) -> TrialResult:
        rig, spec = self.rig, self.spec
        self.stalled_sensor: str | None = None
        rig.hub.trial_index = self.index
        with rig.view.lock:
            self.target.reset(dict(self.params), int(spec.seed))
        self._event(
            "prepare",
            rig.clock.now_ns(),
            params={
                "target": self.target_name,
                "target_version": str(getattr(type(self.target), "version", "?")),
                "target_params": self.params,
                "activator_delay_s": float(spec.activator_delay_s),
                "activator_timeout_s": float(getattr(spec, "activator_timeout_s", DEFAULT_ACTIVATOR_TIMEOUT_S)),
                "timeout_s": float(spec.timeout_s),
                "iti_s": float(spec.iti_s),
                "end_condition": str(spec.end_condition),
                "sensors": [{"name": n, "settings": s} for n, s in _sensor_list(spec)],
            },
        )
        rig.hub.watch_from(rig.clock.now_ns())
        try:
            t0_ns = self._activator_and_delay()
            outcome = self._motion(t0_ns)
        except ActivatorTimeout as exc:
            return self._not_started(str(exc))
        except TrialAborted as exc:
            return self._abort(str(exc))
        except SensorFailure as exc:
            self.stalled_sensor = exc.sensor  # restart it like a stalled one
            return self._abort(str(exc))
        finally:
            rig.view.set(None, "idle")
        end_ns = rig.clock.now_ns()
        self._event("end", end_ns, outcome=outcome)
        rig.log.checkpoint()  # a finished trial is never lost
        rig.hub.end_trial()
        rig.hub.trial_index = None
        return TrialResult(self.index, str(spec.key), "end", outcome, spec=spec)

    def _not_started(self, reason: str) -> TrialResult:
        """Recorded with its reason; not finished, so --resume (or a repeat) runs it again."""
        return self._stopped("not_started", "warning", "not started", reason)

    def _abort(self, reason: str) -> TrialResult:
        result = self._stopped("aborted", "error", "aborted", reason)
        rig = self.rig
        if self.stalled_sensor is not None:
            try:  # give a stalled device a fresh start before the next trial
                rig.hub.restart(self.stalled_sensor)
                rig.log_line("warning", f"sensor {self.stalled_sensor!r} restarted after a stall")
            except Exception as exc:
                rig.log_line("error", f"restarting sensor {self.stalled_sensor!r} failed: {type(exc).__name__}: {exc}")
        return result

    def _stopped(self, event: str, level: str, words: str, reason: str) -> TrialResult:
        """Log a trial that did not end normally (with its reason), close it, and say so."""
        rig = self.rig
        self._event(event, rig.clock.now_ns(), reason=reason)
        rig.log_line(level, f"trial {self.index + 1} ({self.spec.key}) {words}: {reason}")
        rig.log.checkpoint()
        rig.hub.end_trial()
        rig.hub.trial_index = None
        return TrialResult(self.index, str(self.spec.key), event, reason=reason, spec=self.spec)

    def _activator_and_delay(self) -> int:
        rig = self.rig
        rig.view.set(self.target, "activator")
        has_activator = any(s.id == ACTIVATOR_ID for s in self.target.shapes(0.0))
        shown_ns = rig.clock.now_ns()
        self._event("activator_shown", shown_ns)
        wait_s = float(getattr(self.spec, "activator_timeout_s", DEFAULT_ACTIVATOR_TIMEOUT_S))
        give_up_ns = shown_ns + int(round(wait_s * NS))
        hit_ns: int | None = None

        def prepare(deadline: int) -> None:
            nonlocal hit_ns
            now = rig.clock.now_ns()
            self._check_stall(now)
            for _, ev, r in self._hits(rig.hub.poll(), "activator", None):
                # A target without an "activator" element is started by a hit on any element.
                if hit_ns is None and (r.counts or (not has_activator and r.result.target_id is not None)):
                    hit_ns = int(ev.t_ns)
            self._draw(0.0)

        while hit_ns is None:
            if rig.clock.now_ns() >= give_up_ns:
                raise ActivatorTimeout(f"no hit on the activator within activator_timeout_s = {wait_s:g} s")
            rig.frame(prepare, self.index)
        self._event("activator_hit", hit_ns)
        t0_ns = hit_ns + int(round(float(self.spec.activator_delay_s) * NS))
        if has_activator:
            with rig.view.lock:  # the participant's feedback: the activator is gone
                self.target.apply_hit(ACTIVATOR_ID, 0.0)
        rig.view.set(self.target, "delay")

        def wait_delay(deadline: int) -> None:
            self._check_stall(rig.clock.now_ns())
            # The target is held in its pose at 0 until motion starts: an element shot now
            # counts (a plate leaves the held star), as on the real target.
            self._hits(rig.hub.poll(), "delay", t0_ns, frame_t=0.0)
            self._draw(0.0)

        while rig.pacer.next_deadline() < t0_ns:
            rig.frame(wait_delay, self.index)
        return t0_ns

    def _motion(self, t0_ns: int) -> dict[str, Any]:
        rig, target, spec = self.rig, self.target, self.spec
        rig.view.set(target, "motion", t0_ns)
        rig.hub.begin_trial(self.index, t0_ns)
        self._event("motion_start", t0_ns)
        timeout = float(spec.timeout_s)
        until_all_down = str(spec.end_condition).startswith("all")
        state: dict[str, Any] = {"t": 0.0, "end": None}

        def prepare(deadline: int) -> None:
            t = max(0.0, (deadline - t0_ns) / NS)
            now = rig.clock.now_ns()
            self._check_stall(now)
            hits, shown = self._split_by_arrival(rig.hub.poll(), t0_ns, state["t"])
            # A hit that arrived before the newest frame flipped may still act at that frame
            # (the departure rule's "first frame not yet shown when the hit arrived"): the
            # state at that instant is the same whether the plate leaves then or later.
            self._hits(shown, "motion", t0_ns, frame_t=state["t"])
            with rig.view.lock:
                try:
                    target.step(t)  # before the other hits, so every one (t_hit <= now < deadline) is a past query
                    snap = target.state()
                except Exception as exc:  # a plugin bug ends this trial, not the session
                    raise TrialAborted(f"target plugin {self.target_name!r} raised in step/state at t={t:.3f} s: {type(exc).__name__}: {exc}") from exc
            rig.log.write("/target/state", {"trial_index": self.index, "t": t, "state": snap}, t0_ns + int(t * NS))
            bad = first_nonfinite(snap)
            if bad is not None:
                raise TrialAborted(f"target plugin {self.target_name!r} diverged: {bad} is not finite at t={t:.3f} s")
            self._hits(hits, "motion", t0_ns, frame_t=t)
            with rig.view.lock:
                shapes = [{"id": s.id, "x": float(s.x), "y": float(s.y), "radius": float(s.radius), "active": bool(s.active)} for s in target.shapes(t)]
            rig.log.write("/target/shapes", {"trial_index": self.index, "t": t, "shapes": shapes}, deadline)
            self._draw(t)
            state["t"] = t
            if until_all_down and target.finished():
                state["end"] = "all_down"
            elif t >= timeout:
                state["end"] = "timeout"

        while state["end"] is None:
            rig.frame(prepare, self.index)
        # Hits already in flight when the trial ended still count if they happened before the end.
        end_t = state["t"]
        late = [(n, e) for n, e in rig.hub.poll() if (e.t_ns - t0_ns) / NS <= end_t]
        self._hits(late, "motion", t0_ns, frame_t=end_t)
        return {
            "end_reason": state["end"],
            "duration_s": end_t,
            "hits": self.hits,
            "misses": self.misses,
            "elements_down": self.elements_down,
            "first_hit_s": self.first_hit_s,
            "all_down": bool(target.finished()),
        }

    def _split_by_arrival(self, events: list[tuple[str, SensorEvent]], t0_ns: int, shown_t: float):
        """(other events, hits that arrived by the newest flip and happened by the time it showed)."""
        last_flip = self.rig.last_flip_ns
        shown, rest = [], []
        for name, ev in events:
            early = (ev.kind == "hit" and last_flip is not None and ev.t_arrival_ns is not None
                     and ev.t_arrival_ns <= last_flip and (ev.t_ns - t0_ns) / NS <= shown_t)
            (shown if early else rest).append((name, ev))
        return rest, shown

    def _apply_one(self, r: Any, frame_t: float) -> dict[str, Any]:
        """Apply one resolved motion hit; the fields logged with it on /hits."""
        extra: dict[str, Any] = {"first_frame_s": float(frame_t), "late_by_s": None}
        if not r.counts:
            self.misses += 1
            return extra
        self.hits += 1
        t_hit = r.message["t_trial"]
        if self.first_hit_s is None:
            self.first_hit_s = t_hit
        if r.result.target_id not in self.elements_down:
            self.elements_down.append(r.result.target_id)
        effect = self.target.apply_hit(r.result.target_id, t_hit)
        if effect:
            extra.update({k: effect[k] for k in effect})
        return extra


def _sensor_list(spec: Any) -> list[tuple[str, dict[str, Any]]]:
    """TrialSpec.sensors as (name, settings) pairs, whatever container the protocol uses."""
    out = []
    for s in getattr(spec, "sensors", ()) or ():
        if isinstance(s, (tuple, list)) and len(s) == 2:
            out.append((str(s[0]), dict(s[1] or {})))
        elif isinstance(s, dict):
            out.append((str(s["name"]), dict(s.get("settings") or {})))
        else:
            out.append((str(s.name), dict(getattr(s, "settings", {}) or {})))
    return out
