"""`simulated_rig`: a synthetic shooter and NIR camera, run in real time.

The default sensor of protocols/pilot.yaml. The shooter plans its shots on
the host's main thread (inside ``poll``, the only place that reads the
target through ``SensorContext.target_view``); a worker thread delivers the
synthetic camera's frames at their arrival times on the session clock and
runs them through the real detection pipeline (``sensors.pipeline``), so a
pilot run exercises the same detector, latch, mapping and latency
compensation as the lab's camera. Every pulse's ground truth is reported as a
"truth" event, so hit accuracy can be measured on any run.

Events: "hit" (t_ns = latency-compensated onset, x, y projector px,
uncertainty), "truth" (true onset, position, intended element), "frame"
(sparse statistics), "status" (configuration, detector state, errors).
"""

from __future__ import annotations

import threading
import traceback
from typing import Any

from motorlab.api import SensorContext, SensorEvent, SensorHealth, ThreadedSensor, resolve
from motorlab.errors import BadInput

from .simrig.session import SETTINGS, RigSession

__all__ = ["SimulatedRigSensor"]

_MAX_SLEEP_S = 0.05  # wake at least this often to notice stop()
_BEHIND_S = 0.002  # wait this long for the main thread's next poll when it lags


class SimulatedRigSensor(ThreadedSensor):
    name = "simulated_rig"
    version = "0.1.0"
    settings = SETTINGS

    def __init__(self) -> None:
        super().__init__()
        self._settings: dict[str, Any] | None = None
        self._ctx: SensorContext | None = None
        self._rig: RigSession | None = None
        self._error: str = ""
        self._main_lock = threading.Lock()
        self._in_poll = False  # camera frames delivered in poll() (virtual clock), not by a thread

    # -- configuration -------------------------------------------------------
    def configure(self, settings: dict[str, Any], context: SensorContext) -> None:
        merged = resolve(SETTINGS, settings, "sensor simulated_rig")
        if merged["exposure_s"] > 1.0 / merged["camera_fps"] + 1e-12:
            raise BadInput(
                f"sensor simulated_rig: exposure_s={merged['exposure_s']} exceeds the frame period "
                f"1/camera_fps = {1.0 / merged['camera_fps']:.4f} s; valid: exposure_s <= 1/camera_fps")
        self.stop()
        self._settings = merged
        self._ctx = context
        self._rig = None  # a new configuration is a new rig: calibrated and timed afresh at start()

    def prepare(self) -> None:
        if self._ctx is None or self._settings is None:
            raise RuntimeError("simulated_rig: start() before configure()")
        self.stop()
        ctx = self._ctx
        now = ctx.clock.now_ns()
        # A restart (after a stall) keeps the session's calibration and latency: no second second-long
        # measurement on the display thread between trials.
        self._rig = RigSession(self._settings, ctx.target_view, projector_size=tuple(ctx.projector_size),
                               seed=int(ctx.seed), t_start_ns=now, earlier=self._rig)
        self._rig.emit(SensorEvent("status", now, self._rig.describe(), t_arrival_ns=now))
        self._error = ""
        # On a virtual clock (motorlab.clock.VirtualClock: tests, benchmarks) time moves only with
        # the host's frames, so the camera's frames are delivered inside poll(), by the same code.
        self._in_poll = bool(getattr(ctx.clock, "virtual", False))

    def threaded(self) -> bool:
        return not self._in_poll

    def thread_name(self) -> str:
        return "simulated_rig camera"

    # -- the camera thread ----------------------------------------------------
    def run_thread(self) -> None:
        rig, clock = self._rig, self._ctx.clock
        try:
            while not self.stopping:
                due = rig.next_frame_arrival_ns()
                wait = (due - clock.now_ns()) / 1e9
                if wait > 0:
                    self.wait(min(wait, _MAX_SLEEP_S))
                    continue
                if not rig.on_camera(clock.now_ns()):
                    self.wait(_BEHIND_S)  # a frame is due, but the shooter (main thread) has not planned that far
        except Exception as exc:  # report, never die silently: health() turns not ok
            error = f"{type(exc).__name__}: {exc}"
            now = clock.now_ns()
            rig.emit(SensorEvent("status", now, {"status": "error", "reason": error,
                                                  "traceback": traceback.format_exc(limit=5)}, t_arrival_ns=now))
            self._error = error  # after the event: whoever sees health() fail finds the reason in poll()

    # -- host side ------------------------------------------------------------
    def poll(self) -> list[SensorEvent]:
        rig = self._rig
        if rig is None:
            return []
        now = self._ctx.clock.now_ns()
        with self._main_lock:
            rig.on_main(now)
        if self._in_poll:
            rig.on_camera(now)
        return rig.drain()

    def health(self) -> SensorHealth:
        rig = self._rig
        alive = (self._in_poll and rig is not None) or self.running
        ok = alive and not self._error
        reason = self._error or ("" if alive else "camera thread not running")
        stats = {}
        if rig is not None:
            st = rig.camera.stats
            stats = {"exposed": st.exposed, "delivered": st.delivered, "dropped": st.dropped, "hits": st.hits,
                     "detector_status": st.last_status}
        return SensorHealth(ok=ok, reason=reason, last_frame_ns=None if rig is None else rig.last_frame_ns, stats=stats)

    def begin_trial(self, trial_index: int, t0_ns: int) -> None:
        if self._rig is not None:
            with self._main_lock:
                self._rig.begin_trial(trial_index, t0_ns)

    def end_trial(self) -> None:
        if self._rig is not None:
            with self._main_lock:
                self._rig.end_trial()
