"""The simulated rig calibrates itself the way a lab rig does, at session start.

- Geometry: the synthetic projector shows the ChArUco board of
  ``sensors.calibration``; the synthetic camera photographs it over a few
  exposures (ambient drift, flicker and noise as in every frame);
  ``calibrate_from_image`` fits camera -> projector from their median and
  refuses a poor fit, exactly as ``platform calibrate`` does. The sensor maps
  hits with that fitted mapping, never the exact one; the exact one is used
  only to report how far the fit is from the truth.
- Latency: the flash round trip of ``platform selftest`` on this rig's own
  camera (fps, exposure, delay, jitter, drops) and display lag, or the
  ``latency_s`` of a ``platform selftest -o`` result file.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motorlab.errors import BadInput

from ..calibration import BoardLayout, CalibrationResult, calibrate_from_image
from .camera_model import CameraConfig, SyntheticCamera
from .flash_latency import MAX_ROUND_TRIP_S, SimulatedFlashRig, estimate_latency, simulate_flash_test
from .geometry import ViewGeometry, apply

BOARD_FRAMES = 5  # exposures of the board, median-combined (as `platform calibrate --camera` does with 8)
FLASHES = 30  # as `platform selftest`


@dataclass
class RigCalibration:
    result: CalibrationResult
    frames: int
    error_vs_exact_px: dict[str, float]  # fitted vs exact mapping over the projection, projector px
    info: dict[str, Any] = field(default_factory=dict)

    @property
    def mapping(self):
        return self.result.mapping


def error_vs_exact(mapping, view: ViewGeometry, n: int = 17) -> dict[str, float]:
    """Distance (projector px) between the fitted mapping and the truth on a grid over the projection."""
    pw, ph = view.projector_size
    grid = np.stack(np.meshgrid(np.linspace(2, pw - 2, n), np.linspace(2, ph - 2, n)), -1).reshape(-1, 2)
    err = np.hypot(*(mapping(apply(view.projector_to_camera(), grid)) - grid).T)
    return {"mean": float(err.mean()), "p95": float(np.percentile(err, 95)), "max": float(err.max())}


def calibrate_geometry(camera: SyntheticCamera, config: CameraConfig, view: ViewGeometry, t_start_s: float,
                       frames: int = BOARD_FRAMES, seed=0) -> RigCalibration:
    """Show the board, capture ``frames`` exposures, fit and check the mapping.

    The board frames' noise comes from ``seed``, not from the camera's own
    stream, so the session's laser frames are the same with or without it.
    """
    rng = np.random.default_rng(seed)
    layout = BoardLayout(projector_size=tuple(view.projector_size))
    light = camera.projection_light(layout.image())
    shots = []
    for k in range(frames):
        t0 = t_start_s + k * config.period_s
        shots.append(camera.render(t0, t0 + config.exposure_s, extra=light, rng=rng))
    image = np.median(np.stack(shots), axis=0).astype(np.uint8)
    source = f"simulated_rig: ChArUco board on the synthetic projector, median of {frames} synthetic camera frames"
    res = calibrate_from_image(image, layout, source=source)
    err = error_vs_exact(res.mapping, view)
    info = {
        "source": source, "frames": frames, "camera_size": list(view.camera_size),
        "n_corners": res.n_corners, "coverage": res.coverage, "inlier_fraction": res.inlier_fraction,
        "residual_px": {"mean": res.mean_px, "p95": res.p95_px, "max": float(np.max(res.residuals_px))},
        "camera_upside_down": res.upside_down, "error_vs_exact_px": err,
        "homography": np.asarray(res.mapping.homography).tolist(),
    }
    return RigCalibration(res, frames, err, info)


def measure_latency(config: CameraConfig, display_lag_s: float, seed) -> dict[str, Any]:
    """`platform selftest`'s flash round trip on this rig: its result dict (``latency_s`` ...)."""
    round_trip = display_lag_s + config.delay_s
    if round_trip > MAX_ROUND_TRIP_S:
        raise BadInput(
            f"sensor simulated_rig: display_lag_s + camera_delay_s = {round_trip:.3f} s is longer than the "
            f"self-test can time ({MAX_ROUND_TRIP_S} s); valid: a shorter round trip, or latency_s / latency_file")
    flash = SimulatedFlashRig(round_trip_s=round_trip, display_lag_s=display_lag_s, drop_rate=config.drop_rate,
                              jitter_s=config.jitter_s, fps=config.fps, exposure_s=config.exposure_s)
    obs, flips, exposure = simulate_flash_test(flash, n_flashes=FLASHES, seed=int(np.random.SeedSequence(seed).generate_state(1)[0]))
    out = estimate_latency(obs, flips, exposure).as_dict()
    out.pop("per_flash_s", None)
    out["source"] = f"platform selftest flash round trip on this rig ({FLASHES} flashes, at session start)"
    return out


def read_latency_file(path: str) -> dict[str, Any]:
    """``latency_s`` from a `platform selftest -o` result (or a calibration file that has it)."""
    p = Path(path)
    where = f"sensor simulated_rig: latency_file {p}"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInput(f"{where}: file not found; valid: the JSON written by `platform selftest -o`") from None
    except (OSError, ValueError) as exc:
        raise BadInput(f"{where}: cannot be read as JSON ({exc}); valid: the JSON written by `platform selftest -o`") from None
    lat = data.get("latency_s") if isinstance(data, dict) else None
    if isinstance(lat, bool) or not isinstance(lat, (int, float)) or not 0 <= lat < 5:
        raise BadInput(f"{where}: field 'latency_s' must be a number of seconds in [0, 5), got {lat!r}; "
                       "valid: the JSON written by `platform selftest -o`")
    return {"latency_s": float(lat), "source": f"file {p}", **{k: data[k] for k in ("round_trip_s", "n", "method") if k in data}}
