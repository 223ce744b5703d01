"""The ``lsl_inlet`` sensor plugin: record Lab Streaming Layer streams into the session log.

Contract: docs/spec/lsl.md. Settings ``name`` (required), ``type``,
``source_id`` choose the stream(s); every stream that matches is recorded.
Each sample goes on ``/lsl/<name>`` (``/lsl/<name>/<source_id>`` when more
than one stream of that name is on the network) with ``lsl_timestamp`` (as
received, the sender's clock), ``t_ns`` (the same instant on the session
clock: stamp + ``time_correction``, then this host's LSL-to-session offset;
a sender on this host shares its LSL clock, so its correction is exactly 0
and the measured one, round-trip noise of up to ~2 ms under load, is only
logged),
``values``, ``time_correction_s`` and ``t_arrival_ns``.

Health events (``/sensor/lsl_inlet/health``, and a line on ``/log``):
``not_found`` (nothing matched within ``resolve_timeout_s``; the plugin keeps
looking and says ``found`` when it appears), ``lost`` (a stream with a
nominal rate sent nothing for max(1 s, 10 sample periods); irregular streams,
markers, are never lost for silence), ``recovered``, ``drift`` (the time
correction moved more than ``drift_limit_s`` since the stream was opened).
``clock`` events record each time-correction measurement. The session always
goes on: ``health().last_frame_ns`` is None, so the host never aborts a
trial for this sensor.
"""

from __future__ import annotations

import socket
import time
from dataclasses import dataclass, field
from typing import Any

from motorlab.api import Param, SensorContext, SensorEvent, SensorHealth, ThreadedSensor, resolve
from motorlab.errors import BadInput
from motorlab.logging.schemas import lsl_topic
from motorlab.lsl.clock import LslClockMap, import_pylsl

NAME = "lsl_inlet"
CORRECTION_EVERY_S = 5.0
PULL_TIMEOUT_S = 0.02


@dataclass
class _Stream:
    inlet: Any
    name: str
    source_id: str
    topic: str
    srate: float
    lost_after_s: float
    same_host: bool = False
    correction_s: float = 0.0
    first_correction_s: float | None = None
    next_correction: float = 0.0
    last_sample: float = field(default_factory=time.perf_counter)
    lost: bool = False
    drifted: bool = False
    samples: int = 0


def lost_after_s(nominal_srate: float) -> float | None:
    """Silence that makes a stream lost: max(1 s, 10 sample periods); None for irregular streams."""
    return None if nominal_srate <= 0 else max(1.0, 10.0 / nominal_srate)


def predicate(name: str, type_: str = "", source_id: str = "") -> str:
    """An XPath predicate for ``pylsl.resolve_bypred`` matching every given property."""
    quote = lambda v: "'" + v.replace("'", "") + "'"  # noqa: E731  (LSL predicates cannot escape quotes)
    parts = [f"name={quote(name)}"] + ([f"type={quote(type_)}"] if type_ else []) + ([f"source_id={quote(source_id)}"] if source_id else [])
    return " and ".join(parts)


class LslInletSensor(ThreadedSensor):
    name = NAME
    version = "0.1.0"
    settings = (
        Param("name", "", kind="str", doc="the LSL stream name to record (required)"),
        Param("type", "", kind="str", doc="LSL stream type to match as well (empty: any)"),
        Param("source_id", "", kind="str", doc="LSL source id to match as well (empty: any)"),
        Param("resolve_timeout_s", 5.0, "s", 0.0, 600.0, doc="how long to look for the stream at session start"),
        Param("drift_limit_s", 0.002, "s", 0.0, 10.0, doc="a health event when the time correction moves more than this"),
    )

    def __init__(self) -> None:
        super().__init__()
        self._s: dict[str, Any] = {}
        self._ctx: SensorContext | None = None
        self._pylsl: Any = None
        self._map: LslClockMap | None = None
        self._streams: list[_Stream] = []
        self._reported_missing = False

    # -- Sensor API ------------------------------------------------------------
    def configure(self, settings: dict[str, Any], context: SensorContext) -> None:
        self._s = resolve(self.settings, settings, f"sensor {NAME}")
        if not self._s["name"]:
            raise BadInput(f"sensor {NAME}: setting 'name' is required: the LSL stream name to record (e.g. name: EMG)")
        self._ctx = context
        self._pylsl = import_pylsl()
        self._map = LslClockMap(context.clock, self._pylsl)
        self._open(float(self._s["resolve_timeout_s"]))  # at session start: the recording begins with the session

    def thread_name(self) -> str:
        return f"{NAME}:{self._s['name']}"

    def health(self) -> SensorHealth:
        lost = [s.name for s in self._streams if s.lost]
        ok = bool(self._streams) and not lost
        reason = "" if ok else ("stream(s) lost: " + ", ".join(lost) if lost else f"no LSL stream matches {self._predicate()}")
        return SensorHealth(ok, reason, None, {s.topic: s.samples for s in self._streams})

    # -- internals -------------------------------------------------------------
    def _predicate(self) -> str:
        return predicate(self._s["name"], self._s["type"], self._s["source_id"])

    def _now_ns(self) -> int:
        return self._ctx.clock.now_ns()

    def _health(self, status: str, message: str, **data: Any) -> None:
        self.emit(SensorEvent("health", self._now_ns(), {"status": status, "message": message, **data}))

    def _open(self, timeout_s: float) -> None:
        pylsl = self._pylsl
        found = pylsl.resolve_bypred(self._predicate(), 1, timeout_s)
        if not found:
            if not self._reported_missing:
                self._reported_missing = True
                self._health("not_found", f"no LSL stream matches {self._predicate()} after {timeout_s:g} s; still looking",
                             predicate=self._predicate())
            return
        # Every stream of that name (any type or source; this waits the whole 0.5 s) decides whether
        # topics need the source id, and catches a second match the first look returned too early for.
        everyone = {i.uid(): i for i in [*found, *pylsl.resolve_bypred(predicate(self._s["name"]), 1000, 0.5)]}
        want_type, want_source = self._s["type"], self._s["source_id"]
        found = [i for i in everyone.values() if (not want_type or i.type() == want_type) and (not want_source or i.source_id() == want_source)]
        ids = {i.source_id() or i.uid() for i in everyone.values()}
        for info in sorted(found, key=lambda i: i.source_id()):
            source = info.source_id() or info.uid()
            inlet = pylsl.StreamInlet(info, max_buflen=60, recover=True)
            inlet.open_stream(timeout=max(1.0, timeout_s))
            srate = float(info.nominal_srate())
            topic = lsl_topic(info.name(), source if len(ids) > 1 else None)
            st = _Stream(inlet, info.name(), source, topic, srate, lost_after_s(srate) or 0.0, info.hostname() == socket.gethostname())
            self._correct(st)
            self._streams.append(st)
            msg = f"recording LSL stream {info.name()!r} (type {info.type()!r}, source {source!r}, {srate:g} Hz) on {topic}"
            self._health("found", msg, stream=info.name(), source_id=source, topic=topic, nominal_srate=srate,
                         channel_count=info.channel_count(), channel_format=int(info.channel_format()))

    def _correct(self, st: _Stream) -> None:
        """Measure the time correction again; record it and check it for drift over the session."""
        try:
            measured = float(st.inlet.time_correction(timeout=1.0))
        except Exception as exc:  # a timeout: keep the last correction, say so
            self._health("clock", f"time_correction on {st.name!r} failed ({type(exc).__name__}); keeping {st.correction_s:.6f} s", stream=st.name)
            st.next_correction = time.perf_counter() + CORRECTION_EVERY_S
            return
        # A sender on this host stamps with this host's own LSL clock: the true correction is 0, and the
        # measured one is round-trip noise (up to ~2 ms on a loaded machine). It is still logged.
        st.correction_s = 0.0 if st.same_host else measured
        if st.first_correction_s is None:
            st.first_correction_s = st.correction_s
        self._map.offset_s = self._map.measure()
        drift = st.correction_s - st.first_correction_s
        self.emit(SensorEvent("clock", self._now_ns(), {"stream": st.name, "source_id": st.source_id,
                                                                  "time_correction_s": st.correction_s, "measured_correction_s": measured,
                                                                  "same_host": st.same_host, "drift_s": drift,
                                                                  "lsl_minus_session_s": self._map.offset_s}))
        if abs(drift) > float(self._s["drift_limit_s"]) and not st.drifted:
            st.drifted = True
            self._health("drift", f"time correction of {st.name!r} moved {drift * 1e3:.3f} ms since the stream was opened "
                         f"(limit {float(self._s['drift_limit_s']) * 1e3:g} ms)", stream=st.name, drift_s=drift)
        st.next_correction = time.perf_counter() + CORRECTION_EVERY_S

    def _pull(self, st: _Stream) -> None:
        samples, stamps = st.inlet.pull_chunk(timeout=PULL_TIMEOUT_S / max(1, len(self._streams)), max_samples=4096)
        now = time.perf_counter()
        if not stamps:
            if st.lost_after_s and not st.lost and now - st.last_sample > st.lost_after_s:
                st.lost = True
                self._health("lost", f"LSL stream {st.name!r} sent nothing for {now - st.last_sample:.2f} s "
                             f"(limit {st.lost_after_s:g} s at {st.srate:g} Hz); the session goes on", stream=st.name, source_id=st.source_id)
            return
        st.last_sample = now
        if st.lost:
            st.lost = False
            self._health("recovered", f"LSL stream {st.name!r} is sending again", stream=st.name, source_id=st.source_id)
        arrival = self._now_ns()
        events = []
        for values, stamp in zip(samples, stamps):
            t_ns = self._map.to_session_ns(stamp + st.correction_s)
            data = {"lsl_timestamp": float(stamp), "values": list(values), "time_correction_s": st.correction_s}
            events.append(SensorEvent("sample", t_ns, data, t_arrival_ns=arrival, topic=st.topic))
        st.samples += len(events)
        self.emit(*events)

    def run_thread(self) -> None:
        next_look = time.perf_counter() + float(self._s["resolve_timeout_s"])
        while not self.stopping:
            if not self._streams:
                if time.perf_counter() >= next_look:
                    self._open(0.5)
                    next_look = time.perf_counter() + max(1.0, float(self._s["resolve_timeout_s"]))
                self.wait(0.05)
                continue
            for st in self._streams:
                self._pull(st)
                if time.perf_counter() >= st.next_correction:
                    self._correct(st)
