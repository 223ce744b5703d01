"""The `nir_camera` sensor plugin: a real (or recorded) NIR camera watching the projection.

Capture and detection run in the sensor's own thread; ``poll()`` hands the
main loop what happened since the last call, never blocking:

* ``hit``: ``t_ns`` = the latency-compensated onset on the session clock,
  ``t_device_ns`` / ``t_arrival_ns`` of the onset frame, ``data`` = x, y
  (projector px when calibrated, else camera px), uncertainty, n_frames...
* ``spot`` (setting ``emit_spots``): every spot of every frame, camera px.
* ``frame``: every ``frame_stats_every`` frames, counters and timing.
* ``status``: warm-up done, illumination guard on/off (with its reason),
  the source ending or failing.
* ``audit``, ``rejected``, ``camera_image``, ``camera_annotations`` (setting
  ``audit``): the audit trail around every hit (``sensors.audit``).

``health().last_frame_ns`` is the newest frame's arrival, so the core can
abort a trial when frames stop coming.
"""

from __future__ import annotations

import collections
import time
from pathlib import Path
from typing import Any

from motorlab.api import Param, SensorContext, SensorEvent, SensorHealth, ThreadedSensor, resolve
from motorlab.errors import BadInput

from . import __version__


class NIRCameraSensor(ThreadedSensor):
    name = "nir_camera"
    version = __version__
    settings = (
        Param("source", "0", kind="str", doc="camera device index (e.g. '0') or a video file path"),
        Param("exposure_s", 0.0, "s", 0.0, 1.0, doc="manual exposure; 0 keeps the camera's own"),
        Param("gain", -1.0, "", -1.0, 1000.0, doc="manual gain; -1 keeps the camera's own"),
        Param("k_sigma", 4.5, "sigma", 3.0, 50.0, doc="candidate threshold, sigmas of the 3x3-filtered background "
              "(for MJPG noise; scaled x~1.6 for white sensor noise, see sensors/README.md)"),
        Param("k_peak", 5.5, "sigma", 3.0, 100.0, doc="a spot's peak above its ring must reach this many sigmas (scaled likewise)"),
        Param("floor_dn", 3.0, "DN", 0.0, 255.0, doc="absolute floor on the filtered excess (grey levels)"),
        Param("calibration", "", kind="str", doc="calibration JSON from `platform calibrate` ('' = camera px)"),
        Param("latency_s", -1.0, "s", -1.0, 2.0, doc="round-trip latency to subtract; -1 = the calibration file's (else 0)"),
        Param("realtime", True, kind="bool", doc="pace a video file at its frame rate, as a live camera would"),
        Param("emit_spots", False, kind="bool", doc="also emit every detected spot"),
        Param("frame_stats_every", 30, "frames", 1, 100000, kind="int", doc="emit a 'frame' event this often"),
        Param("audit", True, kind="bool", doc="log camera crops, spot overlays and candidates around every hit (sensors.audit)"),
    )

    join_timeout_s = 3.0

    def __init__(self) -> None:
        super().__init__()
        self._s: dict[str, Any] = {}
        self._ctx: SensorContext | None = None
        self._last_frame_ns: int | None = None
        self._frames = 0
        self._hits = 0
        self._ended: str = ""
        self._error: str = ""
        self._mapping = None
        self._latency_s = 0.0
        self._trial: int | None = None

    # -- configuration -----------------------------------------------------------

    def configure(self, settings: dict[str, Any], context: SensorContext) -> None:
        s = resolve(self.settings, settings, "sensor nir_camera")
        src = str(s["source"]).strip()
        if not src.isdigit() and not Path(src).is_file():
            raise BadInput(f"sensor nir_camera: setting source={src!r} is neither a camera index (0, 1, ...) nor an existing video file")
        self._mapping = None
        lat_file = None
        if s["calibration"]:
            from .mapping import load_mapping

            self._mapping = load_mapping(s["calibration"])
            lat_file = self._mapping.meta.get("latency_s")
        elif context.calibration and context.calibration.get("homography"):
            from .mapping import check_homography, CameraToProjector

            self._mapping = CameraToProjector(check_homography(context.calibration["homography"], "context calibration"))
            lat_file = context.calibration.get("latency_s")
        self._latency_s = float(s["latency_s"]) if s["latency_s"] >= 0 else float(lat_file or 0.0)
        self._s, self._ctx = s, context

    # -- life cycle ---------------------------------------------------------------

    def prepare(self) -> None:
        if self._ctx is None:
            raise RuntimeError("nir_camera: start() before configure()")
        from .camera import CameraSource

        s = self._s
        src = str(s["source"]).strip()
        source = int(src) if src.isdigit() else src
        self._source = CameraSource(
            source,
            exposure_s=s["exposure_s"] or None,
            gain=None if s["gain"] < 0 else s["gain"],
            clock=self._ctx.clock,
            realtime=bool(s["realtime"]),
        )
        self._ended = ""

    def health(self) -> SensorHealth:
        running = self.running
        reason = self._error or self._ended or ("" if running else "not running")
        stats = {"frames": self._frames, "hits": self._hits, "latency_s": self._latency_s}
        src = getattr(self, "_source", None)
        if src is not None:
            stats.update(dropped=src.stats.dropped, duplicates=src.stats.duplicates)
        return SensorHealth(ok=running and not self._error, reason=reason, last_frame_ns=self._last_frame_ns, stats=stats)

    def begin_trial(self, trial_index: int, t0_ns: int) -> None:
        self._trial = trial_index

    def end_trial(self) -> None:
        self._trial = None

    # -- the capture thread ---------------------------------------------------------

    def _status(self, text: str, **data) -> None:
        now = self._ctx.clock.now_ns()
        self.emit(SensorEvent("status", now, {"message": text, **data}, t_arrival_ns=now))

    def _hit_event(self, h, known_ns: int) -> SensorEvent:
        """``t_arrival_ns`` is when the hit became known (the frame that completed
        it), so events stay in arrival order; the onset frame's arrival is in data."""
        return SensorEvent(
            "hit",
            int(h.t_onset_ns),
            {
                "x": h.x, "y": h.y, "x_cam": h.x if h.x_cam is None else h.x_cam, "y_cam": h.y if h.y_cam is None else h.y_cam,
                "uncertainty_px": h.uncertainty_px, "t_uncertainty_s": h.t_uncertainty_s, "n_frames": h.n_frames,
                "frame": h.onset_index, "peak": h.peak, "sigma_score": h.sigma_score, "streak": h.is_streak,
                "held": h.held, "latency_s": h.latency_s, "projector_px": self._mapping is not None,
                "onset_arrival_ns": h.t_arrival_ns,
            },
            t_device_ns=h.t_device_ns,
            t_arrival_ns=max(int(known_ns), int(h.t_arrival_ns)),
        )

    def run_thread(self) -> None:
        from .frames import exposure_midpoint_ns
        from .audit import AuditTrail
        from .pipeline import LaserPipeline

        s = self._s
        src = self._source
        try:
            mask_mapping = self._mapping
            if mask_mapping is not None and mask_mapping.camera_size and tuple(mask_mapping.camera_size) != src.frame_size:
                raise BadInput(f"calibration {s['calibration']}: made for a {mask_mapping.camera_size} camera, source is {src.frame_size}")
            pipe = LaserPipeline(
                {"detector": {"k_sigma": s["k_sigma"], "k_peak": s["k_peak"], "floor_dn": s["floor_dn"]}},
                homography=self._mapping, latency_s=self._latency_s,
            )
            audit = AuditTrail(self.emit) if s["audit"] else None  # in this thread: never delays a display frame
            status = "warming_up"
            self._status("capture started", source=str(s["source"]), latency_s=self._latency_s,
                         exposure_set=src.stats.exposure_set, gain_set=src.stats.gain_set, notes=src.stats.notes)
            proc_ns: collections.deque[int] = collections.deque(maxlen=240)
            while not self.stopping:
                frame = src.read()
                if frame is None:
                    break
                self._last_frame_ns = frame.t_arrival_ns
                self._frames += 1
                t0 = time.perf_counter_ns()
                hits = pipe.process(frame)
                proc_ns.append(time.perf_counter_ns() - t0)
                d = pipe.last_detections
                if d.status != status:
                    self._status(f"detection {d.status}" + (f": {d.reason}" if d.reason else ""), frame=frame.index,
                                 state=d.status, reason=d.reason)
                    status = d.status
                if s["emit_spots"]:
                    t_mid = exposure_midpoint_ns(frame)
                    for sp in d:
                        self.emit(SensorEvent("spot", t_mid, {"x": sp.x, "y": sp.y, "peak": sp.peak, "area": sp.area,
                                                               "sigma_score": sp.sigma_score, "streak": sp.is_streak,
                                                               "frame": frame.index},
                                               t_device_ns=frame.t_device_ns, t_arrival_ns=frame.t_arrival_ns))
                for h in hits:
                    self._hits += 1
                    self.emit(self._hit_event(h, frame.t_arrival_ns))
                if audit is not None:
                    audit.observe(frame, d, hits, in_trial=self._trial is not None)
                if self._frames % int(s["frame_stats_every"]) == 0:
                    p = sorted(proc_ns)
                    self.emit(SensorEvent("frame", frame.t_arrival_ns, {
                        "frame": frame.index, "frames": self._frames, "dropped": src.stats.dropped,
                        "duplicates": src.stats.duplicates, "suppressed": pipe.detector.frames_suppressed,
                        "proc_ms_median": p[len(p) // 2] * 1e-6, "proc_ms_max": p[-1] * 1e-6, "status": d.status,
                    }, t_device_ns=frame.t_device_ns, t_arrival_ns=frame.t_arrival_ns))
            last = pipe.flush()
            for h in last:
                self._hits += 1
                self.emit(self._hit_event(h, self._ctx.clock.now_ns()))
            if audit is not None:
                audit.add_hits(last)
                audit.flush()
            if not self.stopping:
                self._ended = "source ended (end of video file or camera stopped)"
                self._status(self._ended)
        except Exception as exc:  # the thread must report, not die silently
            self._error = f"{type(exc).__name__}: {exc}"
            self._status("capture failed: " + self._error)
        finally:
            src.close()
