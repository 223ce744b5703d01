"""The synthetic camera wired to the real detection pipeline, on one clock.

``CameraRig`` owns the frame schedule, renders each delivered frame at its
arrival time from the pulses it has been told about, and runs it through
``sensors.pipeline.LaserPipeline`` (detector -> latch -> projector px with
the mapping fitted from the ChArUco board it photographed at start,
``rig_calibration``; latency-compensated with the latency it is given). It never
sleeps: the caller decides how fast time goes (real time in the sensor
plugin, as fast as possible in tests, the self-test and the benchmark).
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field

import numpy as np

from sensors.detection import Detections
from sensors.frames import Frame
from sensors.latch import Hit
from sensors.pipeline import LaserPipeline

from .camera_model import CameraConfig, FrameClock, FrameTiming, Patch, SyntheticCamera
from .geometry import ViewGeometry
from .rig_calibration import calibrate_geometry
from .shooter import Pulse

NS = 1_000_000_000


def expected_latency_s(camera: CameraConfig, display_lag_s: float) -> float:
    """The analytic round trip (only to check the self-test's measurement; the rig
    compensates with the measured one). In the pipeline's convention (sensors/README.md): the mean
    delay from an event to the exposure-midpoint estimate (arrival - exposure/2)
    of the first frame that shows it.

    arrival - exposure/2 = exposure midpoint + delay. An event inside an
    exposure (probability e/P) lands on average at that frame's midpoint; one
    in the gap between exposures (probability (P-e)/P) waits on average
    (P-e)/2 + e/2 = P/2 for the next midpoint. The mean phase term is
    therefore (P - e)/2, and the round trip display lag + delay + (P - e)/2.
    """
    return display_lag_s + camera.delay_s + 0.5 * (camera.period_s - camera.exposure_s)


@dataclass
class ProcessedFrame:
    timing: FrameTiming
    frame: Frame
    detections: Detections
    hits: list[Hit]
    image: np.ndarray | None = None


@dataclass
class RigStats:
    exposed: int = 0
    delivered: int = 0
    dropped: int = 0
    hits: int = 0
    suppressed: int = 0
    last_status: str = ""
    last_reason: str = ""
    level_sum: float = 0.0
    extra: dict = field(default_factory=dict)


class CameraRig:
    def __init__(self, camera: CameraConfig, view: ViewGeometry, seed, t0_s: float,
                 latency_s: float, device_clock_offset_s: float = 1000.0,
                 detector_config: dict | None = None, keep_images: bool = False, refine: bool = False,
                 calibration=None):
        root = np.random.SeedSequence(seed)
        clock_seed, render_seed, board_seed = root.spawn(3)  # the first two as before the board existed
        self.camera_config = camera
        self.view = view
        self.latency_s = latency_s
        self.camera = SyntheticCamera(camera, view, np.random.default_rng(render_seed))
        self.clock = FrameClock(camera, t0_s, np.random.default_rng(clock_seed))
        # refine=False: hits at the pulse's rising edge, as a real rig reports them;
        # refine=True smooths a pulse's frames back to its onset, so its hit waits for the pulse's end.
        if refine:
            # The pipeline imports its Kalman smoother (filterpy, scipy) on the first
            # multi-frame pulse; import it now so the camera thread never stalls on it.
            import sensors.tracking  # noqa: F401
        # The real path: the board shown and photographed before the first frame, a fitted
        # mapping (and the projection mask it implies), never the view's exact homography.
        # (``calibration``: the same camera's fit from earlier in the session, after a restart.)
        self.calibration = calibration or calibrate_geometry(self.camera, camera, view, t0_s - 1.0, seed=board_seed)
        self.pipeline = LaserPipeline(config=detector_config, homography=self.calibration.mapping,
                                      latency_s=latency_s, refine=refine)
        self.device_clock_offset_s = device_clock_offset_s  # the camera's own clock started earlier
        self.keep_images = keep_images
        self.stats = RigStats()
        self._pulses: list[Pulse] = []
        self._patches: list[Patch] = []
        self._lock = threading.Lock()
        self._next: FrameTiming = self.clock.next()

    # -- inputs (thread-safe) ---------------------------------------------------
    def add_pulses(self, pulses) -> None:
        with self._lock:
            self._pulses.extend(pulses)

    def add_patches(self, patches) -> None:
        with self._lock:
            self._patches.extend(patches)

    # -- frames -------------------------------------------------------------------
    @property
    def next_timing(self) -> FrameTiming:
        """The next frame the camera will expose (dropped or not)."""
        return self._next

    def process_until(self, t_s: float, lit_until_s: float = float("inf")) -> list[ProcessedFrame]:
        """Expose every frame whose arrival time is <= t_s; detect the delivered ones.
        ``lit_until_s``: the light is known up to then (every pulse starting before it
        has been added), so a frame whose exposure ends later waits."""
        out = []
        while self._next.t_arrival_s <= t_s and self._next.t_end_s <= lit_until_s:
            pf = self._process(self._next)
            self._next = self.clock.next()
            if pf is not None:
                out.append(pf)
        return out

    def _process(self, ft: FrameTiming) -> ProcessedFrame | None:
        st = self.stats
        st.exposed += 1
        with self._lock:
            # Forget light that ended before this exposure: it can never be seen again.
            self._pulses = [p for p in self._pulses if p.t_on_s + p.duration_s > ft.t_start_s]
            self._patches = [p for p in self._patches if p.t_off_s > ft.t_start_s]
            pulses = [p for p in self._pulses if p.t_on_s < ft.t_end_s]
            patches = [p for p in self._patches if p.t_on_s < ft.t_end_s]
        if ft.dropped:
            st.dropped += 1
            return None
        img = self.camera.render(ft.t_start_s, ft.t_end_s, pulses, patches)
        frame = Frame(image=img, index=ft.index,
                      t_device_ns=int(round((ft.t_start_s + self.device_clock_offset_s) * NS)),
                      t_arrival_ns=int(round(ft.t_arrival_s * NS)),
                      exposure_s=self.camera_config.exposure_s)
        hits = self.pipeline.process(frame)
        det = self.pipeline.last_detections
        st.delivered += 1
        st.hits += len(hits)
        st.suppressed += int(det.status == "suppressed")
        st.last_status, st.last_reason = det.status, det.reason
        st.level_sum += float(img[::8, ::8].mean())
        return ProcessedFrame(ft, frame, det, hits, img if self.keep_images else None)

    def exposure_end_ns(self, hit: Hit) -> int:
        """When the exposure of ``hit``'s onset frame ended, on the session clock (the camera's truth)."""
        start = hit.t_device_ns / NS - self.device_clock_offset_s
        return int(round((start + self.camera_config.exposure_s) * NS))

    def flush(self) -> list[Hit]:
        return self.pipeline.flush()
