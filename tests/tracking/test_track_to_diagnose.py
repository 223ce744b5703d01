"""End to end: rendered videos of a target with Coulomb friction -> platform track -> platform diagnose.

The cause diagnosed from the tracked videos must be the cause diagnosed from
the exact trajectories they were rendered from (and the one put in).
Skipped only when the `diagnose` command is not installed.
"""

from __future__ import annotations

import json
from importlib.metadata import entry_points

import numpy as np
import pytest

from deathstar.dynamics import StarParams
from deathstar.video import dataset_writer as dw
from deathstar.video.renderer import RenderSettings, render_trial
from motorlab.cli import main as platform

FRICTION = StarParams(tau_c1=0.5, tau_c2=0.5)  # N m: a clearly visible effect
FPS = 24000 / 1001
T_END = 5.5


def _diagnose_installed() -> bool:
    eps = [ep for ep in entry_points(group="motorlab.commands") if ep.name == "diagnose"]
    if not eps:
        return False
    try:
        eps[0].load()
    except ImportError:
        return False
    return True


def _shot_strings(n: int, seed: int):
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(n):
        order = [4] + [int(p) for p in rng.permutation([1, 2, 3, 5])]
        heard = -0.1 + np.concatenate([[0.0], np.cumsum(rng.uniform(0.4, 1.0, 4))])
        out.append([(float(t), p) for t, p in zip(heard, order)])
    return out


def _cause(tmp_path, folder) -> dict:
    report = tmp_path / f"{folder.name}.json"
    assert platform(["diagnose", str(folder), "--json", str(report), "--quiet"]) == 0
    return json.loads(report.read_text())


@pytest.mark.skipif(not _diagnose_installed(), reason="the diagnose command (engineer 'diagnose') is not installed")
def test_tracked_video_gives_the_same_cause_as_its_source(tmp_path):
    truth_ds, tracked_ds = tmp_path / "truth", tmp_path / "tracked"
    truth_ds.mkdir()
    tracked_ds.mkdir()
    names = []
    for k, shots in enumerate(_shot_strings(3, seed=11)):
        name = f"trial{k + 1:02d}"
        names.append(name)
        rv = render_trial(shots, tmp_path / f"{name}.mkv", FRICTION, t_end=T_END,
                          settings=RenderSettings(fps=FPS, blur_subframes=3, seed=20 + k))
        # The source data: the rendered truth at the frame times, in the same format.
        rows = rv.truth[rv.truth.t >= -1e-9]
        dw.write_angles(truth_ds / f"{name}.csv", rows.t.to_numpy(), rows.theta1.to_numpy(), rows.theta2.to_numpy())
        dw.write_events(truth_ds / f"{name}.events.csv", [t for t, _ in shots], [p for _, p in shots])
        args = ["track", str(rv.path), "-o", str(tracked_ds / f"{name}.csv"), "--order", ",".join(str(p) for _, p in shots)]
        assert platform(args + (["--start-dataset"] if k == 0 else [])) == 0
    dw.start_dataset(truth_ds, FPS, 0.1, {}, names[0])
    for name in names[1:]:
        dw.append_trial(truth_ds, FPS, name)

    source, tracked = _cause(tmp_path, truth_ds), _cause(tmp_path, tracked_ds)
    assert source["cause"] == "coulomb_friction" and source["at_noise_floor"]
    # Tracking error is not all white: what a 0.15 s local fit cannot tell from motion stays in
    # the residual, and diagnose's noise-floor test (docs/spec/measured-data.md) may then call
    # the tracked data "unexplained". Its closest model must still be the source's cause.
    verdict = tracked if tracked["cause"] != "unexplained" else tracked["closest"]
    assert verdict["cause"] == source["cause"], tracked
    # And the fitted friction is close to what was rendered.
    assert abs(verdict["parameters"]["tau_c1"] - 0.5) < 0.15
