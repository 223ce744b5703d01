"""Shared fixtures: the reference data the tests read, shipped in tests/data (no absolute paths)."""

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"  # reference data shipped in the repository (tests/data/README.md)


def _data_dir(name: str) -> Path:
    path = DATA / name
    # A reference test never skips: missing data is a broken checkout, and fails loudly.
    assert path.is_dir(), f"{path} is missing: the tests' reference data must ship in tests/data"
    return path


@pytest.fixture
def simulate_reference() -> Path:
    """events.csv + reference.csv: the baseline trajectory from an independent DOP853 derivation."""
    return _data_dir("simulate-reference")


@pytest.fixture
def dataset_coulomb() -> Path:
    """The public measured dataset with Coulomb friction 0.5 N m hidden in it."""
    return _data_dir("dataset-coulomb")


REPO = Path(__file__).resolve().parents[1]


def run_short_pilot(folder: Path, iti_s: float = 0.2, timeout: float = 240.0):
    """`platform run` (headless) on protocols/pilot.yaml cut to one participant and two main-block
    trials (short-delay, high-damping), everything else as shipped; -> (log path, stdout)."""
    import os
    import subprocess
    import sys

    import yaml

    protocol = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    protocol["participants"] = {"count": 1, "prefix": "P"}
    protocol["trial"].update({"iti_s": iti_s, "timeout_s": 6.0})
    for screen in protocol.get("screens", {}).values():
        screen["duration_s"] = 0.1
    main = next(b for b in protocol["blocks"] if b["name"] == "main")
    main["repetitions"] = 1
    main["conditions"] = [c for c in main["conditions"] if c["name"] in ("short-delay", "high-damping")]
    protocol["blocks"] = [main]
    path = folder / "pilot_short.yaml"
    path.write_text(yaml.safe_dump(protocol))
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy", "PYGAME_HIDE_SUPPORT_PROMPT": "1"}
    done = subprocess.run([sys.executable, "-m", "motorlab.cli", "run", str(path), "--out", str(folder), "--headless",
                           "--no-realtime"], env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, done.stderr[-3000:]
    (log,) = sorted(folder.rglob("*.mcap"))
    return log, done.stdout


@pytest.fixture(scope="session")
def short_pilot_log(tmp_path_factory):
    """(log path, stdout) of one shortened pilot session (``run_short_pilot``), shared by the test
    modules that read a real run; the 0.7 s ITI lets each trial's last audit trail out."""
    return run_short_pilot(tmp_path_factory.mktemp("pilot"), iti_s=0.7)
