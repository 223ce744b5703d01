"""The platform's events as an LSL marker stream (docs/spec/lsl.md).

Stream: type ``Markers``, name ``motorlab-<study>``, one string channel,
irregular rate. Each sample is a JSON text with ``event`` (session_start,
trial_start, motion_start, hit, plate_departure, trial_end, session_end),
``trial_index`` (null for session events) and the event's details, stamped
with the event's own time on this host's LSL clock (a hit at the time it
happened, not when it was resolved), so LabRecorder files it next to
physiological streams on one clock.

The outlet taps the session log (``SessionLog.add_tap``): it publishes
exactly what is logged, and the scheduler needs no call of its own.
A plate departure is read from the target's state: a target whose
``state()`` lists ``plates_down`` (and, optionally, each plate's
``departures`` in trial seconds, as the Death Star does) gets one marker per
plate when it leaves.
"""

from __future__ import annotations

import json
import os
import socket
import time
from typing import Any

from .clock import LslClockMap, import_pylsl

MARKER_EVENTS = ("session_start", "trial_start", "motion_start", "hit", "plate_departure", "trial_end", "session_end")
_TRIAL_EVENTS = {"prepare": "trial_start", "motion_start": "motion_start", "end": "trial_end", "aborted": "trial_end",
                 "not_started": "trial_end"}  # no activator hit in time: the attempt ends, end_reason says so


def stream_name(study: str) -> str:
    return f"motorlab-{study}"


class MarkerOutlet:
    def __init__(self, study: str, clock: Any, log: Any):
        pylsl = import_pylsl()
        self.clock_map = LslClockMap(clock, pylsl)
        info = pylsl.StreamInfo(stream_name(study), "Markers", 1, pylsl.IRREGULAR_RATE, pylsl.cf_string,
                                f"{stream_name(study)}@{socket.gethostname()}:{os.getpid()}")
        info.desc().append_child_value("manufacturer", "motorlab")
        self._outlet = pylsl.StreamOutlet(info)
        self._t0_ns: dict[int, int] = {}  # trial index -> session ns of its motion start
        self._down: dict[int, set[int]] = {}
        self.sent = 0
        self._log = log
        log.add_tap(self._tap)

    def wait_for_recorder(self, timeout_s: float) -> bool:
        """Block until a consumer (LabRecorder, an inlet) connects, or ``timeout_s``; markers sent before are not received."""
        return bool(self._outlet.wait_for_consumers(timeout_s))

    def push(self, event: str, trial_index: int | None, t_ns: int, **details: Any) -> None:
        sample = json.dumps({"event": event, "trial_index": trial_index, "t_ns": int(t_ns), **details}, separators=(",", ":"), default=str)
        self._outlet.push_sample([sample], self.clock_map.to_lsl(int(t_ns)))
        self.sent += 1

    def _tap(self, topic: str, msg: dict[str, Any], log_time_ns: int) -> None:
        if topic == "/trial":
            self._trial(msg)
        elif topic == "/hits":
            self.push("hit", msg.get("trial_index"), msg["t_ns"], phase=msg.get("phase"), target_id=msg.get("target_id"),
                      x=msg.get("x"), y=msg.get("y"))
        elif topic == "/target/state":
            self._departures(msg, log_time_ns)
        elif topic == "/session":
            event = "session_end" if msg.get("event") == "end" else "session_start"
            self.push(event, None, log_time_ns, participant=msg.get("participant"), part=msg.get("part"),
                      **({"reason": msg["reason"]} if "reason" in msg else {}))

    def _trial(self, msg: dict[str, Any]) -> None:
        event = _TRIAL_EVENTS.get(msg.get("event"))
        if event is None:
            return
        index, t_ns = int(msg["trial_index"]), int(msg["t_ns"])
        details: dict[str, Any] = {"trial_key": msg.get("trial_key"), "condition": msg.get("condition")}
        if event == "motion_start":
            self._t0_ns[index] = t_ns
            self._down[index] = set()
        elif event == "trial_end":
            outcome = msg.get("outcome") or {}
            details["end_reason"] = outcome.get("end_reason") if msg["event"] == "end" else msg["event"]  # aborted | not_started
            self._t0_ns.pop(index, None)
            self._down.pop(index, None)
        self.push(event, index, t_ns, **details)

    def _departures(self, msg: dict[str, Any], log_time_ns: int) -> None:
        index = msg.get("trial_index")
        state = msg.get("state") or {}
        down = state.get("plates_down")
        if index not in self._t0_ns or not isinstance(down, list):
            return
        seen = self._down[index]
        departures = state.get("departures") or []
        for plate in down:
            if plate in seen:
                continue
            seen.add(plate)
            t_dep = departures[plate - 1] if isinstance(plate, int) and 0 < plate <= len(departures) else None
            t_ns = self._t0_ns[index] + int(round(t_dep * 1e9)) if isinstance(t_dep, (int, float)) else log_time_ns
            self.push("plate_departure", index, t_ns, plate=plate)

    def close(self) -> None:
        """Stop publishing; a connected recorder gets a moment to pull the last markers (session_end)."""
        self._log.remove_tap(self._tap)
        if self._outlet is not None and self._outlet.have_consumers():
            time.sleep(0.3)
        self._outlet = None
