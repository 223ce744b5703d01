"""`platform selftest`: the flash round trip is recovered from the simulated rig."""

import json
import os
import subprocess
import sys

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from sensors.simrig.camera_rig import CameraRig, expected_latency_s
from sensors.simrig.camera_model import CameraConfig
from sensors.simrig.flash_latency import SimulatedFlashRig, estimate_latency, simulate_flash_test
from sensors.simrig.geometry import ViewGeometry
from sensors.simrig.shooter import Pulse


@pytest.mark.parametrize("round_trip,seed", [(0.05, 0), (0.1, 1), (0.173, 2), (0.25, 3)])
def test_recovers_injected_round_trip_within_5ms_with_drops_and_jitter(round_trip, seed):
    rig = SimulatedFlashRig(round_trip_s=round_trip, drop_rate=0.1, jitter_s=0.004)
    obs, flips, exposure = simulate_flash_test(rig, n_flashes=20, seed=seed)
    res = estimate_latency(obs, flips, exposure)
    assert res.n >= 18  # >= 20 flashes shown; a flash is lost only when its frames were dropped
    assert abs(res.round_trip_s - round_trip) < 0.005
    # the pipeline's convention adds the mean frame phase (period - exposure) / 2
    assert abs(res.latency_s - expected_latency_s(rig.camera_config(), rig.display_lag_s)) < 0.005
    assert res.dropped_fraction == pytest.approx(0.1, abs=0.05)
    assert res.p5_s <= res.latency_s <= res.p95_s


def test_short_exposure_falls_back_to_onset_intervals():
    # with a 2 ms exposure almost no flash starts mid-exposure: the interval method must do the work
    rig = SimulatedFlashRig(round_trip_s=0.12, exposure_s=0.002, drop_rate=0.1, jitter_s=0.003)
    obs, flips, exposure = simulate_flash_test(rig, n_flashes=30, seed=5)
    res = estimate_latency(obs, flips, exposure)
    assert res.n_partial < 3 and "interval" in res.method
    assert abs(res.round_trip_s - 0.12) < 0.005


def test_measured_latency_makes_hit_times_unbiased():
    """Stamp hits with the self-test's latency_s: their onsets match the true pulse onsets on average."""
    cam = CameraConfig(delay_s=0.09, jitter_s=0.002)
    rig_f = SimulatedFlashRig(round_trip_s=0.09 + 0.015, display_lag_s=0.015, jitter_s=0.002)
    res = estimate_latency(*simulate_flash_test(rig_f, n_flashes=25, seed=9))
    # laser pulses have no display lag: compensate by the camera's part only
    lat = res.latency_s - 0.015
    rng = np.random.default_rng(3)
    pulses = [Pulse(i, 1.0 + 0.37 * i + float(rng.uniform(0, 0.1)), 0.025, float(rng.uniform(100, 1100)),
                    float(rng.uniform(100, 600)), 0, 0, "x", 0, 0, 0, 0) for i in range(80)]
    rig = CameraRig(cam, ViewGeometry(), 1, 0.0, latency_s=lat)
    rig.add_pulses(pulses)
    hits = [h for f in rig.process_until(pulses[-1].t_on_s + 1) for h in f.hits]
    t_hit = np.array(sorted(h.t_onset_ns / 1e9 for h in hits))
    t_true = np.array([p.t_on_s for p in pulses])
    assert len(t_hit) == len(t_true)
    err = t_hit - t_true
    assert abs(err.mean()) < 0.003 and np.abs(err).max() < cam.period_s


def test_cli_writes_the_result_json(tmp_path):
    out = tmp_path / "calibration" / "latency.json"
    cmd = [sys.executable, "-m", "motorlab.cli", "selftest", "--latency", "0.15", "--drop-rate", "0.1", "-o", str(out)]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    data = json.loads(out.read_text())
    for key in ("latency_s", "p5_s", "p95_s", "n", "dropped_fraction", "method", "round_trip_s"):
        assert key in data
    assert abs(data["round_trip_s"] - 0.15) < 0.005 and data["n"] >= 20



def test_cli_bad_input_is_exit_2_naming_the_option(capsys):
    from motorlab.cli import main

    assert main(["selftest", "--drop-rate", "1.5"]) == 2
    assert "--drop-rate" in capsys.readouterr().err
    assert main(["selftest", "--latency", "0.9"]) == 2
    assert "--latency" in capsys.readouterr().err
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    assert main(["selftest", "--device", "97"]) == 2
    assert "camera device 97" in capsys.readouterr().err


def test_cli_bad_output_and_runaway_options_exit_2_before_the_test_runs(tmp_path, capsys):
    from motorlab.cli import main

    blocker = tmp_path / "file"
    blocker.write_text("")
    for args, needle in ((["-o", str(tmp_path)], "is a directory"), (["-o", str(blocker / "x.json")], "not a directory"),
                         (["--flashes", "100000000"], "--flashes"), (["--latency", "nan"], "--latency=nan")):
        assert main(["selftest", *args]) == 2
        cap = capsys.readouterr()
        assert needle in cap.err.replace("\n", " ") and "latency_s" not in cap.out  # refused before measuring
