"""Round-trip latency from display flashes seen by the camera (`platform selftest`).

The display turns a patch on at known flip times; the camera sees it some
frames later. For each flash take the first delivered frame that shows the
patch. With the camera's frame grid fitted from all arrivals (which removes
arrival jitter; the frame counter tells which frames were dropped):

- if that frame shows the patch only partly (brightness ratio r < 0.9), the
  light came on inside its exposure, r * exposure before the exposure ended,
  so the physical round trip (screen change -> ... -> arrival, minus the part
  of the exposure after the change) is exactly  arrival - flip - r * exposure;
- if it shows it fully, the light came on between the previous delivered
  dark frame's exposure end and this one's start: an interval for the round
  trip. Used only when too few flashes landed inside an exposure.

The median of the per-flash estimates is the physical round trip
``round_trip_s`` = display lag + (exposure end -> arrival). The pipeline's
``latency_s`` (sensors/README.md: event -> exposure-midpoint estimate of the
first frame showing it, on average) adds the mean frame-phase term
(period - exposure) / 2 (see ``camera_rig.expected_latency_s``).

``simulate_flash_test`` produces the observations on the synthetic camera
with a simulated clock, so the measurement runs in well under a second.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .camera_model import CameraConfig, FrameClock, Patch, SyntheticCamera
from .geometry import ViewGeometry

NS = 1_000_000_000
SEEN_RATIO = 0.1  # a frame shows the patch when it is this far from dark to lit
PARTIAL_RATIO = 0.9  # below this the light came on inside the exposure
MIN_FLASHES = 20
MAX_ROUND_TRIP_S = 0.45  # flashes are spaced so that a longer round trip would be ambiguous


@dataclass(frozen=True)
class FrameObservation:
    index: int  # the camera's frame counter (gaps = dropped frames)
    t_arrival_ns: int
    level: float  # mean brightness of the patch region


@dataclass
class LatencyResult:
    latency_s: float  # pipeline convention: event -> exposure-midpoint estimate, on average
    round_trip_s: float  # physical: display change -> frame arrival minus the exposure after it
    p5_s: float  # spread of the per-flash latency (pipeline convention, raw arrivals)
    p95_s: float
    n: int  # flashes used
    n_partial: int  # of which seen mid-exposure (exact timing)
    dropped_fraction: float
    frame_period_s: float
    exposure_s: float
    method: str
    per_flash_s: list[float] = field(default_factory=list)

    def as_dict(self) -> dict:
        return asdict(self)


def fit_frame_grid(obs: list[FrameObservation]) -> tuple[float, float]:
    """(period_ns, offset_ns) of arrival ~ offset + period * index.

    Least squares over every delivered frame (the counter spans the dropped
    ones), then once more without arrivals more than 4 robust SDs off (a
    stalled USB transfer): the jitter averages out over hundreds of frames.
    """
    idx = np.array([o.index for o in obs], float)
    arr = np.array([o.t_arrival_ns for o in obs], float)
    keep = np.ones(len(idx), bool)
    for _ in range(2):
        period, offset = np.polyfit(idx[keep], arr[keep], 1)
        resid = arr - (offset + period * idx)
        mad = float(np.median(np.abs(resid[keep] - np.median(resid[keep])))) * 1.4826
        keep = np.abs(resid) <= max(4.0 * mad, 1e5)
    return float(period), float(offset)


def estimate_latency(obs: list[FrameObservation], flips_ns: list[int], exposure_s: float) -> LatencyResult:
    """Round-trip latency from frames (in order) and the flip times that turned the patch on."""
    if len(obs) < 10:
        raise ValueError(f"latency self-test: only {len(obs)} frames arrived; need at least 10")
    obs = sorted(obs, key=lambda o: o.index)
    idx = np.array([o.index for o in obs])
    arr_raw = np.array([o.t_arrival_ns for o in obs], float)
    lev = np.array([o.level for o in obs], float)
    period, offset = fit_frame_grid(obs)
    arr = offset + period * idx  # de-jittered arrivals
    lo, hi = np.percentile(lev, 5), np.percentile(lev, 95)
    if not hi - lo > 1.0:
        raise ValueError("latency self-test: the camera never saw the flashing patch (no brightness change)")
    ratio = (lev - lo) / (hi - lo)
    e_ns = exposure_s * NS

    exact, bounds, raw = [], [], []
    for t_on in flips_ns:
        after = np.nonzero((arr_raw > t_on) & (ratio > SEEN_RATIO))[0]
        if not len(after):
            continue
        k = after[0]
        before = np.nonzero((arr_raw <= arr_raw[k]) & (idx < idx[k]) & (ratio <= SEEN_RATIO))[0]
        if not len(before):
            continue  # no dark frame before it: cannot tell when the light came on
        kp = before[-1]
        s = arr[k] - t_on
        raw.append((arr_raw[k] - e_ns / 2 - t_on) / NS)
        if ratio[k] < PARTIAL_RATIO:
            exact.append((s - min(ratio[k], 1.0) * e_ns) / NS)
        else:
            bounds.append(((s - (idx[k] - idx[kp]) * period) / NS, (s - e_ns) / NS))
    n = len(exact) + len(bounds)
    if n == 0:
        raise ValueError("latency self-test: no flash was seen after a dark frame")
    if len(exact) >= 3:
        round_trip = float(np.median(exact))
        method = f"median of {len(exact)} flashes seen mid-exposure (partial brightness), frame grid fitted to {len(obs)} arrivals"
    else:
        lo_b = max(b[0] for b in bounds + [(x, x) for x in exact])
        hi_b = min(b[1] for b in bounds + [(x, x) for x in exact])
        round_trip = 0.5 * (lo_b + hi_b) if lo_b <= hi_b else float(np.median([0.5 * (a + b) for a, b in bounds]))
        method = f"intersection of {n} flash onset intervals, frame grid fitted to {len(obs)} arrivals"
    span = idx[-1] - idx[0] + 1
    latency = round_trip + 0.5 * (period / NS - exposure_s)
    return LatencyResult(
        latency_s=latency, round_trip_s=round_trip,
        p5_s=float(np.percentile(raw, 5)), p95_s=float(np.percentile(raw, 95)), n=n, n_partial=len(exact),
        dropped_fraction=float(1.0 - len(obs) / span), frame_period_s=period / NS, exposure_s=exposure_s,
        method=method, per_flash_s=[float(x) for x in raw],
    )


# ---------------------------------------------------------------------------
# The simulated rig's side of the test
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class SimulatedFlashRig:
    round_trip_s: float = 0.1  # display lag + (exposure end -> arrival)
    display_lag_s: float = 0.02
    drop_rate: float = 0.0
    jitter_s: float = 0.002
    fps: float = 30.0
    exposure_s: float = 0.02
    display_hz: float = 60.0
    camera_size: tuple[int, int] = (160, 120)  # only the patch brightness matters

    def camera_config(self) -> CameraConfig:
        return CameraConfig(fps=self.fps, exposure_s=self.exposure_s, delay_s=self.round_trip_s - self.display_lag_s,
                            jitter_s=self.jitter_s, drop_rate=self.drop_rate)


def simulate_flash_test(rig: SimulatedFlashRig, n_flashes: int = 30, seed: int = 0
                        ) -> tuple[list[FrameObservation], list[int], float]:
    """Flash a patch ``n_flashes`` times on a simulated clock; return (frames, flip times, exposure)."""
    if not rig.display_lag_s <= rig.round_trip_s <= MAX_ROUND_TRIP_S:
        raise ValueError(f"simulated round trip {rig.round_trip_s} s must lie in [display lag {rig.display_lag_s} s, {MAX_ROUND_TRIP_S} s]")
    if rig.display_lag_s > rig.round_trip_s:
        raise ValueError(f"display lag {rig.display_lag_s} s exceeds the round trip {rig.round_trip_s} s")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 7]))
    cam_cfg = rig.camera_config()
    view = ViewGeometry(camera_size=rig.camera_size)
    camera = SyntheticCamera(cam_cfg, view, rng)
    clock = FrameClock(cam_cfg, t0_s=float(rng.uniform(0, 1.0 / rig.fps)), rng=rng)
    vsync = 1.0 / rig.display_hz
    pw, ph = view.projector_size
    x0, y0, x1, y1 = pw / 2 - 150, ph / 2 - 150, pw / 2 + 150, ph / 2 + 150
    patches, flips = [], []
    t = 0.5  # let the camera settle
    for _ in range(n_flashes):
        t_flip = math.ceil((t + float(rng.uniform(0, 0.1))) / vsync) * vsync  # flips land on vsync
        on_s = 4.0 / rig.fps
        patches.append(Patch(x0, y0, x1, y1, t_flip + rig.display_lag_s, t_flip + rig.display_lag_s + on_s))
        flips.append(int(round(t_flip * NS)))
        # Dark long enough that no frame of this flash can arrive after the next flip.
        t = t_flip + on_s + MAX_ROUND_TRIP_S + float(rng.uniform(0.0, 0.15))
    t_end = t + rig.round_trip_s + 0.2
    mask = camera._patch_mask(patches[0]) > 0
    obs = []
    while True:
        ft = clock.next()
        if ft.t_start_s > t_end:
            break
        if ft.dropped:
            continue
        live = [p for p in patches if p.t_on_s < ft.t_end_s and p.t_off_s > ft.t_start_s]
        img = camera.render(ft.t_start_s, ft.t_end_s, (), live)
        obs.append(FrameObservation(ft.index, int(round(ft.t_arrival_s * NS)), float(img[mask].mean())))
    return obs, flips, cam_cfg.exposure_s
