"""The shooter's parameters fitted from session logs recover the parameters of a known shooter.

Ground truth: logs written by tests/strategy/synthetic_logs.py, the rig's own SyntheticShooter (its
planning and random stream) with chosen parameters against the real-time target. Every chosen value
differs from the rig's default by more than its tolerance, so a fit that kept the defaults fails.

Tolerances, from the sampling error of 80 trials (~560 shots, ~450 intervals between shots): the
reaction median from 80 first shots, SE of its log 0.25 / sqrt(80) = 2.8 %: 9 %; the decision median
(SE ~1.2 %) and the shared sigma (SE ~3 %): 9 %; the endpoint SD at a typical 250 px swing (floor + gain
x 250) 8 %; floor and gain trade off against each other along the amplitudes (one is poorly fixed
without the other), so alone they get 1.5 px and 25 %; lapse rate (SE ~0.01) 0.025.
"""

from __future__ import annotations

import json

import pandas as pd
import pytest

from motorlab import cli
from motorlab_analysis.strategy.fit import fit_shooter
from sensors.simrig.shooter import ShooterConfig
from synthetic_logs import write_log

TRUTH = {"reaction_median_s": 0.32, "reaction_sigma": 0.25, "decision_median_s": 0.10, "noise_floor_px": 4.0,
         "noise_gain": 0.03, "lapse_rate": 0.06}
SETTINGS = {**TRUTH, "display_lag_s": 0.025}  # the synthetic shooter's first look lands on its poll grid
TRIALS = 80
REL = {"reaction_median_s": 0.09, "decision_median_s": 0.09, "reaction_sigma": 0.09, "noise_gain": 0.25}
TYPICAL_SWING_PX = 250.0


@pytest.fixture(scope="module")
def known_log(tmp_path_factory):
    return write_log(tmp_path_factory.mktemp("fit") / "known.mcap", SETTINGS, TRIALS, seed=5000)


@pytest.fixture(scope="module")
def fit(known_log):
    return fit_shooter([known_log])


def test_the_truth_is_not_the_default():
    d = ShooterConfig()
    for k, v in REL.items():
        assert abs(getattr(d, k) / TRUTH[k] - 1) > v, k
    assert abs(d.noise_floor_px - TRUTH["noise_floor_px"]) > 1.5 and abs(d.lapse_rate - TRUTH["lapse_rate"]) > 0.025


def test_a_known_shooter_is_recovered(fit):
    got = fit.fitted
    assert set(got) == set(TRUTH)
    for k, tol in REL.items():
        assert got[k] == pytest.approx(TRUTH[k], rel=tol), (k, got[k])
    sd = lambda p: p["noise_floor_px"] + p["noise_gain"] * TYPICAL_SWING_PX  # noqa: E731
    assert sd(got) == pytest.approx(sd(TRUTH), rel=0.08)
    assert got["noise_floor_px"] == pytest.approx(TRUTH["noise_floor_px"], abs=1.5)
    assert got["lapse_rate"] == pytest.approx(TRUTH["lapse_rate"], abs=0.025)
    for k, v in got.items():  # the fitted config carries them; the rest stays the base's
        assert getattr(fit.config, k) == v
    assert fit.config.fitts_b_s == ShooterConfig().fitts_b_s


def test_the_fit_says_what_it_fitted_from_how_many_shots(fit, known_log):
    from motorlab.logging.reader import salvage

    shots = sum(1 for _ in salvage(known_log).decoded("/hits"))
    c = fit.counts
    assert (c["logs"], c["trials"], c["shots"], c["first_shots"], c["aim_shots"]) == (1, TRIALS, shots, TRIALS, shots)
    assert c["intervals"] + c["waits"] == shots - TRIALS  # every interval used or left out as a wait
    text = fit.describe()
    assert f"from {shots} shots in {TRIALS} trials" in text
    for k in TRUTH:
        assert k in text
    misses = sum(1 for _, _, h in salvage(known_log).decoded("/hits") if h["target_id"] is None)
    assert fit.observed["miss_per_shot"] == pytest.approx(misses / shots)


def test_cli_strategy_fits_the_shooter_to_logs(known_log, fit, tmp_path, capsys):
    out = tmp_path / "t.csv"
    rc = cli.main(["strategy", "--shooter-logs", str(known_log), "--shooters", "200", "--seed", "1",
                   "--policies", "4,3,2,1,5;highest_first", "-o", str(out), "--quiet", "--no-figures"])
    printed = capsys.readouterr()
    assert rc == 0, printed.err
    assert f"shooter fitted from {fit.counts['shots']} shots" in printed.out
    doc = json.loads((tmp_path / "t_shooter.json").read_text())
    assert doc["fitted"] == pytest.approx(fit.fitted)
    assert doc["shooter"]["reaction_median_s"] == pytest.approx(fit.fitted["reaction_median_s"])
    # The check the command prints: the fitted shooter, simulated under the rig's own rule, misses about as
    # often as the logged one did (binomial SE of ~1100 simulated and ~560 logged shots: ~0.025 together).
    assert doc["simulated_highest_first_miss_per_shot"] == pytest.approx(fit.observed["miss_per_shot"], abs=0.08)
    assert cli.main(["strategy", "--shooters", "200", "--seed", "1", "--policies", "highest_first",
                     "-o", str(tmp_path / "d.csv"), "--quiet", "--no-figures"]) == 0
    default = pd.read_csv(tmp_path / "d.csv")
    fitted = pd.read_csv(out).set_index("policy")
    # The fitted shooter is slower than the default one (reaction 0.32 s, decision 0.10 s against 0.25, 0.06).
    assert fitted.loc["highest_first", "completion_mean_s"] > default["completion_mean_s"].iloc[0] + 0.1


@pytest.mark.parametrize("name", ["missing.mcap", "empty_dir", "junk.mcap", "pilot.yaml"])
def test_bad_shooter_logs_exit_2_naming_the_file(name, tmp_path, capsys):
    (tmp_path / "empty_dir").mkdir()
    (tmp_path / "junk.mcap").write_text("not an mcap file")
    (tmp_path / "pilot.yaml").write_text("study: x")
    rc = cli.main(["strategy", "--shooter-logs", str(tmp_path / name), "-o", str(tmp_path / "t.csv"), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and name in err and "Traceback" not in err


def test_a_log_without_shots_is_bad_input(tmp_path):
    from motorlab.errors import BadInput

    empty = write_log(tmp_path / "none.mcap", SETTINGS, 0, seed=1)
    with pytest.raises(BadInput, match="none.mcap"):
        fit_shooter([empty])
