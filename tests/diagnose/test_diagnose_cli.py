"""`platform diagnose` from outside, on the public example (hidden Coulomb friction 0.5 N m)."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

PLATFORM = [str(Path(sys.executable).with_name("platform"))]


def _run(*args):
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    return subprocess.run(PLATFORM + list(args), capture_output=True, text=True, env=env, timeout=240)


def test_public_example_names_coulomb(tmp_path, dataset_coulomb):
    rep_path, fig = tmp_path / "r.json", tmp_path / "f.png"
    p = _run("diagnose", str(dataset_coulomb), "--json", str(rep_path), "--plot", str(fig))
    assert p.returncode == 0, p.stderr
    rep = json.loads(rep_path.read_text())
    assert rep["cause"] == "coulomb_friction"
    assert rep["parameters"]["tau_c1"] == pytest.approx(0.5, rel=0.2)
    assert rep["parameters"]["tau_c2"] == pytest.approx(0.5, rel=0.2)
    assert rep["gain"] > 3
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:4] == b"\x89PNG"
    assert "coulomb_friction" in p.stdout and "runner-up" in p.stdout


def test_bad_input_exit_2_without_traceback(tmp_path):
    p = _run("diagnose", str(tmp_path / "nope"))
    assert p.returncode == 2 and "Traceback" not in p.stderr and "nope" in p.stderr
    (tmp_path / "ds").mkdir()
    p = _run("diagnose", str(tmp_path / "ds"))
    assert p.returncode == 2 and "dataset.yaml" in p.stderr and "Traceback" not in p.stderr
