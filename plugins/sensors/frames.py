"""The camera frame as every stage of the laser pipeline sees it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Frame:
    """One grey camera image with its timing.

    ``index`` counts frames delivered by the source (gaps show as jumps);
    ``t_device_ns`` is the driver's or container's own timestamp when there is
    one (its own clock, never rewritten); ``t_arrival_ns`` is when the host got
    the frame, on the session clock; ``exposure_s`` the exposure time.
    """

    image: np.ndarray  # uint8, H x W
    index: int
    t_device_ns: int | None = None
    t_arrival_ns: int = 0
    exposure_s: float = 1.0 / 30.0


def exposure_midpoint_ns(frame: Frame) -> int:
    """Session-clock time of the middle of the frame's exposure, as far as the
    host can tell: arrival minus half the exposure.

    Whatever is left of the camera's delay (readout, transport, the display
    for a self-test flash) is the calibrated round-trip ``latency_s``, which
    must be measured against this same timestamp (see README.md).
    """
    return int(frame.t_arrival_ns - round(frame.exposure_s * 0.5e9))
