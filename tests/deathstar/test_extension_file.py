"""The model-extension file (deathstar.extension_file) and `platform simulate --extension`."""

import json

import numpy as np
import pytest

from deathstar import dynamics, extension_file
from deathstar.measured import MODEL
from motorlab.cli import main
from motorlab.errors import BadInput

SHOTS = [(-0.1, 4), (0.42, 1), (0.9, 5), (1.35, 2), (1.8, 3)]


def _simulate(capsys, tmp_path, events, *extra):
    out = tmp_path / f"out{len(list(tmp_path.iterdir()))}.csv"
    rc = main(["simulate", str(events), "-o", str(out), "--fps", "50", "--t-end", "3", *extra])
    assert rc == 0, capsys.readouterr().err
    return np.loadtxt(out, delimiter=",", skiprows=1)


@pytest.fixture
def events(tmp_path):
    p = tmp_path / "ev" / "events.csv"
    p.parent.mkdir()
    p.write_text("t,plate\n" + "".join(f"{t},{pl}\n" for t, pl in SHOTS))
    return p


def test_round_trip_and_apply(tmp_path):
    path = extension_file.save(tmp_path / "x.json", "coulomb_friction+plate_departure",
                               {"tau_c1": 0.4, "tau_c2": 0.3, "departure_time": 0.05}, fitted_on={"dataset": "d"})
    doc = json.loads(path.read_text())
    assert doc["parameters"]["tau_c1"] == {"value": 0.4, "unit": "N m"} and doc["terms"] == []
    c = extension_file.load(path)
    assert c.cause == "coulomb_friction+plate_departure" and c.fitted_on == {"dataset": "d"}
    p = c.apply(dynamics.StarParams())
    assert (p.star.tau_c1, p.star.tau_c2, p.star.departure_time) == (0.4, 0.3, 0.05)
    t = extension_file.load(extension_file.save(tmp_path / "t.json", "discovered", {}, [("angle_offset", "theta1", 0.02), ("coulomb", "theta2", 0.1)]))
    p = t.apply(dynamics.StarParams())
    assert p.observation.angle_offset1 == 0.02 and p.star.tau_c2 == 0.1


@pytest.mark.parametrize("edit, words", [
    (lambda d: d.update(cause="coulomb"), ["cause", "coulomb_friction", "discovered"]),
    (lambda d: d["parameters"].pop("tau_c2"), ["parameters", "missing", "tau_c2"]),
    (lambda d: d.update(terms=[{"form": "drag", "coordinate": "theta1", "coefficient": 1}]), ["terms[0]", "drag", "angle_offset(theta1)"]),
    (lambda d: d.update(version=7), ["version", "1"]),
])
def test_bad_file_names_field_and_choices(tmp_path, events, capsys, edit, words):
    path = extension_file.save(tmp_path / "x.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})
    doc = json.loads(path.read_text())
    edit(doc)
    path.write_text(json.dumps(doc))
    with pytest.raises(BadInput) as exc:
        extension_file.load(path)
    assert all(w in str(exc.value) for w in words + [str(path)]), str(exc.value)
    rc = main(["simulate", str(events), "-o", str(tmp_path / "o.csv"), "--extension", str(path)])
    err = capsys.readouterr().err
    assert rc == 2 and "x.json" in err and "Traceback" not in err


def test_simulate_with_extension_is_the_corrected_model(tmp_path, events, capsys):
    base = _simulate(capsys, tmp_path, events)
    named = extension_file.save(tmp_path / "n.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})
    same = _simulate(capsys, tmp_path, events, "--param", "tau_c1=0.4", "--param", "tau_c2=0.3")
    got = _simulate(capsys, tmp_path, events, "--extension", str(named))
    assert np.abs(got - same).max() < 1e-9 and np.abs(got - base)[:, 1:].max() > 1e-2
    tilt = extension_file.save(tmp_path / "a.json", "discovered", {}, [("angle_offset", "theta1", 0.03), ("angle_offset", "theta2", -0.02)])
    got = _simulate(capsys, tmp_path, events, "--extension", str(tilt))
    assert np.allclose(got[:, 1] - base[:, 1], 0.03, atol=1e-9) and np.allclose(got[:, 2] - base[:, 2], -0.02, atol=1e-9)


@pytest.mark.parametrize("c", [0.013, -0.021])
def test_time_offset_is_the_model_seen_late(c):
    """measured theta(t) = model theta(t - c), before t = 0 at rest: against the model sampled at t - c.

    For c < 0 the star has already moved for |c| s at t = 0: that motion is simulated too."""
    t = np.arange(0.0, 3.0, 0.02)
    shifted = MODEL.simulate([SHOTS], [MODEL.base_params({}, 0.1).with_(time_offset=c)], t)[0]
    direct = dynamics.simulate_events(SHOTS, np.clip(t - c, 0.0, None))[:, [0, 2]]  # rest (the state at 0) before the start
    assert np.abs(shifted - direct).max() < 1e-6
    assert np.abs(shifted - MODEL.simulate([SHOTS], [MODEL.base_params({}, 0.1)], t)[0]).max() > 1e-3
