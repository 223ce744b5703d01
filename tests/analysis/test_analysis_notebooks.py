"""The notebooks in analysis/ are valid py:percent files and run to the end on fixture logs."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import jupytext
import pytest

NOTEBOOKS = Path(__file__).resolve().parents[2] / "analysis"


@pytest.mark.parametrize("name", ["first_look.py", "compare_conditions.py"])
def test_notebook_is_py_percent_with_markdown_and_code(name):
    nb = jupytext.read(NOTEBOOKS / name)
    kinds = [c.cell_type for c in nb.cells]
    assert kinds.count("markdown") >= 3 and kinds.count("code") >= 4
    assert nb.metadata["jupytext"]["text_representation"]["format_name"] == "percent"


def _run(name: str, env_var: str, value: str, cwd: Path) -> str:
    env = {**os.environ, env_var: value, "MPLBACKEND": "Agg", "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    done = subprocess.run([sys.executable, str(NOTEBOOKS / name)], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_compare_conditions_runs_to_the_end(two_sessions, tmp_path):
    folder, sessions = two_sessions
    out = _run("compare_conditions.py", "MOTORLAB_LOGS", str(folder), tmp_path)
    assert "compare conditions done" in out
    assert "participants: P01, P02" in out
    assert "t = " in out  # two participants, two conditions: the paired test ran


def test_first_look_runs_to_the_end_on_the_newest_log_under_runs(scripted, tmp_path):
    """No MOTORLAB_LOG: the notebook takes the newest log under ./runs (the pilot run's output folder)."""
    path, truth = scripted
    runs = tmp_path / "runs" / "pilot"
    runs.mkdir(parents=True)
    older = runs / "old.mcap"
    older.write_bytes(b"\x89MCAP0\r\n")  # an older, broken log must not be picked
    os.utime(older, (1, 1))
    (runs / "P01.mcap").write_bytes(path.read_bytes())
    env = {k: v for k, v in os.environ.items() if k not in ("MOTORLAB_LOG", "MOTORLAB_LOGS")}
    done = subprocess.run([sys.executable, str(NOTEBOOKS / "first_look.py")], env={**env, "MPLBACKEND": "Agg"},
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    out = done.stdout
    assert f"log: {runs / 'P01.mcap'}" in out
    assert out.rstrip().endswith("first look done")
    n_shots = sum(len(t.shots) for t in truth.trials)
    assert f"trials: {len(truth.trials)}," in out and f"shots: {n_shots}," in out
