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
    env.pop("MOTORLAB_FIGURES", None)  # the documented default folder, under cwd
    done = subprocess.run([sys.executable, str(NOTEBOOKS / name)], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout


def test_compare_conditions_runs_to_the_end(two_sessions, tmp_path):
    folder, sessions = two_sessions
    out = _run("compare_conditions.py", "MOTORLAB_LOGS", str(folder), tmp_path)
    assert "compare conditions done" in out
    assert "participants: P01, P02" in out
    # two participants: a trial-level estimate, told that two are too few for an inference about people
    assert "estimate" in out and "ci_low" in out and "too few participants" in out
    assert "motion_time_s" in out and "departure_time_s" in out and "WARNING: fewer than 3 participants" in out
    saved = sorted(p.name for p in (tmp_path / "figures" / "compare_conditions").glob("*.png"))
    assert saved == ["hit_offsets.png", "splits_by_condition.png", "star_at_first_shot.png"], saved


def test_notebook_figures_go_where_the_user_says(two_sessions, tmp_path):
    folder, _ = two_sessions
    env = {**os.environ, "MOTORLAB_LOGS": str(folder), "MOTORLAB_FIGURES": str(tmp_path / "mine"), "MPLBACKEND": "Agg"}
    done = subprocess.run([sys.executable, str(NOTEBOOKS / "compare_conditions.py")], env=env, cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    assert len(list((tmp_path / "mine").glob("*.png"))) == 3 and not (tmp_path / "figures").exists()


def test_first_look_in_a_jupyter_kernel_on_the_newest_log_under_runs(scripted, tmp_path, monkeypatch):
    """Converted with jupytext and executed by a real kernel (what nbmake does), with no MOTORLAB_LOG:
    it takes the newest log under ./runs (where `platform run` writes), runs to the end, shows its figures."""
    nbclient = pytest.importorskip("nbclient")
    path, truth = scripted
    runs = tmp_path / "runs" / "pilot"
    runs.mkdir(parents=True)
    older = runs / "old.mcap"
    older.write_bytes(b"\x89MCAP0\r\n")  # an older, broken log must not be picked
    os.utime(older, (1, 1))
    (runs / "P01.mcap").write_bytes(path.read_bytes())
    monkeypatch.delenv("MOTORLAB_LOG", raising=False)
    monkeypatch.delenv("MPLBACKEND", raising=False)
    monkeypatch.delenv("MOTORLAB_FIGURES", raising=False)
    nb = jupytext.read(NOTEBOOKS / "first_look.py")
    client = nbclient.NotebookClient(nb, timeout=120, kernel_name="python3",
                                     resources={"metadata": {"path": str(tmp_path)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    text = "".join(o.get("text", "") for o in outputs)
    assert f"log: {runs / 'P01.mcap'}" in text
    n_shots = sum(len(t.shots) for t in truth.trials)
    assert f"trials: {len(truth.trials)}," in text and f"shots: {n_shots}," in text
    dropped = sum(m["dropped"] for _, m in truth.logged["/render/frames"])
    assert dropped > 0 and f"frames: {len(truth.logged['/render/frames'])}, dropped: {dropped}," in text
    assert sum("image/png" in o.get("data", {}) for o in outputs) == 3  # angles, plate paths, hit offsets
    assert "first look done" in text
    saved = sorted(p.name for p in (tmp_path / "figures" / "first_look").glob("*.png"))
    assert saved == ["angles.png", "hit_offsets.png", "plates.png"], saved
