"""kill -9 of a running session at random moments, then recover and resume.

Truth: the plan (protocol + participant -> trial order and seeds) computed
independently, and the child's own progress lines (printed only after a
trial's end was checkpointed to disk).
"""

from __future__ import annotations

import os
import random
import re
import shlex
import signal
import subprocess
import time

from mcap.reader import make_reader

from motorlab.logging.reader import finished_trials, salvage, trial_events
from motorlab.protocol import ledger_path, load_protocol, output_path, plan_session
from motorlab.scheduler.resume import existing_parts

PROGRESS = re.compile(r"\[P01\] trial \d+/\d+ (\S+):")
PROGRESS_N = re.compile(r"\[P01\] trial (\d+)/\d+ ")


def _run_and_kill(cmd, base, after_s):
    """Start a run, SIGKILL it ``after_s`` after its new log part appears; return the trial keys it reported finished."""
    n_parts = len(existing_parts(base))
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    give_up = time.monotonic() + 60  # start-up (imports) is slow on a loaded machine
    while len(existing_parts(base)) == n_parts and time.monotonic() < give_up and proc.poll() is None:
        time.sleep(0.02)
    time.sleep(after_s)
    os.kill(proc.pid, signal.SIGKILL)
    _, err = proc.communicate(timeout=30)
    return proc.returncode, PROGRESS.findall(err), err


def test_kill_9_then_resume_loses_and_repeats_nothing(tmp_path, example_plugin, platform_cmd, data_root):
    proto = data_root / "swinging_resume.yaml"
    protocol = load_protocol(proto)
    plan = plan_session(protocol, "P01", ledger_path(protocol, tmp_path))
    base = output_path(protocol, "P01", 1, tmp_path)
    cmd = platform_cmd + ["run", str(proto), "--out", str(tmp_path), "--participant", "P01"]
    rng = random.Random(20240613)
    reported: list[str] = []
    kills = 0
    for attempt in range(3):
        rc, done, err = _run_and_kill(cmd + (["--resume"] if attempt else []), base, rng.uniform(0.3, 1.2))
        assert rc == -signal.SIGKILL, err
        reported += done
        kills += 1
        parts = existing_parts(base)
        assert parts, "no log written before the kill"
        # what the killed run reported finished is on disk (no finished trial lost)
        on_disk = {ev["trial_key"] for _, p in parts for ev in finished_trials(salvage(p)).values()}
        assert set(reported) <= on_disk, set(reported) - on_disk
    n_before_final = len({ev["trial_index"] for _, p in existing_parts(base) for ev in finished_trials(salvage(p)).values()})
    assert 0 < n_before_final < len(plan.trials), f"the kills should interrupt the session midway ({n_before_final} finished)"
    final = subprocess.run(cmd + ["--resume"], capture_output=True, text=True, timeout=120)
    assert final.returncode == 0, final.stderr
    parts = existing_parts(base)
    assert len(parts) >= 2
    ends, prepares = [], []
    for _, p in parts:
        with open(p, "rb") as fh:  # every part, repaired or not, is a valid MCAP file now
            assert make_reader(fh).get_summary() is not None
        s = salvage(p)
        assert s.complete
        evs = trial_events(s)
        ends += [(e["trial_index"], e["trial_key"], e["seed"]) for e in evs if e["event"] in ("end", "aborted")]
        prepares += [(e["trial_index"], e["trial_key"], e["seed"]) for e in evs if e["event"] == "prepare"]
    planned = [(t.index, t.key, t.seed) for t in plan.trials]
    assert sorted(ends) == planned, "every planned trial finished exactly once"
    # same order and seeds: in file order, the prepared trials follow the plan (a killed trial may be prepared twice)
    dedup = []
    for p in prepares:
        if p in dedup:
            assert dedup[-1] == p, "a trial was restarted out of order"
        else:
            dedup.append(p)
    assert dedup == planned
    # torn originals were kept beside their repaired files
    assert sum(p.name.endswith(".torn") for p in base.parent.iterdir()) == kills


def test_ctrl_c_closes_a_valid_log_and_resume_finishes(tmp_path, example_plugin, platform_cmd, data_root):
    proto = data_root / "swinging_resume.yaml"
    protocol = load_protocol(proto)
    plan = plan_session(protocol, "P01", ledger_path(protocol, tmp_path))
    base = output_path(protocol, "P01", 1, tmp_path)
    cmd = platform_cmd + ["run", str(proto), "--out", str(tmp_path)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    give_up = time.monotonic() + 60
    while not base.exists() and time.monotonic() < give_up:
        time.sleep(0.02)
    time.sleep(1.0)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "Traceback" not in err, err
    s = salvage(base)
    assert s.complete, "an interrupted session still closes its log properly"
    session = [m for _, _, m in s.decoded("/session")]
    assert session[-1]["event"] == "end" and session[-1]["reason"] == "interrupted"
    done_before = set(finished_trials(s))
    assert len(done_before) < len(plan.trials)
    # the message names the log and the exact command that continues the session: run that one
    assert f"the log so far is {base}" in err, err
    line = err.splitlines()[err.splitlines().index(next(x for x in err.splitlines() if x.startswith("Continue this session"))) + 1]
    words = shlex.split(line)
    assert words[:2] == ["platform", "run"] and words[-1] == "--resume" and "--participant" in words, line
    r = subprocess.run(platform_cmd + words[1:], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    # counted from 1, as the progress lines are: the first line after resuming is the trial announced
    first = min(t.index for t in plan.trials if t.index not in done_before)
    assert f"resuming at trial {first + 1}/{len(plan.trials)}" in r.stderr, r.stderr
    assert PROGRESS_N.search(r.stderr).group(1) == str(first + 1), r.stderr
    part2 = salvage(existing_parts(base)[-1][1])
    assert set(finished_trials(part2)) == {t.index for t in plan.trials} - done_before
    assert not any(p.name.endswith(".torn") for p in base.parent.iterdir()), "a complete log needs no repair"
