"""`platform detect` on synthetic videos written with cv2.VideoWriter (lossless FFV1)."""

import csv
import json

import cv2
import numpy as np
import pytest

from motorlab.cli import main
from sensors.synthetic_views import SpotScene
from tests.conftest import assert_unwritable_outputs_refused

FPS = 30.0
# frame -> spots (x, y, amplitude, sigma); pulse lengths 1, 3 and 2 frames, two 100 ms apart
PULSES = {
    3: [(500.0, 60.0, 40.0, 1.3)],  # in the opening frames, before any warm-up could finish
    20: [(120.5, 90.25, 40.0, 1.3)],
    35: [(400.0, 300.0, 60.0, 1.3)], 36: [(400.0, 300.0, 60.0, 1.3)], 37: [(400.0, 300.0, 60.0, 1.3)],
    50: [(250.0, 380.0, 20.0, 1.3)], 51: [(250.0, 380.0, 20.0, 1.3)],
    54: [(250.0, 380.0, 20.0, 1.3)],  # 4 frames = 133 ms after the previous onset, same place
}
TRUTH = [(3, 500.0, 60.0), (20, 120.5, 90.25), (35, 400.0, 300.0), (50, 250.0, 380.0), (54, 250.0, 380.0)]


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    path = tmp_path_factory.mktemp("vid") / "laser.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (640, 480), False)
    assert w.isOpened()
    scene = SpotScene(noise_sd=2.0, seed=21, flicker_amplitude=0.03)
    for i in range(70):
        w.write(scene.frame(i, PULSES.get(i, [])))
    w.release()
    return path


def read_rows(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_detect_finds_each_pulse_once_at_its_onset(video, tmp_path):
    out = tmp_path / "hits.csv"
    assert main(["detect", str(video), "-o", str(out)]) == 0
    rows = read_rows(out)
    assert len(rows) == len(TRUTH)
    for r, (frame, x, y) in zip(rows, TRUTH):
        assert int(r["frame"]) == frame
        assert float(r["t"]) == pytest.approx(frame / FPS, abs=1e-6)
        assert np.hypot(float(r["x"]) - x, float(r["y"]) - y) < 0.5
    assert [int(r["n_frames"]) for r in rows] == [1, 1, 3, 2, 1]


def test_detect_with_homography_reports_projector_px(video, tmp_path):
    H = np.array([[2.0, 0.1, 5.0], [0.05, 1.9, -3.0], [1e-5, 2e-5, 1.0]])
    hpath = tmp_path / "H.json"
    hpath.write_text(json.dumps(H.tolist()))
    out = tmp_path / "hits.csv"
    assert main(["detect", str(video), "--homography", str(hpath), "-o", str(out)]) == 0
    rows = read_rows(out)
    assert len(rows) == len(TRUTH)
    for r, (_, x, y) in zip(rows, TRUTH):
        p = H @ [x, y, 1.0]
        assert np.hypot(float(r["x"]) - p[0] / p[2], float(r["y"]) - p[1] / p[2]) < 1.0
        assert np.hypot(float(r["x_cam"]) - x, float(r["y_cam"]) - y) < 0.5


def test_detect_bad_inputs_exit_2(video, tmp_path, capsys):
    out = tmp_path / "hits.csv"
    assert main(["detect", str(tmp_path / "none.avi"), "-o", str(out)]) == 2
    junk = tmp_path / "junk.avi"
    junk.write_bytes(b"this is not a video" * 100)
    assert main(["detect", str(junk), "-o", str(out)]) == 2
    for content in ("[[1,0,0],[0,1,0]]", "[[1,0,0],[0,1,0],[1,0,0]]", "[[1,0,0],[0,Infinity,0],[0,0,1]]"):
        h = tmp_path / "h.json"
        h.write_text(content)
        assert main(["detect", str(video), "--homography", str(h), "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "homography" in err
    assert not out.exists()


def test_detect_output_path_checked_before_reading_the_video(tmp_path, capsys):
    video = tmp_path / "never_read.avi"
    assert_unwritable_outputs_refused(lambda out: main(["detect", str(video), "-o", str(out)]), tmp_path, capsys, "h.csv")


@pytest.mark.parametrize("seed", [1, 2])
def test_plain_noise_in_the_opening_frames_is_never_a_hit(tmp_path, seed):
    """Gaussian noise (sd 3 DN) with three pulses: exactly those three are found.

    With seed 1 the background primed from the first 15 frames used to
    underestimate one pixel's spread and report a 4.4-sigma noise excursion at
    frame 5 as a hit."""
    rng = np.random.default_rng(seed)
    path = tmp_path / "noise.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), FPS, (320, 240), False)
    pulses = {20: (100.3, 80.7), 21: (100.3, 80.7), 50: (200.5, 150.2), 80: (60.0, 200.0), 81: (60.0, 200.0)}
    yy, xx = np.mgrid[0:240, 0:320]
    for i in range(110):
        img = 20 + rng.normal(0, 3, (240, 320))
        if i in pulses:
            x, y = pulses[i]
            img += 200 * np.exp(-((xx - x) ** 2 + (yy - y) ** 2) / (2 * 1.5**2))
        w.write(np.clip(img, 0, 255).astype(np.uint8))
    w.release()
    out = tmp_path / "hits.csv"
    assert main(["detect", str(path), "-o", str(out)]) == 0
    rows = read_rows(out)
    assert [int(r["frame"]) for r in rows] == [20, 50, 80]
    for r, (x, y) in zip(rows, [pulses[20], pulses[50], pulses[80]]):
        assert abs(float(r["x"]) - x) < 0.25 and abs(float(r["y"]) - y) < 0.25
