"""`diagnose` beyond one named cause: pairs, unlisted terms, a camera tilt, and no false discovery.

Every dataset comes from tests/diagnose/hidden_effects.py (its own
point-mass equations and DOP853, not the fit's integrator) and is read back
from disk; `diagnose` sees only the folder. Each test asserts the verdict,
the terms or parameters within stated tolerances, and that the final model
reaches the noise floor (held-out RMS <= 1.1 x the model-free noise on each
angle). Seeds here are not the ones docs/diagnose.md's accuracy tables use
(benchmarks/diagnose_accuracy.py), so those tables are a check on unseen data.
"""

import numpy as np
import pytest

from deathstar import extension_file
from deathstar.measured import MODEL
from hidden_effects import make_dataset
from motorlab_analysis.diagnose import diagnose
from motorlab_analysis.diagnose.pipeline import write_extension
from motorlab_analysis.measured_data import read_dataset

FLOOR = 1.1


def _at_floor(rep) -> bool:
    return all(rep["extended_rms_rad"][k] <= FLOOR * rep["noise_rms_rad"][k] for k in ("theta1", "theta2"))


def _candidate(rep, name):
    return next(c for c in rep["candidates"] if c["cause"] == name)


def _check_nothing_found(rep):
    assert rep["cause"] == "none", rep["candidates"]
    assert rep["parameters"] == {} and rep["terms"] == [] and "discovery" not in rep  # no library search was needed
    assert rep["at_noise_floor"] and _at_floor(rep)


def test_scarce_data_no_effect_nothing_discovered(tmp_path):
    """3 trials at 23.976 fps (film-rate video), 10 mrad: too little to carry a spurious term."""
    make_dataset(tmp_path / "ds", n_trials=3, duration=6.0, fps=24000 / 1001, noise=0.01, seed=21)
    _check_nothing_found(diagnose(tmp_path / "ds").report)


def test_precise_data_no_effect_nothing_discovered(tmp_path):
    """240 fps, 2 mrad, 1 ms shot jitter: precise enough that any modelling error would show."""
    make_dataset(tmp_path / "ds", n_trials=3, duration=5.0, fps=240.0, noise=0.002, jitter_s=0.001, seed=22)
    rep = diagnose(tmp_path / "ds").report
    _check_nothing_found(rep)
    assert rep["noise_rms_rad"]["theta1"] == pytest.approx(0.002, rel=0.15)


@pytest.mark.slow
def test_camera_tilt_is_discovered_as_two_angle_offsets(tmp_path):
    """A tilted camera: both measured angles offset (30 and -20 mrad). No named cause can do this."""
    make_dataset(tmp_path / "ds", effects={("angle_offset", "theta1"): 0.03, ("angle_offset", "theta2"): -0.02},
                 n_trials=3, duration=5.0, fps=60.0, seed=23)
    d = diagnose(tmp_path / "ds")
    rep = d.report
    assert rep["cause"] == "discovered", rep["candidates"]
    got = {(t["form"], t["coordinate"]): t["coefficient"] for t in rep["terms"]}
    assert set(got) == {("angle_offset", "theta1"), ("angle_offset", "theta2")}, rep["terms"]
    assert got[("angle_offset", "theta1")] == pytest.approx(0.03, abs=0.002)
    assert got[("angle_offset", "theta2")] == pytest.approx(-0.02, abs=0.002)
    assert all(t["unit"] == "rad" for t in rep["terms"]) and rep["parameters"] == {}
    assert rep["at_noise_floor"] and _at_floor(rep)
    # the extension file is the corrected model: it simulates exactly what was fitted, and that beats the baseline
    path = write_extension(d, tmp_path / "ext.json")
    base = MODEL.base_params({}, 0.1)
    corrected = extension_file.load(path).apply(base)
    tr = read_dataset(tmp_path / "ds").trials[0]
    pred, fitted, nominal = MODEL.simulate([tr.shots] * 3, [corrected, d.chosen.model.apply(base, d.chosen.parameters), base], tr.t)
    assert np.abs(pred - fitted).max() < 1e-9
    mask = d.data.masks[0]
    assert np.sqrt(np.mean((tr.angles - pred)[mask] ** 2)) < 0.8 * np.sqrt(np.mean((tr.angles - nominal)[mask] ** 2))


NAMED = {
    "arm_inertia": {"arm_mass": 8.0},
    "coulomb_friction": {"tau_c1": 0.5, "tau_c2": 0.4},
    "plate_departure": {"departure_time": 0.1},
    "shot_delay": {"delay": 0.16},
    "viscous_damping": {"b1": 2.0, "b2": 1.5},
}
# Relative tolerances. The hinge's own parameters act on a small swing and are the weakly determined ones
# (docs/diagnose.md): tau_c2 and b2 within 20 %, everything else within 5 %.
REL_TOL = {"tau_c2": 0.2, "b2": 0.2}
# Every pair whose joint effect no single cause fits to the noise floor at these magnitudes. The pairs with
# arm_inertia are judged unidentifiable on data this size (docs/diagnose.md): an 8 kg arm changes the hinge's
# frequency by a few %, and the hinge's friction, damping, or a departure ramp alone absorbs it to the floor.
PAIRS = [("coulomb_friction", "plate_departure"), ("coulomb_friction", "shot_delay"), ("coulomb_friction", "viscous_damping"),
         ("plate_departure", "shot_delay"), ("plate_departure", "viscous_damping"), ("shot_delay", "viscous_damping")]


@pytest.mark.slow
@pytest.mark.parametrize("pair", PAIRS, ids=["+".join(p) for p in PAIRS])
def test_pair_of_named_causes_is_named_jointly(tmp_path, pair):
    truth = {**NAMED[pair[0]], **NAMED[pair[1]]}
    # 4 trials, so every fold trains on 3: with 2, the hinge's friction and damping trade off freely
    make_dataset(tmp_path / "ds", effects=truth, n_trials=4, duration=5.0, fps=60.0, seed=40 + PAIRS.index(pair))
    rep = diagnose(tmp_path / "ds").report
    assert rep["cause"] == "+".join(pair), rep["candidates"]
    assert set(rep["parameters"]) == set(truth)
    for name, value in truth.items():
        assert rep["parameters"][name] == pytest.approx(value, rel=REL_TOL.get(name, 0.05)), (name, rep["parameters"])
    assert rep["terms"] == [] and rep["at_noise_floor"] and _at_floor(rep)
    # neither cause alone is enough: that is what makes this a pair
    for single in pair:
        c = _candidate(rep, single)["heldout_rms_rad"]
        assert c > FLOOR * max(rep["noise_rms_rad"].values()), (single, c)


UNLISTED = [
    # (form, coordinate, coefficient, relative tolerance): friction and drag no named cause describes
    ("quadratic_drag", "theta1", 0.04, 0.15),  # air drag on the spinning star, N m s^2
    ("bearing_viscous", "bearing", 0.8, 0.15),  # the star bearing damping the rate between star and arm, N m s
]


@pytest.mark.slow
@pytest.mark.parametrize("form, coordinate, value, rel", UNLISTED, ids=[f"{f}({c})" for f, c, *_ in UNLISTED])
def test_unlisted_friction_or_drag_is_discovered(tmp_path, form, coordinate, value, rel):
    make_dataset(tmp_path / "ds", effects={(form, coordinate): value}, n_trials=4, duration=5.0, fps=60.0, seed=50 + UNLISTED.index((form, coordinate, value, rel)))
    rep = diagnose(tmp_path / "ds").report
    assert rep["cause"] == "discovered", rep["candidates"]
    assert [(t["form"], t["coordinate"]) for t in rep["terms"]] == [(form, coordinate)], rep["terms"]
    assert rep["terms"][0]["coefficient"] == pytest.approx(value, rel=rel)
    assert rep["parameters"] == {} and rep["at_noise_floor"] and _at_floor(rep)


def test_nothing_reaches_the_floor_is_unexplained_with_the_gap(tmp_path):
    """A camera tilt with the term library switched off: no named cause can offset an angle, so the
    verdict must be `unexplained`, with the remaining RMS above the noise per angle and where it is."""
    make_dataset(tmp_path / "ds", effects={("angle_offset", "theta1"): 0.03}, n_trials=3, duration=4.0, fps=30.0, seed=25)
    rep = diagnose(tmp_path / "ds", discover_terms=False).report
    assert rep["cause"] == "unexplained" and not rep["at_noise_floor"], rep["candidates"]
    assert rep["parameters"] == {} and rep["terms"] == [] and "closest" in rep
    gap = rep["gap"]
    # a constant 30 mrad offset on theta1 only: a large gap there (the closest model and the heard-time
    # calibration absorb some of it), little on theta2
    assert gap["rms_rad"]["theta1"] > 0.01 and gap["rms_rad"]["theta1"] > 3 * gap["rms_rad"]["theta2"]
    assert gap["largest"]["output"] == "theta1" and gap["largest"]["rms_rad"] > 0.01 and "phase" in gap["largest"]
