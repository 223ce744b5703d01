"""`platform replay` on a real pilot log: every trial reproduces; a tampered hit time is caught.

The truth is the log itself, read here with mcap's own seeking reader: the
frames, the hits and the outcome the trial loop computed live.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import pytest
from mcap.reader import make_reader

from motorlab import cli
from motorlab.logging.reader import salvage, write_salvage
from motorlab_analysis.replay import TOLERANCE_RAD, replay_log

@pytest.fixture(scope="module")
def pilot_log(short_pilot_log):
    """A real `platform run` of the shortened pilot (tests/conftest.py), shared with the other real-run tests."""
    return short_pilot_log[0]


def _platform(capsys, *args: str) -> subprocess.CompletedProcess:
    """The CLI in this process (its start-up would cost seconds per call)."""
    capsys.readouterr()
    rc = cli.main(list(args))
    out = capsys.readouterr()
    return subprocess.CompletedProcess(args, rc, out.out, out.err)


def _messages(path: Path, topic: str) -> list[dict]:
    with open(path, "rb") as fh:
        return [json.loads(m.data) for _, ch, m in make_reader(fh).iter_messages(log_time_order=False) if ch.topic == topic]


def _rewrite(src: Path, dst: Path, change) -> None:
    """Copy a log, passing every /hits message through ``change(dict) -> dict``."""
    s = salvage(src)
    hits = {cid for cid, ch in s.channels.items() if ch.topic == "/hits"}
    s.messages = [dataclasses.replace(m, data=json.dumps(change(json.loads(m.data))).encode()) if m.channel_id in hits else m
                  for m in s.messages]
    write_salvage(s, dst)


def test_every_pilot_trial_reproduces(pilot_log):
    result = replay_log(str(pilot_log))
    ends = {e["trial_index"]: e for e in _messages(pilot_log, "/trial") if e["event"] == "end"}
    frames = _messages(pilot_log, "/target/state")
    assert len(result.trials) >= 2 and len(ends) >= 1  # a trial aborted by a stalled sensor (a loaded machine) is replayed too
    for r in result.trials:
        assert r.ok and r.max_angle_diff <= TOLERANCE_RAD and r.max_diff <= TOLERANCE_RAD, r
        assert r.frames == sum(f["trial_index"] == r.index for f in frames)
        if r.index in ends:
            assert r.hits_applied == ends[r.index]["outcome"]["hits"]  # every counted hit was re-applied
    assert any(r.hits_applied == 5 and r.frames > 60 for r in result.trials)
    assert result.version_differences == {}


def test_cli_passes_the_pilot_log(pilot_log, capsys):
    done = _platform(capsys, "replay", str(pilot_log), "--quiet")
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("trial ")]
    assert len(lines) >= 2 and all(ln.endswith("reproduces") for ln in lines)


def test_a_tampered_hit_time_names_the_trial_and_frame(pilot_log, tmp_path, capsys):
    hits = [h for h in _messages(pilot_log, "/hits") if h["phase"] == "motion" and h["target_id"]]
    victim = hits[1]  # the second plate of the first trial with hits: it leaves 0.2 s later than it did
    frames = [f for f in _messages(pilot_log, "/target/state") if f["trial_index"] == victim["trial_index"]]
    expect_frame = [f["t"] for f in frames].index(victim["first_frame_s"]) + 1  # the first state after the hit
    assert expect_frame < len(frames)
    bad = tmp_path / "tampered.mcap"
    _rewrite(pilot_log, bad, lambda h: {**h, "t_trial": h["t_trial"] + 0.2} if h == victim else h)
    done = _platform(capsys, "replay", str(bad), "--quiet")
    assert done.returncode == 1, done.stdout + done.stderr
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("trial ")]
    (line,) = [ln for ln in lines if ln.startswith(f"trial {victim['trial_index']} ")]
    assert f"DIVERGES at frame {expect_frame} " in line, line
    assert all(ln.endswith("reproduces") for ln in lines if ln != line)  # the other trial is untouched


def test_logs_without_first_frame_s_replay_in_file_order(pilot_log, tmp_path):
    old = tmp_path / "old.mcap"
    _rewrite(pilot_log, old, lambda h: {k: v for k, v in h.items() if k != "first_frame_s"})
    result = replay_log(str(old))
    assert all(r.ok for r in result.trials)
    assert [r.hits_applied for r in result.trials] == [r.hits_applied for r in replay_log(str(pilot_log)).trials]
    assert sum(r.hits_applied for r in result.trials) >= 5


def test_not_a_log_is_bad_input(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_text("not mcap")
    done = _platform(capsys, "replay", str(junk))
    assert done.returncode == 2
    assert "junk.mcap" in done.stderr and "Traceback" not in done.stderr


def test_extension_runs_the_corrected_model_on_the_same_hits(pilot_log, tmp_path, capsys):
    import numpy as np

    from deathstar import dynamics
    from deathstar.extension_file import save

    ext = save(tmp_path / "ext.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})
    result = replay_log(str(pilot_log), keep_states=True, extension=str(ext))
    assert sum(r.frames > 60 for r in result.trials) >= 1
    frames = _messages(pilot_log, "/target/state")
    for r in result.trials:
        logged = [f for f in frames if f["trial_index"] == r.index]
        # Independent truth: the batch integrator with the corrected parameters from the logged departures.
        dep = np.array([np.inf if d is None else d for d in logged[-1]["state"]["departures"]])
        t = np.array([f["t"] for f in logged])
        params = dynamics.StarParams(b1=3.0 if "high-damping" in r.key else dynamics.TABLE1["b1"],
                                     b2=3.0 if "high-damping" in r.key else dynamics.TABLE1["b2"], tau_c1=0.4, tau_c2=0.3)
        want = dynamics.simulate(t, dynamics.PlateSchedule(dep[None], np.zeros(1)), params)[0]
        got = np.array([[s["theta1"], s["theta2"]] for s in r.states])
        # Round-off of two integrations of the same steps (the live one rewinds at departures) grows in a
        # long trial of this chaotic system; 1e-6 rad is still 4 orders below what friction changes.
        np.testing.assert_allclose(got, want[:, [0, 2]], rtol=0, atol=1e-6)
        shown = np.array([[f["state"]["theta1"], f["state"]["theta2"]] for f in logged])
        assert r.max_angle_diff == np.abs(got - shown).max() > 1e-3  # friction changes the motion, and it is reported
    rc = cli.main(["replay", str(pilot_log), "--extension", str(ext), "--plot", str(tmp_path / "c.png"), "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0 and "departs from what was shown by up to" in out
    assert (tmp_path / "c.png").stat().st_size > 10_000


def test_video_shows_the_session_as_the_participant_saw_it(pilot_log, tmp_path, capsys):
    import av

    # The first second of one trial keeps the encoding cheap.
    first = next(f for f in _messages(pilot_log, "/target/state"))
    keep = lambda d: d.get("trial_index") in (first["trial_index"], None) and d.get("t", d.get("first_frame_s") or 0.0) <= 1.0  # noqa: E731
    s = salvage(pilot_log)
    topics = {cid: ch.topic for cid, ch in s.channels.items()}
    s.messages = [m for m in s.messages if topics[m.channel_id] not in ("/target/state", "/hits", "/target/shapes")
                  or keep(json.loads(m.data))]
    short = tmp_path / "short.mcap"
    write_salvage(s, short)
    out = tmp_path / "session.mp4"
    rc = cli.main(["replay", str(short), "-o", str(out), "--quiet"])
    printed = capsys.readouterr()
    assert rc == 0 and "wrote" in printed.out, printed.out + printed.err
    n_frames = len(_messages(short, "/target/state"))
    with av.open(str(out)) as c:
        frames = [f.to_ndarray(format="rgb24") for f in c.decode(video=0)]
    assert len(frames) == n_frames > 30  # one video frame per logged frame
    assert frames[0].shape == (720, 1280, 3)
    lit = [(f.max(axis=2) > 100).mean() for f in frames[::10]]
    assert all(0.005 < x < 0.5 for x in lit), lit  # the star is drawn, the background is dark
