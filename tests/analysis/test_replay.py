"""`platform replay` on a real pilot log: every trial reproduces; a tampered hit time is caught.

The truth is the log itself, read here with mcap's own seeking reader: the
frames, the hits and the outcome the trial loop computed live.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
from pathlib import Path

import numpy as np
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


def _as_other_version(src: Path, dst: Path, change_hit=lambda h: h) -> tuple[str, str]:
    """A copy of the log as another version would have written it: the session's software_version and
    every trial's target_version changed (and ``change_hit`` applied to the /hits messages)."""
    s = salvage(src)
    old_sw, old_target = "0.0.1.dev-older", "0.0.1-older"
    s.metadata = [dataclasses.replace(md, metadata={**md.metadata, "software_version": old_sw}) if md.name == "session" else md
                  for md in s.metadata]
    trial = {cid for cid, ch in s.channels.items() if ch.topic == "/trial"}
    hits = {cid for cid, ch in s.channels.items() if ch.topic == "/hits"}

    def change(m):
        d = json.loads(m.data)
        if m.channel_id in trial and d.get("event") == "prepare":
            d["params"]["target_version"] = old_target
        elif m.channel_id in hits:
            d = change_hit(d)
        else:
            return m
        return dataclasses.replace(m, data=json.dumps(d).encode())

    s.messages = [change(m) for m in s.messages]
    write_salvage(s, dst)
    return old_sw, old_target


def test_a_log_from_another_version_reports_both_versions(pilot_log, tmp_path, capsys):
    from importlib.metadata import version

    from deathstar.target import DeathStarTarget

    old = tmp_path / "old-version.mcap"
    old_sw, old_target = _as_other_version(pilot_log, old)
    assert salvage(pilot_log).metadata_dict("session")["software_version"] != old_sw
    result = replay_log(str(old))
    assert result.version_differences == {"motorlab": (old_sw, version("motorlab")),
                                          "target:deathstar": (old_target, str(DeathStarTarget.version))}
    done = _platform(capsys, "replay", str(old), "--quiet")
    assert done.returncode == 0, done.stdout + done.stderr  # the physics did not change: it still reproduces
    assert (f"versions differ between the log and this installation (log -> installed): motorlab {old_sw} -> "
            f"{version('motorlab')}, target:deathstar {old_target} -> {DeathStarTarget.version}") in done.stdout
    # When it does not reproduce, the failure points at the version difference too.
    victim = next(h for h in _messages(pilot_log, "/hits") if h["phase"] == "motion" and h["target_id"])
    worse = tmp_path / "old-version-diverging.mcap"
    _as_other_version(pilot_log, worse, lambda h: {**h, "t_trial": h["t_trial"] + 0.2} if h == victim else h)
    done = _platform(capsys, "replay", str(worse), "--quiet")
    assert done.returncode == 1
    assert f"motorlab {old_sw} -> {version('motorlab')}" in done.stdout
    assert "DIVERGES at frame" in done.stdout and "the log was written by another version" in done.stderr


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


def _batch_as_shown(logged: list[dict], params, x0=None) -> np.ndarray:
    """Independent truth for a trial's frames: the batch integrator from ``x0`` (the trial's start pose;
    None: hanging at rest), each frame sampled with the
    departures that frame itself logs (what the target knew when it was drawn), angles (frames, 2).

    A late hit's plate leaves at the frame it was applied after (departure = that frame's time): that
    frame was drawn before the departure was known, its angles interpolated across the whole integrator
    step. Once the departure is known the step is split there, so a run with the trial's final departures
    reports the integrated state at the split instead: a different (equally accurate) approximation, off by
    the interpolation error, 1e-11..1e-10 rad on these trials and more where Coulomb friction's tanh makes the
    motion stiff. Every other frame is the same number either way."""
    from deathstar import dynamics

    t = np.array([f["t"] for f in logged])
    out = np.empty((len(logged), 2))
    known = [tuple(np.inf if d is None else d for d in f["state"]["departures"]) for f in logged]
    for dep in set(known):
        rows = [i for i, k in enumerate(known) if k == dep]
        x = dynamics.simulate(t[rows], dynamics.PlateSchedule(np.array([dep]), np.zeros(1)), params, x0=x0, backend="numpy")[0]
        out[rows] = x[:, [0, 2]]
    return out


def _start_pose(log, trial_index: int) -> np.ndarray:
    """The trial's start pose from its logged parameters (protocols/pilot.yaml holds the star raised)."""
    p = next(m["params"]["target_params"] for m in _messages(log, "/trial")
             if m["trial_index"] == trial_index and m["event"] == "prepare")
    return np.array([np.radians(p.get("initial_star_deg", 0.0)), 0.0, np.pi / 2 + np.radians(p.get("initial_hinge_deg", 0.0)), 0.0])


def _pilot_params(key: str, **extra):
    from deathstar import dynamics

    b = 3.0 if "high-damping" in key else None  # protocols/pilot.yaml's one physics condition
    return dynamics.StarParams(b1=b or dynamics.TABLE1["b1"], b2=b or dynamics.TABLE1["b2"], **extra)


def test_replayed_frames_equal_the_batch_integrator_within_1e_9(pilot_log):
    """Replay equals the log by construction (same target, same steps); this checks both against the
    vectorised numpy integrator (deathstar.integrate's reference loop), a separate code path."""
    result = replay_log(str(pilot_log), keep_states=True)
    frames = _messages(pilot_log, "/target/state")
    worst = 0.0
    for r in result.trials:
        logged = [f for f in frames if f["trial_index"] == r.index]
        got = np.array([[s["theta1"], s["theta2"]] for s in r.states])
        worst = max(worst, float(np.abs(got - _batch_as_shown(logged, _pilot_params(r.key), _start_pose(pilot_log, r.index))).max()))
    assert worst <= TOLERANCE_RAD, worst
    assert worst < 1e-12  # what it reaches: round-off only


def test_extension_runs_the_corrected_model_on_the_same_hits(pilot_log, tmp_path, capsys):
    from deathstar.extension_file import save

    ext = save(tmp_path / "ext.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})
    result = replay_log(str(pilot_log), keep_states=True, extension=str(ext))
    assert sum(r.frames > 60 for r in result.trials) >= 1
    frames = _messages(pilot_log, "/target/state")
    for r in result.trials:
        logged = [f for f in frames if f["trial_index"] == r.index]
        # The corrected model's frames carry the same departures as the logged ones (same hits, same frames).
        got = np.array([[s["theta1"], s["theta2"]] for s in r.states])
        assert [s["departures"] for s in r.states] == [f["state"]["departures"] for f in logged]
        want = _batch_as_shown(logged, _pilot_params(r.key, tau_c1=0.4, tau_c2=0.3), _start_pose(pilot_log, r.index))
        np.testing.assert_allclose(got, want, rtol=0, atol=TOLERANCE_RAD)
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
