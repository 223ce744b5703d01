"""The host side of sensor plugins: configure, start, poll, stop, stall watch.

Sensors run their own threads; the main loop only polls (non-blocking) and
logs every raw event on ``/sensor/<name>/<kind>`` with all its clocks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ..api import Sensor, SensorContext, SensorEvent, defaults
from ..errors import PluginError
from ..logging.schemas import FOXGLOVE_SENSOR_KINDS, sensor_topic
from ..logging.writer import SessionLog
from .hit_latency import HitLatency

DEFAULT_STALL_S = 0.5  # + one poll interval stays well inside the 1 s abort budget


class SensorFailure(Exception):
    """A sensor plugin raised while polled; the running trial is aborted, the session goes on."""

    def __init__(self, name: str, reason: str):
        super().__init__(reason)
        self.sensor = name


@dataclass
class _Entry:
    name: str
    sensor: Sensor
    settings: dict[str, Any]


class SensorHub:
    def __init__(self, log: SessionLog, stall_s: float = DEFAULT_STALL_S, clock: Any = None):
        self.log = log
        self.clock = clock
        self.stall_ns = int(stall_s * 1e9)
        self.entries: list[_Entry] = []
        self.trial_index: int | None = None
        self._watch_from_ns = 0
        self.latency = HitLatency()  # resolved hits vs the sensors' ground truth, for the run summary

    def add(self, name: str, cls: Any, settings: dict[str, Any], context: SensorContext) -> None:
        try:
            sensor = cls()
        except Exception as exc:
            raise PluginError(f"sensor plugin {name!r}: constructing {cls!r} failed: {type(exc).__name__}: {exc}") from exc
        merged = {**defaults(getattr(cls, "settings", ())), **dict(settings or {})}
        try:
            sensor.configure(merged, context)
        except PluginError:
            raise
        except Exception as exc:  # wrong settings or a missing device: the user must act, not a crash of ours
            raise PluginError(f"sensor plugin {name!r} could not be configured: {type(exc).__name__}: {exc}") from exc
        self.entries.append(_Entry(name, sensor, merged))

    def start(self) -> None:
        for e in self.entries:
            e.sensor.start()

    def stop(self) -> None:
        for e in self.entries:
            try:
                e.sensor.stop()
            except Exception:  # stopping must not hide the real error
                pass

    def restart(self, name: str) -> None:
        for e in self.entries:
            if e.name == name:
                e.sensor.stop()
                e.sensor.start()

    def poll(self) -> list[tuple[str, SensorEvent]]:
        """Every new event of every sensor, logged raw, oldest first per sensor."""
        out: list[tuple[str, SensorEvent]] = []
        now = self.clock.now_ns() if self.clock is not None else None
        for e in self.entries:
            try:
                events = e.sensor.poll()
            except Exception as exc:
                raise SensorFailure(e.name, f"sensor {e.name!r} failed in poll(): {type(exc).__name__}: {exc}") from exc
            for ev in events:
                # log time = when the host logged it, so every channel is monotonic
                log_ns = now if now is not None else int(ev.t_arrival_ns if ev.t_arrival_ns is not None else ev.t_ns)
                if ev.kind in FOXGLOVE_SENSOR_KINDS:  # already a Foxglove message (audit images, overlays)
                    self.log.write(sensor_topic(e.name, ev.kind), ev.data, log_ns)
                    continue
                if ev.topic is not None:  # a topic of its own (/lsl/...), the event's data flat
                    self._write_own_topic(ev, log_ns)
                    out.append((e.name, ev))
                    continue
                if ev.kind == "health":  # also a readable line on /log: it is what an operator must see
                    wall = (self.clock.wall_time_of_zero_ns if self.clock is not None else 0) + log_ns
                    self.log.log_line("warning", f"sensor {e.name!r} {ev.data.get('status', 'health')}: {ev.data.get('message', ev.data)}",
                                      log_ns, wall, name=f"sensor.{e.name}")
                self.log.write(
                    sensor_topic(e.name, ev.kind),
                    {
                        "sensor": e.name,
                        "kind": ev.kind,
                        "trial_index": self.trial_index,
                        "t_ns": int(ev.t_ns),
                        "t_device_ns": None if ev.t_device_ns is None else int(ev.t_device_ns),
                        "t_arrival_ns": None if ev.t_arrival_ns is None else int(ev.t_arrival_ns),
                        "data": ev.data,
                    },
                    log_ns,
                )
                if ev.kind == "truth":
                    self.latency.add_truth(ev.data)
                out.append((e.name, ev))
        return out

    def _write_own_topic(self, ev: SensorEvent, log_ns: int) -> None:
        msg = {**ev.data, "t_ns": int(ev.t_ns), "trial_index": self.trial_index}
        if ev.t_arrival_ns is not None:
            msg["t_arrival_ns"] = int(ev.t_arrival_ns)
        self.log.write(str(ev.topic), msg, log_ns)

    def begin_trial(self, trial_index: int, t0_ns: int) -> None:
        for e in self.entries:
            e.sensor.begin_trial(trial_index, t0_ns)

    def end_trial(self) -> None:
        for e in self.entries:
            e.sensor.end_trial()

    def watch_from(self, now_ns: int) -> None:
        """Start the stall clock afresh (a trial begins): earlier silence does not count."""
        self._watch_from_ns = now_ns

    def stalled(self, now_ns: int) -> tuple[str, str] | None:
        """(sensor name, reason) of the first sensor with no frame for ``stall_s``, else None."""
        for e in self.entries:
            h = e.sensor.health()
            if h.last_frame_ns is None:
                continue  # a sensor without frames cannot stall
            last = max(int(h.last_frame_ns), self._watch_from_ns)
            if now_ns - last > self.stall_ns:
                silent = (now_ns - int(h.last_frame_ns)) / 1e9
                detail = f": {h.reason}" if h.reason else ""
                return e.name, f"sensor {e.name!r} stalled: no frame for {silent:.2f} s (limit {self.stall_ns / 1e9:.2f} s){detail}"
        return None
