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


def check_sensor_under_load(sensor, settings=None, attempts: int = 3, **kwargs):
    """``motorlab.checks.check_sensor`` as a session's frame loop runs (1 ms GIL switch interval,
    motorlab.display.request_realtime_priority), tried again only when a poll took too long.

    With Python's default 5 ms interval a poll waiting for the GIL held by the sensor's thread took
    just over the check's 5 ms limit without ever blocking; and a loaded machine deschedules the
    polling thread for > 5 ms now and then. A poll that really blocks (on the next frame, on a
    lock held during detection) does so at every attempt and still fails."""
    import sys

    from motorlab.checks import PluginCheckError, check_sensor

    interval = sys.getswitchinterval()
    sys.setswitchinterval(0.001)
    try:
        for k in range(attempts):
            try:
                return check_sensor(sensor, settings, **kwargs)
            except PluginCheckError as exc:
                failed = [msg for _, msg in exc.report.failures]
                if k == attempts - 1 or len(failed) != 1 or not failed[0].startswith("poll() took"):
                    raise
    finally:
        sys.setswitchinterval(interval)


def short_pilot_protocol(iti_s: float = 0.2, conditions: tuple[str, ...] | None = ("short-delay", "high-damping")) -> dict:
    """protocols/pilot.yaml cut to one participant and one main-block trial per condition
    (default: short-delay, high-damping; None: all), everything else as shipped."""
    import yaml

    from sensors.simrig.virtual_sessions import short_pilot

    pilot = yaml.safe_load((REPO / "protocols" / "pilot.yaml").read_text())
    return short_pilot(pilot, 1, conditions, iti_s=iti_s)


def run_short_pilot(folder: Path, iti_s: float = 0.2, timeout: float = 240.0):
    """`platform run` (headless, real time) on ``short_pilot_protocol``; -> (log path, stdout)."""
    import os
    import subprocess
    import sys

    import yaml

    path = folder / "pilot_short.yaml"
    path.write_text(yaml.safe_dump(short_pilot_protocol(iti_s)))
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


def assert_unwritable_outputs_refused(run, tmp_path: Path, capsys, name: str) -> None:
    """``run(out)``, a `platform` call with ``-o out``, exits 2 before reading its input for each
    kind of unwritable output, with motorlab.cliargs.output_file's message naming ``-o`` and no
    traceback: every command reports the same mistake the same way."""
    blocker = tmp_path / "file"
    blocker.write_text("")
    for out, needle in ((tmp_path, "is a directory"), (tmp_path / "no" / name, "does not exist"),
                        (blocker / name, "is a file, not a directory")):
        assert run(out) == 2
        err = capsys.readouterr().err
        assert f"-o {out}" in err and needle in err and "Traceback" not in err
