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
    assert len(result.trials) == len(ends) == 2
    for r in result.trials:
        assert r.ok and r.max_angle_diff <= TOLERANCE_RAD and r.max_diff <= TOLERANCE_RAD, r
        assert r.frames == sum(f["trial_index"] == r.index for f in frames)
        assert r.hits_applied == ends[r.index]["outcome"]["hits"] == 5  # every counted hit was re-applied
    assert result.version_differences == {}


def test_cli_passes_the_pilot_log(pilot_log, capsys):
    done = _platform(capsys, "replay", str(pilot_log), "--quiet")
    assert done.returncode == 0, done.stderr
    lines = [ln for ln in done.stdout.splitlines() if ln.startswith("trial ")]
    assert len(lines) == 2 and all(ln.endswith("reproduces") for ln in lines)


def test_a_tampered_hit_time_names_the_trial_and_frame(pilot_log, tmp_path, capsys):
    hits = [h for h in _messages(pilot_log, "/hits") if h["phase"] == "motion" and h["target_id"]]
    victim = hits[1]  # the second plate of the first trial: it leaves 0.2 s later than it did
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
    assert [r.ok for r in result.trials] == [True, True]
    assert [r.hits_applied for r in result.trials] == [5, 5]


def test_not_a_log_is_bad_input(tmp_path, capsys):
    junk = tmp_path / "junk.mcap"
    junk.write_text("not mcap")
    done = _platform(capsys, "replay", str(junk))
    assert done.returncode == 2
    assert "junk.mcap" in done.stderr and "Traceback" not in done.stderr
