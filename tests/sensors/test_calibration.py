"""ChArUco calibration on boards rendered through a simulated camera (known truth)."""

import json

import cv2
import numpy as np
import pytest

from motorlab.cli import main
from motorlab.errors import BadInput
from sensors.calibration import BoardLayout, CalibrationRefused, calibrate_from_image
from sensors.mapping import load_mapping
from sensors.synthetic_views import SimulatedCamera, default_view_homography
from tests.conftest import assert_unwritable_outputs_refused

LAYOUT = BoardLayout()


def grid_errors(cam: SimulatedCamera, mapping, step=25):
    """Error of the fitted camera->projector map over the whole projection (projector px)."""
    pw, ph = cam.projector_size
    gx, gy = np.meshgrid(np.arange(5, pw - 4, step, dtype=float), np.arange(5, ph - 4, step, dtype=float))
    P = np.stack([gx.ravel(), gy.ravel()], 1)
    C = cam.projector_to_camera(P)
    w, h = cam.camera_size
    seen = (C[:, 0] >= 0) & (C[:, 0] <= w - 1) & (C[:, 1] >= 0) & (C[:, 1] <= h - 1)
    assert seen.mean() > 0.95  # the whole projection is in view: the check covers it
    return np.hypot(*(mapping(C[seen]) - P[seen]).T)


CASES = {
    "oblique": dict(),
    "upside_down": dict(upside_down=True),
    "blur_noise": dict(blur_sigma=1.3, noise_sd=5.0),
    "steep_keystone": dict(H=default_view_homography(tilt=0.16)),
    "barrel_lens": dict(k1=-0.12, f_norm=640.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_calibration_accuracy_across_projection(case):
    cam = SimulatedCamera(**CASES[case])
    img = cam.view(LAYOUT.image(), seed=1)
    res = calibrate_from_image(img, LAYOUT, distortion=(case == "barrel_lens"))
    e = grid_errors(cam, res.mapping)
    assert e.mean() <= 1.0 and np.percentile(e, 95) <= 2.0, (e.mean(), np.percentile(e, 95))
    assert res.upside_down == (case == "upside_down")
    # the projection mask covers the projected area and little else
    mask = res.mapping.projection_mask()
    truth = np.zeros_like(mask)
    pw, ph = cam.projector_size
    corners = cam.projector_to_camera([[0, 0], [pw, 0], [pw, ph], [0, ph]])
    cv2.fillPoly(truth, [np.rint(corners).astype(np.int32)], 255)
    inter = np.count_nonzero(mask & truth)
    assert inter / np.count_nonzero(truth | mask) > 0.97


def test_lens_distortion_without_distortion_model_is_refused_with_advice():
    cam = SimulatedCamera(k1=-0.12, f_norm=640.0)
    with pytest.raises(CalibrationRefused, match="residual.*--distortion"):
        calibrate_from_image(cam.view(LAYOUT.image(), seed=2), LAYOUT)


def test_blank_image_is_refused_with_reason():
    with pytest.raises(CalibrationRefused, match="only 0 of .* corners found"):
        calibrate_from_image(np.full((480, 640), 40, np.uint8), LAYOUT)


def test_board_half_out_of_view_is_refused_for_coverage():
    # the camera sees only the left ~45 % of the projection
    H = default_view_homography()
    S = np.diag([2.0, 1.0, 1.0])
    cam = SimulatedCamera(H=S @ H)
    with pytest.raises(CalibrationRefused, match="cover only"):
        calibrate_from_image(cam.view(LAYOUT.image(), seed=3), LAYOUT)


def test_calibration_file_round_trip(tmp_path):
    cam = SimulatedCamera()
    res = calibrate_from_image(cam.view(LAYOUT.image(), seed=4), LAYOUT)
    p = tmp_path / "cal.json"
    res.mapping.save(p)
    data = json.loads(p.read_text())
    H = data["homography"]
    assert len(H) == 3 and all(len(r) == 3 for r in H)
    assert data["camera_size"] == [640, 480] and data["projector_size"] == [1280, 720]
    assert data["residual_px"]["mean"] < 1.0
    back = load_mapping(p)
    pts = np.array([[100.0, 100.0], [320.0, 240.0]])
    assert np.allclose(back(pts), res.mapping(pts))


def test_calibrate_cli(tmp_path, capsys):
    cam = SimulatedCamera(upside_down=True)
    photo = tmp_path / "photo.png"
    cv2.imwrite(str(photo), cam.view(LAYOUT.image(), seed=5))
    out = tmp_path / "cal.json"
    assert main(["calibrate", "--image", str(photo), "-o", str(out)]) == 0
    assert "upside down" in capsys.readouterr().out
    e = grid_errors(cam, load_mapping(out))
    assert e.mean() <= 1.0
    # writing the board to project
    board = tmp_path / "board.png"
    assert main(["calibrate", "--board-out", str(board)]) == 0
    assert cv2.imread(str(board), cv2.IMREAD_GRAYSCALE).shape == (720, 1280)


def test_calibrate_cli_bad_input(tmp_path, capsys):
    blank = tmp_path / "blank.png"
    cv2.imwrite(str(blank), np.zeros((480, 640), np.uint8))
    out = tmp_path / "cal.json"
    assert main(["calibrate", "--image", str(blank), "-o", str(out)]) == 2
    assert "corners found" in " ".join(capsys.readouterr().err.split()) and not out.exists()
    assert main(["calibrate", "--image", str(tmp_path / "missing.png"), "-o", str(out)]) == 2
    assert main(["calibrate", "--image", str(blank), "-o", str(out), "--projector-size", "big"]) == 2


@pytest.mark.parametrize(
    "content, match",
    [
        ("[[1, 0], [0, 1]]", "3 lists of 3"),
        ("[[1, 0, 0], [0, 1, 0], [2, 0, 0]]", "singular"),
        ("[[1, 0, 0], [0, NaN, 0], [0, 0, 1]]", "finite"),
        ("{not json", "not valid JSON"),
        ('{"homography": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "camera_size": [640]}', "camera_size"),
    ],
)
def test_bad_homography_files_raise_bad_input(tmp_path, content, match):
    p = tmp_path / "h.json"
    p.write_text(content)
    with pytest.raises(BadInput, match=match):
        load_mapping(p)


def test_calibrate_output_path_checked_before_reading_the_image(tmp_path, capsys):
    photo = tmp_path / "never_read.png"
    assert_unwritable_outputs_refused(lambda out: main(["calibrate", "--image", str(photo), "-o", str(out)]),
                                      tmp_path, capsys, "cal.json")
