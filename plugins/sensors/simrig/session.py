"""The simulated rig's logic, independent of threads and of how fast time runs.

``RigSession`` holds the synthetic shooter, the synthetic camera with the
real detection pipeline, and the queue of ``SensorEvent``s. Two entry points
advance it, both given the current session time:

- ``on_main(now_ns)``: called from the host's main loop (``poll``), the only
  place that looks at the target (``SensorContext.target_view``), so target
  access stays on the thread that steps the target. The shooter plans its
  shots here; ground-truth events are emitted once a pulse has begun.
- ``on_camera(now_ns)``: delivers every camera frame due by ``now_ns``
  through the detector and latch; emits hits, sparse frame stats and status.

The sensor plugin calls them in real time; tests, ``platform selftest`` and
the benchmark call them on a simulated clock, faster than real time, through
exactly the same code.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from motorlab.api import EventBuffer, Param, SensorEvent, Shape

from .camera_model import CameraConfig
from ..audit import AuditTrail
from .camera_rig import NS, CameraRig
from .rig_calibration import measure_latency, read_latency_file
from .geometry import ViewGeometry
from .shooter import STRATEGIES, Pulse, ShooterConfig, SyntheticShooter

RESOLUTIONS = ("320x240", "640x480")

SETTINGS: tuple[Param, ...] = (
    # -- the shooter
    Param("strategy", "highest_first", kind="choice", choices=STRATEGIES,
          doc="which plate next: highest on screen (largest potential energy), fixed_order, or nearest to the aim"),
    Param("order", "plate4,plate1,plate5,plate2,plate3", kind="str", doc="plate order for strategy fixed_order (comma-separated ids)"),
    Param("plate4_first", True, kind="bool", doc="the 3-Gun rule: engage plate 4 first"),
    Param("reaction_median_s", 0.25, "s", 0.05, 2.0, doc="median reaction time to the activator and to motion onset (lognormal)"),
    Param("reaction_sigma", 0.2, "", 0.0, 1.5, doc="lognormal shape of reaction and decision times (SD of log)"),
    Param("decision_median_s", 0.06, "s", 0.0, 1.0, doc="median decision time between consecutive shots"),
    Param("min_shot_interval_s", 0.25, "s", 0.05, 5.0, doc="cadence limit: shortest time between two shots"),
    Param("noise_floor_px", 2.0, "px", 0.0, 100.0, doc="endpoint SD of a zero-length aim (holding tremor), projector px"),
    Param("noise_gain", 0.02, "px/px", 0.0, 1.0, doc="signal-dependent noise: extra endpoint SD per px of swing amplitude"),
    Param("lapse_rate", 0.0, "", 0.0, 1.0, doc="probability of a gross aiming error (flinch) per shot"),
    Param("pulse_s", 0.025, "s", 0.002, 0.2, doc="laser pulse length"),
    Param("recoil_px", 0.0, "px", 0.0, 200.0, doc="recoil streak: the dot moves up this far during the pulse (projector px)"),
    # -- the camera
    Param("camera_fps", 30.0, "Hz", 5.0, 240.0, doc="camera frame rate"),
    Param("resolution", "320x240", kind="choice", choices=RESOLUTIONS, doc="camera frame size"),
    Param("exposure_s", 0.02, "s", 0.0005, 0.2, doc="exposure time (at most the frame period)"),
    # 0.063: display lag 0.02 + the mean wait for the end of the exposure that sees an event (half
    # a camera period, 1/60 s at 30 fps) + 0.063 = 0.0997 s from what the screen shows to the frame at
    # the host, the paper's simulator's "image acquisition delay (roughly 0.1 s)" (Section 4) that it
    # compensates hits with. (0.08 put that chain at 0.117 s, every departure a display frame late.)
    Param("camera_delay_s", CameraConfig.delay_s, "s", 0.0, 1.0, doc="end of exposure to arrival at the host (readout + USB + driver)"),
    Param("jitter_s", 0.002, "s", 0.0, 0.05, doc="SD of the frame arrival time"),
    Param("drop_rate", 0.01, "", 0.0, 0.9, doc="fraction of frames lost"),
    Param("ambient_dn", 25.0, "DN", 0.0, 200.0, doc="ambient IR level (grey levels at the configured exposure)"),
    Param("drift_fraction", 0.1, "", 0.0, 0.9, doc="slow ambient drift amplitude, fraction of the level"),
    Param("flicker_fraction", 0.05, "", 0.0, 0.9, doc="mains-lamp flicker depth of the ambient light"),
    Param("mains_hz", 50.0, "Hz", kind="choice", choices=(50.0, 60.0), doc="mains frequency (lamps flicker at twice it)"),
    Param("read_noise_dn", 2.0, "DN", 0.0, 50.0, doc="sensor noise SD in the dark"),
    Param("spot_peak_dn", 500.0, "DN", 5.0, 5000.0, doc="laser spot peak for a pulse covering the whole exposure (clipped at 255: blooming)"),
    Param("keystone", 0.04, "", 0.0, 0.3, doc="perspective of the camera's view of the screen"),
    Param("upside_down", False, kind="bool", doc="camera mounted upside down"),
    # -- the rig
    Param("display_lag_s", 0.02, "s", 0.0, 0.5, doc="projector lag: the shooter sees the target this late"),
    Param("latency_s", -1.0, "s", -1.0, 2.0,
          doc="round trip subtracted from hit times; -1 = measured at session start by platform selftest's flash round trip on this rig (or read from latency_file)"),
    Param("latency_file", "", kind="path",
          doc="a `platform selftest -o` result whose latency_s is used (when latency_s is -1); empty: measure at session start"),
    Param("seed_offset", 0, "", 0, 2**31 - 1, kind="int", doc="added to the session seed, for a different but reproducible shooter"),
    Param("frame_stats_s", 1.0, "s", 0.1, 60.0, doc="interval of the 'frame' statistics events"),
    Param("audit", True, kind="bool", doc="log camera crops, spot overlays and candidates around every hit (sensors.audit)"),
    Param("refine_hits", False, kind="bool",
          doc="report a hit when its pulse ends, Kalman-smoothed over its frames (a better position, 1-2 camera frames later); "
              "false: at its rising edge, as the lab camera does"),
)


def settings_defaults() -> dict[str, Any]:
    return {p.name: p.default for p in SETTINGS}


def build_configs(s: dict[str, Any], projector_size: tuple[int, int]):
    """(ShooterConfig, CameraConfig, ViewGeometry, display_lag_s) from settings."""
    order = tuple(x.strip() for x in str(s["order"]).split(",") if x.strip())
    shooter = ShooterConfig(
        strategy=s["strategy"], order=order, plate4_first=bool(s["plate4_first"]),
        reaction_median_s=float(s["reaction_median_s"]), reaction_sigma=float(s["reaction_sigma"]),
        decision_median_s=max(float(s["decision_median_s"]), 1e-3),
        min_shot_interval_s=float(s["min_shot_interval_s"]), noise_floor_px=float(s["noise_floor_px"]),
        noise_gain=float(s["noise_gain"]), lapse_rate=float(s["lapse_rate"]), pulse_s=float(s["pulse_s"]),
        recoil_px=float(s["recoil_px"]),
    )
    w, h = (int(v) for v in str(s["resolution"]).split("x"))
    fps = float(s["camera_fps"])
    camera = CameraConfig(
        fps=fps, exposure_s=min(float(s["exposure_s"]), 1.0 / fps), delay_s=float(s["camera_delay_s"]),
        jitter_s=float(s["jitter_s"]), drop_rate=float(s["drop_rate"]), ambient_dn=float(s["ambient_dn"]),
        drift_fraction=float(s["drift_fraction"]), flicker_fraction=float(s["flicker_fraction"]),
        mains_hz=float(s["mains_hz"]), read_noise_dn=float(s["read_noise_dn"]), spot_peak_dn=float(s["spot_peak_dn"]),
    )
    view = ViewGeometry(projector_size=tuple(projector_size), camera_size=(w, h),
                        keystone=float(s["keystone"]), upside_down=bool(s["upside_down"]))
    return shooter, camera, view, float(s["display_lag_s"])


def rig_latency(s: dict[str, Any], camera: CameraConfig, display_lag_s: float, seed) -> dict[str, Any]:
    """The latency the hits are compensated with, and where it came from: declared
    (latency_s >= 0), a self-test result file, or the self-test run now."""
    if float(s["latency_s"]) >= 0:
        return {"latency_s": float(s["latency_s"]), "source": "declared (setting latency_s)"}
    if s.get("latency_file"):
        return read_latency_file(str(s["latency_file"]))
    return measure_latency(camera, display_lag_s, seed)


class RigSession:
    """Shooter + camera + detection + event queue; see the module docstring."""

    def __init__(self, settings: dict[str, Any], target_view: Callable[[float], list[Shape]] | None,
                 projector_size: tuple[int, int] = (1280, 720), seed: int = 0, t_start_ns: int = 0,
                 earlier: "RigSession | None" = None):
        """``earlier``: this session's rig before a restart (a stalled sensor); its
        calibration and latency are kept, as a lab keeps its rig's files."""
        s = {**settings_defaults(), **settings}
        self.settings = s
        self.shooter_config, self.camera_config, self.view, self.display_lag_s = build_configs(s, projector_size)
        self.seed = (int(seed), int(s["seed_offset"]))
        self.latency = earlier.latency if earlier else rig_latency(s, self.camera_config, self.display_lag_s, [*self.seed, 3])
        self.latency_s = float(self.latency["latency_s"])
        self.target_view = target_view
        pw, ph = projector_size
        self.shooter = SyntheticShooter(self.shooter_config, self._seed("idle", 0), rest_aim=(pw / 2, ph * 0.85))
        self.camera = CameraRig(self.camera_config, self.view, self._seed("camera", 0), t_start_ns / NS, self.latency_s,
                                calibration=earlier.camera.calibration if earlier else None, refine=bool(s["refine_hits"]))
        self._events = EventBuffer()
        self.audit = AuditTrail(self.emit) if s["audit"] else None
        self._t0_ns: int | None = None  # motion start of the current trial
        self._trial_index: int | None = None
        self._pre_trials = 0  # activator phases started (seeds the shooter before motion)
        self._pending_truth: list[Pulse] = []
        self._lit_until_s = -float("inf")  # the shooter's pulses are known up to this session time
        self._all_pulses = 0
        self._last_stats_ns = t_start_ns
        self._last_status = ""
        self.last_frame_ns: int | None = None

    def _seed(self, what: str, n: int) -> list[int]:
        tag = {"idle": 0, "motion": 1, "camera": 2}[what]
        return [self.seed[0], self.seed[1], tag, int(n)]

    # -- host hooks (main thread) -----------------------------------------------
    def begin_trial(self, trial_index: int, t0_ns: int) -> None:
        self._t0_ns, self._trial_index = int(t0_ns), int(trial_index)
        if self.shooter.phase == "plates":
            return  # engaging the held star since the activator fell: keep its plan and memory
        # Deterministic per trial: the engagement of the plates depends only on
        # the session seed, the offset and the trial index.
        self.shooter.reset(self._seed("motion", trial_index), t_s=t0_ns / NS, keep_aim=True)

    def end_trial(self) -> None:
        self._t0_ns, self._trial_index = None, None
        self._pre_trials += 1
        self.shooter.reset(self._seed("idle", self._pre_trials))

    # -- what the shooter sees -------------------------------------------------
    def _seen(self, t_s: float) -> list[Shape]:
        """The shapes the shooter sees at session time ``t_s`` (the projector
        shows the target ``display_lag_s`` late)."""
        if self.target_view is None:
            return []
        if self._t0_ns is None:
            # Waiting for the activator: shown until the host registers its hit (then inactive),
            # so a hit the camera missed is shot again, never taken as done from ground truth.
            shapes = self.target_view(0.0)
            if any(sh.id == "activator" and sh.active for sh in shapes):
                return [sh for sh in shapes if sh.id == "activator"]
            if any(sh.id == "activator" for sh in shapes):
                # The activator fell (the host registered it): the activator delay. The star
                # is held still on the screen and its plates can be shot, as on the real target.
                return [sh for sh in shapes if sh.id != "activator"]
            return []
        t_trial = t_s - self._t0_ns / NS - self.display_lag_s
        if t_trial < 0 and self.shooter.phase != "plates":
            return []  # motion not on the screen yet
        # (before 0 the target's shapes are its held pose, with the plates shot since gone)
        return [sh for sh in self.target_view(t_trial) if sh.id != "activator"]

    def on_main(self, now_ns: int) -> None:
        pulses = self.shooter.advance(now_ns / NS, self._seen)
        if pulses:
            self.camera.add_pulses(pulses)
            self._pending_truth.extend(pulses)
        # Every pulse that starts by now is planned (the shooter fires no earlier than it looks),
        # so the camera may expose up to now; a frame ending later waits for the next call.
        self._lit_until_s = max(self._lit_until_s, now_ns / NS)
        still = []
        for p in self._pending_truth:
            if p.t_on_s * NS <= now_ns:
                self._truth(p)
            else:
                still.append(p)
        self._pending_truth = still

    def _truth(self, p: Pulse) -> None:
        t_on_ns = int(round(p.t_on_s * NS))
        self._all_pulses += 1
        self.emit(SensorEvent("truth", t_on_ns, {
            "pulse": self._all_pulses - 1, "trial_index": self._trial_index,
            "t_true_ns": t_on_ns,
            # the target time whose image the shooter aimed at (hits are scored against it)
            "t_target_ns": t_on_ns - int(round(self.display_lag_s * NS)),
            "duration_s": p.duration_s, "x": p.x, "y": p.y, "dx": p.dx, "dy": p.dy,
            "intended": p.intended, "lead_x": p.lead_x, "lead_y": p.lead_y,
            "swing_px": p.swing_px, "lapse": p.lapse,
        }, t_device_ns=None, t_arrival_ns=t_on_ns))

    # -- camera side (worker thread) ----------------------------------------
    def next_frame_arrival_ns(self) -> int:
        return int(round(self.camera.next_timing.t_arrival_s * NS))

    def on_camera(self, now_ns: int) -> int:
        """Deliver the frames due by ``now_ns`` whose light is known; -> how many were exposed.
        (On a loaded machine the main thread can fall behind the camera's thread: a frame
        rendered before its pulse was planned would miss a laser a real camera sees.)"""
        exposed = self.camera.stats.exposed
        for pf in self.camera.process_until(now_ns / NS, self._lit_until_s):
            arrival = pf.frame.t_arrival_ns
            self.last_frame_ns = arrival
            det = pf.detections
            status = det.status if det.status != "suppressed" else "suppressed: " + det.reason
            if status != self._last_status:
                self._last_status = status
                self.emit(SensorEvent("status", arrival, {"status": det.status, "reason": det.reason,
                                                          "frame_index": pf.frame.index},
                                       t_device_ns=pf.frame.t_device_ns, t_arrival_ns=arrival))
            for h in pf.hits:
                self.emit(SensorEvent("hit", int(h.t_onset_ns), {
                    "x": float(h.x), "y": float(h.y), "uncertainty_px": float(h.uncertainty_px),
                    "t_uncertainty_s": float(h.t_uncertainty_s), "n_frames": int(h.n_frames),
                    "onset_frame": int(h.onset_index), "x_cam": h.x_cam, "y_cam": h.y_cam,
                    "peak": float(h.peak), "sigma_score": float(h.sigma_score), "is_streak": bool(h.is_streak),
                    "held": bool(h.held), "latency_s": float(h.latency_s),
                    "onset_arrival_ns": int(h.t_arrival_ns),
                    # ground truth of the simulated camera, for latency accounting (where the time goes)
                    "t_exposure_end_ns": self.camera.exposure_end_ns(h),
                }, t_device_ns=h.t_device_ns, t_arrival_ns=arrival))
            if self.audit is not None:  # here, in the camera thread: JPEG encoding never delays a display frame
                self.audit.observe(pf.frame, det, pf.hits, in_trial=self._t0_ns is not None)
            if arrival - self._last_stats_ns >= self.settings["frame_stats_s"] * NS:
                self._last_stats_ns = arrival
                st = self.camera.stats
                self.emit(SensorEvent("frame", arrival, {
                    "frame_index": pf.frame.index, "exposed": st.exposed, "delivered": st.delivered,
                    "dropped": st.dropped, "dropped_fraction": st.dropped / max(st.exposed, 1),
                    "hits": st.hits, "suppressed": st.suppressed, "mean_level": st.level_sum / max(st.delivered, 1),
                    "detector_status": det.status,
                }, t_device_ns=pf.frame.t_device_ns, t_arrival_ns=arrival))
        return self.camera.stats.exposed - exposed

    # -- events --------------------------------------------------------------
    def emit(self, ev: SensorEvent) -> None:
        self._events.push(ev)

    def drain(self) -> list[SensorEvent]:
        return self._events.drain()

    def describe(self) -> dict[str, Any]:
        """What the rig is simulating, for the log (a 'status' event at start)."""
        return {
            "status": "configured",
            "camera_size": list(self.view.camera_size), "fps": self.camera_config.fps,
            "exposure_s": self.camera_config.exposure_s, "camera_delay_s": self.camera_config.delay_s,
            "display_lag_s": self.display_lag_s, "latency_s": self.latency_s, "latency": self.latency,
            "calibration": self.camera.calibration.info,
            "projector_to_camera_exact": np.asarray(self.view.projector_to_camera()).tolist(),
            "strategy": self.shooter_config.strategy, "seed": list(self.seed),
        }
