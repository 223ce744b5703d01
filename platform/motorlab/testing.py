"""Test helpers that third parties may use too.

``ScriptedHitSensor`` is a deterministic hit source: it shoots the activator
a fixed time after it appears, then shoots scheduled trial times, aiming at
where the first active element *was* at that time (via
``SensorContext.target_view``) and delivering each hit ``latency_s`` later,
as a real camera does. It can also simulate a camera stall. It stands in for
a real sensor in tests and headless demos.
"""

from __future__ import annotations

import threading
import time
from typing import Any

from .api import Param, SensorContext, SensorEvent, SensorHealth, ThreadedSensor, resolve


class ScriptedHitSensor(ThreadedSensor):
    name = "scripted_hits"
    version = "0.1.0"
    settings = (
        Param("activator_after_s", 0.2, "s", 0.0, 60.0, doc="shoot the activator this long after it appears"),
        Param("hit_times_s", [0.3], "s", 0.0, 600.0, kind="floats", doc="trial times of the shots"),
        Param("latency_s", 0.05, "s", 0.0, 1.0, doc="delivery delay after each shot (camera + processing)"),
        Param("aim_lag_s", 0.0, "s", -1.0, 1.0, doc="aim where the element was this long before the shot (misses when large)"),
        Param("frame_rate_hz", 120.0, "Hz", 1.0, 1000.0, doc="simulated camera frame rate (health.last_frame_ns)"),
        Param("stall_trials", [], "", 0, 1_000_000, kind="floats", doc="trial indices during whose motion the camera stalls"),
        Param("emit_frames", False, kind="bool", doc="also emit a 'frame' event per camera frame"),
        Param("fail_trials", [], "", 0, 1_000_000, kind="floats", doc="trial indices in whose motion poll() raises once (a driver error)"),
    )

    def __init__(self) -> None:
        super().__init__()
        self._s: dict[str, Any] = {}
        self._ctx: SensorContext | None = None
        self._lock = threading.Lock()
        self._last_frame_ns: int | None = None
        self._frames = 0
        self._trial: int | None = None
        self._t0_ns: int | None = None
        self._pending: list[float] = []
        self._activator_seen_ns: int | None = None
        self._activator_done = False
        self._stalled = False
        self._fail_pending = False

    def configure(self, settings: dict[str, Any], context: SensorContext) -> None:
        self._s = resolve(self.settings, settings, "sensor scripted_hits")
        self._ctx = context

    def prepare(self) -> None:
        if self._ctx is None:
            raise RuntimeError("scripted_hits: start() before configure()")
        self._stalled = False

    def poll(self) -> list[SensorEvent]:
        if self._fail_pending:
            self._fail_pending = False
            raise RuntimeError("scripted driver error")
        return super().poll()

    def health(self) -> SensorHealth:
        ok = self.running
        return SensorHealth(ok=ok, reason="" if ok else "not running", last_frame_ns=self._last_frame_ns, stats={"frames": self._frames})

    def begin_trial(self, trial_index: int, t0_ns: int) -> None:
        with self._lock:
            self._trial = trial_index
            self._t0_ns = t0_ns
            self._pending = sorted(float(t) for t in self._s["hit_times_s"])
            self._stalled = trial_index in {int(x) for x in self._s["stall_trials"]}
            self._fail_pending = trial_index in {int(x) for x in self._s["fail_trials"]}

    def end_trial(self) -> None:
        with self._lock:
            self._trial = None
            self._t0_ns = None
            self._pending = []
            self._activator_seen_ns = None
            self._activator_done = False
            self._stalled = False

    # -- the sensor thread ---------------------------------------------------
    def run_thread(self) -> None:
        ctx = self._ctx
        assert ctx is not None
        clock = ctx.clock
        frame_ns = int(1e9 / self._s["frame_rate_hz"])
        latency_ns = int(self._s["latency_s"] * 1e9)
        next_frame = clock.now_ns()
        while not self.stopping:
            now = clock.now_ns()
            if now >= next_frame:
                next_frame += frame_ns
                if not self._stalled:
                    self._last_frame_ns = now
                    self._frames += 1
                    if self._s["emit_frames"]:
                        self.emit(SensorEvent("frame", now, {"frame": self._frames}, t_device_ns=now, t_arrival_ns=now))
            if not self._stalled:
                self._shoot(now, latency_ns)
            time.sleep(0.001)

    def _shoot(self, now: int, latency_ns: int) -> None:
        ctx = self._ctx
        view = ctx.target_view if ctx is not None else None
        if view is None:
            return
        with self._lock:
            t0, pending = self._t0_ns, self._pending
        if t0 is None:
            if self._activator_done:
                return
            act = [s for s in view(0.0) if s.id == "activator" and s.active]
            if not act:
                self._activator_seen_ns = None
                return
            if self._activator_seen_ns is None:
                self._activator_seen_ns = now
            shot_ns = self._activator_seen_ns + int(self._s["activator_after_s"] * 1e9)
            if now >= shot_ns + latency_ns:
                self._activator_done = True
                a = act[0]
                self.emit(SensorEvent("hit", shot_ns, {"x": a.x, "y": a.y, "aimed_at": "activator"}, t_arrival_ns=now))
            return
        while pending and now >= t0 + int(pending[0] * 1e9) + latency_ns:
            t_shot = pending.pop(0)
            aim_t = max(0.0, t_shot - self._s["aim_lag_s"])
            live = [s for s in view(aim_t) if s.active and s.id != "activator"]
            if not live:
                continue
            s = live[0]
            self.emit(SensorEvent("hit", t0 + int(t_shot * 1e9), {"x": s.x, "y": s.y, "aimed_at": s.id}, t_arrival_ns=now))


def relabel_log(src: str, dst: str, participant: str, part: int | None = None) -> None:
    """Copy a complete session log as if another participant had produced it (metadata and every
    message's ``participant`` field), optionally as another ``part`` of its session, for
    pooled-analysis tests and benchmarks of many sessions."""
    import json as _json

    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with open(src, "rb") as fh, open(dst, "wb") as out:
        reader = make_reader(fh)
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start(profile="", library="motorlab")
        schema_ids: dict[int, int] = {}
        channel_ids: dict[int, int] = {}
        for schema, channel, message in reader.iter_messages(log_time_order=False):
            if channel.id not in channel_ids:
                if schema.id not in schema_ids:
                    schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                channel_ids[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_ids[schema.id])
            data = message.data
            if b'"participant"' in data:
                msg = _json.loads(data)
                msg["participant"] = participant
                data = _json.dumps(msg, separators=(",", ":")).encode()
            writer.add_message(channel_ids[channel.id], message.log_time, data, message.publish_time, message.sequence)
        for record in reader.iter_metadata():
            meta = dict(record.metadata)
            if record.name == "session":
                meta["participant"] = participant
                if part is not None:
                    meta["part"] = str(part)
            writer.add_metadata(record.name, meta)
        for att in reader.iter_attachments():
            writer.add_attachment(att.create_time, att.log_time, att.name, att.media_type, att.data)
        writer.finish()
