"""The nir_camera sensor plugin on a video-file source."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import json
import time

import cv2
import numpy as np
import pytest

from motorlab.api import SensorContext
from motorlab.clock import SessionClock
from motorlab.errors import BadInput
from sensors.nir_camera import NIRCameraSensor
from sensors.synthetic_views import SpotScene
from tests.conftest import check_sensor_under_load

FPS = 30.0
PULSES = {18: (200.0, 150.0), 30: (450.0, 320.0), 31: (450.0, 320.0)}


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    path = tmp_path_factory.mktemp("nir") / "clip.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (640, 480), False)
    scene = SpotScene(noise_sd=2.0, seed=31)
    for i in range(42):
        p = PULSES.get(i)
        w.write(scene.frame(i, [(p[0], p[1], 50.0, 1.3)] if p else []))
    w.release()
    return path


def run_to_end(sensor, timeout_s=120.0):
    """Poll until the source has ended (a generous deadline: 42 frames take 1.4 s unloaded)."""
    events = []
    sensor.start()
    t_end = time.monotonic() + timeout_s
    ended = False
    while not ended and time.monotonic() < t_end:
        events += sensor.poll()
        ended = sensor.health().reason.startswith("source ended")
        time.sleep(0.01)
    sensor.stop()
    assert ended, f"the video did not end within {timeout_s} s: {sensor.health().reason}"
    return events + sensor.poll()


def test_passes_the_core_sensor_check(video):
    rep = check_sensor_under_load(NIRCameraSensor, {"source": str(video)}, seconds=1.0)
    assert rep is not None


def test_hits_from_video_with_calibration_and_latency(video, tmp_path):
    H = [[2.0, 0.0, 10.0], [0.0, 1.5, 20.0], [0.0, 0.0, 1.0]]
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"homography": H, "camera_size": [640, 480], "projector_size": [1300, 760], "latency_s": 0.04}))
    clock = SessionClock()
    s = NIRCameraSensor()
    s.configure({"source": str(video), "calibration": str(cal), "emit_spots": True, "frame_stats_every": 10,
                 "realtime": False}, SensorContext(clock=clock))
    events = run_to_end(s)
    hits = [e for e in events if e.kind == "hit"]
    assert [e.data["frame"] for e in hits] == [18, 30]
    for e in hits:
        x, y = PULSES[e.data["frame"]]
        assert e.data["x"] == pytest.approx(2 * x + 10, abs=1.0) and e.data["y"] == pytest.approx(1.5 * y + 20, abs=1.0)
        assert e.data["projector_px"] and e.data["latency_s"] == 0.04
        # t_ns: the onset frame's exposure midpoint minus the calibrated latency
        assert e.t_ns == e.data["onset_arrival_ns"] - int(round(0.5e9 / FPS)) - 40_000_000
    # hits leave at their rising edge: the onset frame itself (the pulse at 30 lasts 2 frames)
    assert [e.data["n_frames"] for e in hits] == [1, 1]
    assert all(e.t_arrival_ns == e.data["onset_arrival_ns"] for e in hits)
    kinds = {e.kind for e in events}
    assert {"hit", "spot", "frame", "status"} <= kinds
    assert any("ok" in e.data.get("message", "") for e in events if e.kind == "status")
    h = s.health()
    assert h.last_frame_ns is not None and h.stats["frames"] == 42


def test_bad_settings_are_bad_input(video, tmp_path):
    ctx = SensorContext(clock=SessionClock())
    with pytest.raises(BadInput, match=r"sensor nir_camera: unknown setting\(s\) sourse; valid: source, exposure_s, gain"):
        NIRCameraSensor().configure({"sourse": "0"}, ctx)
    with pytest.raises(BadInput, match="neither a camera index"):
        NIRCameraSensor().configure({"source": str(tmp_path / "missing.avi")}, ctx)
    with pytest.raises(BadInput, match=r"sensor nir_camera: setting k_sigma=0.5 is below the minimum; valid: a finite number >= 3"):
        NIRCameraSensor().configure({"source": str(video), "k_sigma": 0.5}, ctx)
    bad = tmp_path / "bad.json"
    bad.write_text("[[1, 2], [3, 4]]")
    with pytest.raises(BadInput, match="3 lists of 3"):
        NIRCameraSensor().configure({"source": str(video), "calibration": str(bad)}, ctx)


def test_video_paced_like_a_live_camera(video):
    """realtime=True: frames never arrive before their time in the file (late only on an overloaded machine)."""
    clock = SessionClock()
    s = NIRCameraSensor()
    s.configure({"source": str(video), "emit_spots": True}, SensorContext(clock=clock))
    events = run_to_end(s)
    spots = [e for e in events if e.kind == "spot"]
    assert {e.data["frame"] for e in spots} >= {18, 30, 31}
    first = next(e for e in spots if e.data["frame"] == 18)
    later = next(e for e in spots if e.data["frame"] == 30)
    assert (later.t_arrival_ns - first.t_arrival_ns) * 1e-9 >= 12 / FPS - 0.01
