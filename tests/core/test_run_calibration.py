"""`platform run` refuses a sensor calibration file it cannot use, instead of running uncalibrated."""

from __future__ import annotations

import json
import shutil

import pytest

import motorlab.protocol as protocol_pkg
from motorlab.cli import main
from motorlab.commands.run import _calibration
from motorlab.errors import BadInput
from motorlab.protocol import load_protocol

from test_protocol_support import LAB

HOMOGRAPHY = {"homography": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "latency_s": 0.04}


@pytest.fixture
def lab(tmp_path):
    """protocols/lab.yaml beside a valid calibration/camera.json, as `platform calibrate` leaves it."""
    shutil.copy(LAB, tmp_path / "lab.yaml")
    (tmp_path / "calibration").mkdir()
    cal = tmp_path / "calibration" / "camera.json"
    cal.write_text(json.dumps(HOMOGRAPHY))
    return tmp_path / "lab.yaml", cal


def test_valid_calibration_is_handed_to_the_sensor_with_its_path(lab):
    proto, cal = lab
    got = _calibration(load_protocol(proto))
    assert got == {"nir_camera": {"path": str(cal), "content": HOMOGRAPHY}}


@pytest.mark.parametrize(
    "spoil, needle",
    [
        (lambda cal: cal.write_text('{"homography": [[1, 0'), "not valid JSON"),
        (lambda cal: cal.write_bytes(b"\xff\xfe{}"), "not valid JSON"),
        (lambda cal: cal.write_text("[1, 2]"), "holds an array, not a JSON object"),
        (lambda cal: cal.unlink(), "calibration file not found"),
        (lambda cal: (cal.unlink(), cal.mkdir()), "cannot read the calibration file"),
    ],
)
def test_file_spoiled_after_validation_is_bad_input_naming_it(lab, spoil, needle):
    # load_protocol checked the file; it is read again when the session starts
    proto, cal = lab
    protocol = load_protocol(proto)
    spoil(cal)
    with pytest.raises(BadInput) as e:
        _calibration(protocol)
    msg = str(e.value)
    for frag in (str(cal), "sensors[0].calibration", "nir_camera", needle, "platform calibrate"):
        assert frag in msg, msg


def test_run_exits_2_before_writing_anything(lab, tmp_path, monkeypatch, capsys):
    proto, cal = lab
    real_load = protocol_pkg.load_protocol

    def load_then_truncate(path, *a, **kw):  # the file breaks between validation and use
        p = real_load(path, *a, **kw)
        cal.write_text("")
        return p

    monkeypatch.setattr(protocol_pkg, "load_protocol", load_then_truncate)
    out = tmp_path / "out"
    assert main(["run", str(proto), "--out", str(out), "--headless", "--no-realtime"]) == 2
    err = capsys.readouterr().err
    assert str(cal) in " ".join(err.split()) and "Traceback" not in err
    assert not out.exists()  # no participant folder, ledger or log


def test_each_sensor_is_configured_with_its_own_calibration_content(lab):
    """The sensor sees its file's content (e.g. the homography), not the map of every sensor's files."""
    from motorlab.api import SensorContext
    from motorlab.scheduler.session import context_for

    proto, cal = lab
    cals = _calibration(load_protocol(proto))
    base = SensorContext(clock=None, seed=7)
    got = context_for(base, "nir_camera", cals)
    assert got.calibration == HOMOGRAPHY and got.seed == 7
    assert context_for(base, "simulated_rig", cals).calibration is None
    assert base.calibration is None  # the shared context is not changed


def test_nir_camera_maps_hits_with_the_protocol_calibration(lab, tmp_path):
    """End of the chain: nir_camera configured from the protocol's file uses its homography."""
    from motorlab.api import SensorContext
    from motorlab.clock import SessionClock
    from motorlab.scheduler.session import context_for
    from sensors.nir_camera import NIRCameraSensor

    proto, cal = lab
    scale = {"homography": [[2, 0, 10], [0, 2, 20], [0, 0, 1]]}
    cal.write_text(json.dumps(scale))
    ctx = context_for(SensorContext(clock=SessionClock()), "nir_camera", _calibration(load_protocol(proto)))
    video = tmp_path / "blank.avi"
    import cv2
    import numpy as np

    w = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 30, (64, 48), isColor=False)
    for _ in range(3):
        w.write(np.zeros((48, 64), np.uint8))
    w.release()
    sensor = NIRCameraSensor()
    sensor.configure({"source": str(video)}, ctx)
    mapping = sensor._mapping
    assert mapping is not None
    assert np.allclose(mapping(np.array([[1.0, 1.0]])), [[12.0, 22.0]])
