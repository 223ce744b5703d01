"""End to end: a dataset with a hidden effect (seeded random, realistic magnitude) written to disk;
`diagnose` sees only the files. It must name the cause, recover its parameters within 20 %, and
reach >= 80 % of the oracle's held-out gain (the true model with the true parameters, scored the same way)."""

import json

import numpy as np
import pytest

from motorlab_analysis.diagnose import diagnose
from motorlab_analysis.diagnose.evaluation import jackknife_se
from motorlab_analysis.diagnose.pipeline import score
from motorlab_analysis.synthetic_datasets import make_dataset

SPEC_KEYS = {"cause", "parameters", "baseline_rms_rad", "extended_rms_rad", "gain", "validation", "candidates",
             "terms", "noise_rms_rad", "at_noise_floor", "extended_rms_as_heard_rad", "baseline_rms_as_heard_rad", "selection"}
REALISTIC = dict(n_trials=4, noise_rad=0.008, outlier_fraction=0.02, gap_fraction=0.02, jitter_s=0.004)


def _check_report_shape(rep):
    assert set(rep) == SPEC_KEYS
    assert set(rep["baseline_rms_rad"]) == set(rep["extended_rms_rad"]) == set(rep["noise_rms_rad"]) == {"theta1", "theta2"}
    assert rep["at_noise_floor"] == all(rep["extended_rms_rad"][k] <= 1.1 * rep["noise_rms_rad"][k] for k in ("theta1", "theta2"))
    assert rep["validation"] == "leave-one-trial-out"
    names = [c["cause"] for c in rep["candidates"]]
    assert {"none", "coulomb_friction", "plate_departure", "arm_inertia", "shot_delay", "viscous_damping"} <= set(names)
    rms = [c["heldout_rms_rad"] for c in rep["candidates"]]
    assert rms == sorted(rms)
    json.dumps(rep)  # serialisable as is


def _diagnose_hidden(tmp_path, cause, seed, **kw):
    opts = dict(REALISTIC, **kw)
    truth = make_dataset(tmp_path / "ds", cause=cause, seed=seed, **opts)
    d = diagnose(tmp_path / "ds")  # the fit sees only the folder
    return truth, d


def _check_found(truth, d):
    rep = d.report
    _check_report_shape(rep)
    cause = truth["cause"]
    assert rep["cause"] == cause, rep["candidates"]
    for name, true_value in truth["values"].items():
        assert rep["parameters"][name] == pytest.approx(true_value, rel=0.2), (name, rep["parameters"], truth["values"])
    oracle_rms, _ = score(d, cause, truth["values"])
    oracle_gain = d.baseline.heldout_rms / oracle_rms
    assert oracle_gain > 1.05  # the effect is really there at this magnitude
    assert rep["gain"] >= 0.8 * oracle_gain, (rep["gain"], oracle_gain)
    assert rep["at_noise_floor"], (rep["extended_rms_rad"], rep["noise_rms_rad"])
    # outliers (2 % of frames, >= 0.15 rad) were found and set aside; the noise level was measured right
    assert 0.015 <= d.noise.outlier_fraction <= 0.03
    assert d.noise.sigma == pytest.approx(truth["noise_rad"], rel=0.15)


@pytest.mark.parametrize(
    "cause,seed,duration",
    [
        ("coulomb_friction", 101, 6.0),
        ("plate_departure", 102, 6.0),
        ("arm_inertia", 103, 8.0),  # a small effect on the hinge frequency: needs longer swings to show
        ("shot_delay", 104, 6.0),
        ("viscous_damping", 105, 6.0),
    ],
)
def test_names_hidden_cause_and_recovers_it(tmp_path, cause, seed, duration):
    truth, d = _diagnose_hidden(tmp_path, cause, seed, duration_s=duration)
    _check_found(truth, d)
    if cause == "viscous_damping":
        # only b1 + b2 acts on the hinge; b1 is also pinned by the star's spin: b2 must come out less certain
        se = jackknife_se(d.chosen)
        assert se["b2"] > 3 * se["b1"] > 0


def test_no_effect_means_none(tmp_path):
    truth, d = _diagnose_hidden(tmp_path, "none", 106, duration_s=6.0)
    _check_report_shape(d.report)
    assert d.report["cause"] == "none", d.report["candidates"]
    assert d.report["parameters"] == {} and d.report["gain"] == 1.0
    assert d.report["extended_rms_rad"] == d.report["baseline_rms_rad"]
    assert d.report["at_noise_floor"] and d.report["terms"] == []


def test_low_frame_rate_23_976(tmp_path):
    truth, d = _diagnose_hidden(tmp_path, "coulomb_friction", 107, duration_s=6.0, fps=24000 / 1001)
    _check_found(truth, d)


def test_high_frame_rate_240(tmp_path):
    truth, d = _diagnose_hidden(tmp_path, "viscous_damping", 108, n_trials=3, duration_s=5.0, fps=240.0)
    _check_found(truth, d)
