"""`platform simulate` and `platform simulate-sweep` as users call them."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motorlab.cli import main


def _platform():
    exe = shutil.which("platform", path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", "motorlab.cli"]


def test_simulate_cli_matches_public_reference(tmp_path, simulate_reference):
    out = tmp_path / "out.csv"
    r = subprocess.run(_platform() + ["simulate", str(simulate_reference / "events.csv"), "-o", str(out)], capture_output=True, text=True, timeout=120,
                       env={**os.environ, "SDL_AUDIODRIVER": "dummy"})
    assert r.returncode == 0, r.stderr
    got = np.genfromtxt(out, delimiter=",", names=True)
    ref = np.genfromtxt(simulate_reference / "reference.csv", delimiter=",", names=True)
    assert got.dtype.names == ("t", "theta1", "theta2")
    assert np.array_equal(got["t"], ref["t"])  # 100 Hz from 0 to 5 s
    err = np.sqrt(np.mean((got["theta1"] - ref["theta1"]) ** 2 + (got["theta2"] - ref["theta2"]) ** 2) / 2)
    assert err < 1e-4
    # Bad input through the real entry point: exit 2, one message, no traceback.
    r = subprocess.run(_platform() + ["simulate", str(tmp_path / "missing.csv"), "-o", str(out)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "missing.csv" in r.stderr and "Traceback" not in r.stderr


def test_simulate_options(tmp_path):
    ev = tmp_path / "ev.csv"
    ev.write_text("t,plate\n-0.1,4\n0.5,1\n")
    out = tmp_path / "o.csv"
    assert main(["simulate", str(ev), "-o", str(out), "--fps", "60", "--t-end", "2", "--integrator", "heun", "--dt", "0.0166667", "--param", "b1=0.5"]) == 0
    d = np.genfromtxt(out, delimiter=",", names=True)
    assert len(d) == 121 and d["t"][-1] == pytest.approx(2.0) and np.ptp(d["theta1"]) > 0.1


@pytest.mark.parametrize(
    "content,args,needle",
    [
        ("t,plate\n-0.1,4\n0.3,7\n", [], "line 3, column plate: '7'"),
        ("t,plate\n-0.1,4\nsoon,1\n", [], "line 3, column t"),
        ("time,which\n-0.1,4\n", [], "must name the columns t and plate"),
        ("t,plate\n-0.1,4\n0.3,4\n", [], "plate 4 is shot again"),
        ("t,plate\n-0.1,4\n", ["--param", "b_1=2"], "did you mean 'b1'"),
        ("t,plate\n-0.1,4\n", ["--param", "L1=-3"], "below the minimum"),
        ("t,plate\n-0.1,4\n", ["--fps", "0"], "--fps 0: must be a positive"),
        ("t,plate\n-0.1,4\n", ["--dt", "-1"], "--dt -1: must be a positive"),
        ("t,plate\n-0.1,4\n", ["--integrator", "huen"], "did you mean 'heun'"),
        ("t,plate\n-0.1,4\n", ["--fps", "1e9"], "output samples; at most"),
        ("t,plate\n-0.1,4\n", ["--dt", "1e-12"], "integration steps; at most"),
    ],
)
def test_simulate_bad_input_exit_2(tmp_path, capsys, content, args, needle):
    ev = tmp_path / "ev.csv"
    ev.write_text(content)
    assert main(["simulate", str(ev), "-o", str(tmp_path / "o.csv"), *args]) == 2
    assert needle in capsys.readouterr().err.replace("\n", " ")


def test_simulate_output_that_is_a_directory_or_under_a_file_exits_2(tmp_path, capsys):
    ev = tmp_path / "ev.csv"
    ev.write_text("t,plate\n-0.1,4\n")
    assert main(["simulate", str(ev), "-o", str(tmp_path)]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert main(["simulate", str(ev), "-o", str(ev / "o.csv")]) == 2
    assert "is a file, not a directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    "args,needle",
    [
        (["map", "--step", "1e-5"], "use a larger --step"),
        (["fig11", "--step", "1e-5"], "use a larger --step"),
        (["fig11", "--plate3-shot", "nan"], "--plate3-shot nan"),
        (["fig11", "--step", "0"], "--step 0: must be > 0"),
    ],
)
def test_simulate_sweep_bad_input_exit_2_before_simulating(tmp_path, capsys, args, needle):
    assert main(["simulate-sweep", *args, "-o", str(tmp_path / "f.png")]) == 2
    assert needle in capsys.readouterr().err.replace("\n", " ")
    assert not (tmp_path / "f.png").exists()


def test_simulate_sweep_fig11_finds_the_bifurcation(tmp_path, capsys):
    fig = tmp_path / "fig11.png"
    assert main(["simulate-sweep", "fig11", "-o", str(fig), "--from", "0.50", "--to", "0.60", "--t-end", "5"]) == 0
    assert fig.stat().st_size > 10_000 and fig.read_bytes()[:4] == b"\x89PNG"
    assert "first bifurcation at a third shot of ~0.545 s" in capsys.readouterr().out


def test_simulate_sweep_map(tmp_path, capsys):
    fig = tmp_path / "map.png"
    assert main(["simulate-sweep", "map", "-o", str(fig), "--from", "0.1", "--to", "1.0", "--step", "0.1", "--t-end", "4"]) == 0
    assert fig.read_bytes()[:4] == b"\x89PNG"
    assert main(["simulate-sweep", "map", "-o", str(tmp_path / "x.jpg")]) == 2


@pytest.mark.parametrize("extra, needle", [([], "no display: SDL chose its 'dummy' video driver"),
                                           (["--hit", "9@x"], "--hit '9@x': not PLATE@T"),
                                           (["--size", "big"], "--size 'big': not WIDTHxHEIGHT")])
def test_screenshot_without_a_display_or_with_bad_options_exits_2_and_saves_nothing(tmp_path, extra, needle):
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy"}
    out = tmp_path / "shot.png"
    r = subprocess.run([sys.executable, "-m", "deathstar.screenshot", str(out), *extra], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and needle in " ".join(r.stderr.split()), r.stderr
    assert "Traceback" not in r.stderr and "pygame-ce" not in r.stdout and not out.exists()
