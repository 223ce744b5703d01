"""Camera source: timestamps, counters, gaps and duplicates (video files written with PyAV)."""

import fractions

import av
import cv2
import numpy as np
import pytest

from motorlab.errors import BadInput
from sensors.camera import CameraSource


def write_mkv(path, frame_numbers, fps=30):
    c = av.open(str(path), "w")
    s = c.add_stream("ffv1", rate=fps)
    s.width, s.height, s.pix_fmt = 64, 48, "gray"
    s.time_base = fractions.Fraction(1, 1000)
    for i in frame_numbers:
        f = av.VideoFrame.from_ndarray(np.full((48, 64), (i * 10) % 256, np.uint8), format="gray")
        f.pts = int(round(i * 1000 / fps))
        f.time_base = s.time_base
        for p in s.encode(f):
            c.mux(p)
    for p in s.encode():
        c.mux(p)
    c.close()


def test_file_frames_keep_container_time_counter_and_arrival(tmp_path):
    p = tmp_path / "v.mkv"
    write_mkv(p, range(6))
    with CameraSource(p) as src:
        frames = list(src)
    assert [f.index for f in frames] == list(range(6))
    assert [f.t_device_ns for f in frames] == pytest.approx([i * 1e9 / 30 for i in range(6)], abs=1e6)  # mkv: ms resolution
    arrivals = [f.t_arrival_ns for f in frames]
    assert arrivals == sorted(arrivals)
    assert frames[3].image.dtype == np.uint8 and frames[3].image.ndim == 2 and frames[3].image[0, 0] == 30


def test_gap_in_timestamps_advances_the_index(tmp_path):
    p = tmp_path / "gap.mkv"
    write_mkv(p, [0, 1, 2, 5, 6, 9])
    with CameraSource(p) as src:
        frames = list(src)
        assert src.stats.dropped == 4
    assert [f.index for f in frames] == [0, 1, 2, 5, 6, 9]


class _FakeCap:
    """A capture that re-delivers buffers, as some drivers do."""

    def __init__(self, items):
        self.items = list(items)
        self.ms = 0.0

    def read(self):
        if not self.items:
            return False, None
        self.ms, img = self.items.pop(0)
        return True, img

    def get(self, prop):
        return self.ms if prop == cv2.CAP_PROP_POS_MSEC else 30.0

    def release(self):
        pass


def test_duplicates_are_dropped_and_counted(tmp_path):
    p = tmp_path / "v.mkv"
    write_mkv(p, range(2))
    src = CameraSource(p)
    a, b = np.zeros((4, 4), np.uint8), np.ones((4, 4), np.uint8)
    src.cap = _FakeCap([(0.0, a), (33.3, b), (33.3, b), (66.7, a)])
    frames = list(src)
    assert [f.index for f in frames] == [0, 1, 2] and src.stats.duplicates == 1


def test_unreadable_sources_are_bad_input(tmp_path):
    with pytest.raises(BadInput, match="not found"):
        CameraSource(tmp_path / "nothing.avi")
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"\0" * 1000)
    with pytest.raises(BadInput, match="cannot read"):
        CameraSource(junk)
