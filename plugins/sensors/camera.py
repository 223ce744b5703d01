"""Camera source: OpenCV capture from a device index or any video file.

Every frame keeps three clocks apart (never overwriting one with another):
its counter, the driver's or container's own timestamp
(``CAP_PROP_POS_MSEC``: the buffer time for a camera, the presentation time
for a file), and the host arrival time on the session clock.

Gaps (a device timestamp step above 1.5 frame periods) advance the frame
index by the frames missed, so the latch sees that frames are missing rather
than that the laser was off. Duplicates (the same timestamp, or the very
same image, delivered twice) are dropped and counted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import cv2
import numpy as np

from motorlab.errors import BadInput

from .frames import Frame


@dataclass
class SourceStats:
    delivered: int = 0
    dropped: int = 0  # frames missing according to the device timestamps
    duplicates: int = 0
    exposure_set: bool | None = None  # None: not asked; False: the backend refused
    gain_set: bool | None = None
    notes: list[str] = field(default_factory=list)


class CameraSource:
    """``CameraSource(0)`` or ``CameraSource("clip.avi")``; iterate for ``Frame``s.

    ``exposure_s`` / ``gain`` are applied where the backend allows it
    (``stats.exposure_set`` says whether it did). ``clock`` is a
    ``motorlab.clock.SessionClock`` (arrival times); ``realtime=True`` paces a
    video file at its frame rate, as a live camera would deliver it.
    """

    def __init__(self, source: int | str | Path, exposure_s: float | None = None, gain: float | None = None,
                 clock=None, realtime: bool = False, fps: float | None = None):
        self.source = source
        self.clock = clock
        self.realtime = realtime
        self.stats = SourceStats()
        self.is_file = not isinstance(source, int)
        if self.is_file:
            p = Path(source)
            if not p.is_file():
                raise BadInput(f"{p}: video file not found")
            self.cap = cv2.VideoCapture(str(p))
        else:
            self.cap = cv2.VideoCapture(int(source))
        if not self.cap.isOpened():
            what = f"{source}: OpenCV cannot read this video file (unknown container or codec)" if self.is_file else \
                f"camera device {source}: cannot be opened (no such device, or in use by another program)"
            raise BadInput(what)
        reported = self.cap.get(cv2.CAP_PROP_FPS)
        self.fps = float(fps or (reported if reported and np.isfinite(reported) and 1 <= reported <= 2000 else 30.0))
        if not self.is_file:
            if exposure_s is not None:
                # V4L2 wants manual mode (1) before an absolute exposure; other backends ignore it.
                # V4L2's absolute exposure is in units of 100 us.
                self.cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)
                self.stats.exposure_set = bool(self.cap.set(cv2.CAP_PROP_EXPOSURE, float(exposure_s) * 1e4))
                if not self.stats.exposure_set:
                    self.stats.notes.append("backend refused manual exposure; the camera's own setting applies")
            if gain is not None:
                self.stats.gain_set = bool(self.cap.set(cv2.CAP_PROP_GAIN, float(gain)))
                if not self.stats.gain_set:
                    self.stats.notes.append("backend refused the gain setting")
        self.exposure_s = float(exposure_s) if exposure_s is not None else 1.0 / self.fps
        self._index = -1
        self._last_ts: int | None = None
        self._last_img: np.ndarray | None = None
        self._t0_perf = time.perf_counter()
        self._first_ts: int | None = None

    @property
    def frame_size(self) -> tuple[int, int]:
        return int(self.cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(self.cap.get(cv2.CAP_PROP_FRAME_HEIGHT))

    def _now_ns(self) -> int:
        return self.clock.now_ns() if self.clock is not None else time.perf_counter_ns()

    def read(self) -> Frame | None:
        """The next frame, or None at the end of a file / when the camera stops."""
        while True:
            ok, img = self.cap.read()
            if not ok or img is None:
                return None
            arrival = self._now_ns()
            ms = self.cap.get(cv2.CAP_PROP_POS_MSEC)
            # A file's first frame is at 0 ms; a camera reporting 0 has no timestamps.
            valid = ms is not None and np.isfinite(ms) and (ms > 0 or (self.is_file and self._index < 0))
            ts = int(round(ms * 1e6)) if valid else None
            if img.ndim == 3:
                img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
            if self._is_duplicate(ts, img):
                self.stats.duplicates += 1
                continue
            step = 1
            period_ns = 1e9 / self.fps
            if ts is not None and self._last_ts is not None:
                missed = int(round((ts - self._last_ts) / period_ns)) - 1
                if (ts - self._last_ts) > 1.5 * period_ns and missed > 0:
                    self.stats.dropped += missed
                    step += missed
            self._index += step
            self._last_ts, self._last_img = ts, img
            if self.realtime and self.is_file and ts is not None:
                if self._first_ts is None:
                    self._first_ts = ts
                    self._t0_perf = time.perf_counter()
                wait = (ts - self._first_ts) * 1e-9 - (time.perf_counter() - self._t0_perf)
                if wait > 0:
                    time.sleep(wait)
                arrival = self._now_ns()
            self.stats.delivered += 1
            return Frame(image=img, index=self._index, t_device_ns=ts, t_arrival_ns=arrival, exposure_s=self.exposure_s)

    def _is_duplicate(self, ts, img) -> bool:
        if self._last_img is None:
            return False
        if ts is not None and self._last_ts is not None and ts == self._last_ts:
            return True
        # A driver re-delivering its last buffer: the same bytes, sensor noise makes real repeats impossible.
        return img.shape == self._last_img.shape and ts is None and np.array_equal(img, self._last_img)

    def __iter__(self) -> Iterator[Frame]:
        while True:
            f = self.read()
            if f is None:
                return
            yield f

    def close(self) -> None:
        self.cap.release()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
