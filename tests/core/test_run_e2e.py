"""`platform run` end to end on a small protocol with the example plugin and the scripted hit source."""

from __future__ import annotations

import json
import subprocess
from collections import defaultdict

import jsonschema
import pytest
from mcap.reader import make_reader

from motorlab.logging.reader import salvage
from motorlab.protocol import ledger_path, load_protocol, output_path, participants, plan_session



@pytest.fixture(scope="module")
def small_run(tmp_path_factory, example_plugin, platform_cmd, data_root):
    out = tmp_path_factory.mktemp("run")
    proto = data_root / "swinging_small.yaml"
    r = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(out)], capture_output=True, text=True, timeout=120)
    return proto, out, r


def read_log(path):
    with open(path, "rb") as fh:
        r = make_reader(fh)
        summary = r.get_summary()
        msgs = [(ch.topic, sc, m.log_time, json.loads(m.data)) for sc, ch, m in r.iter_messages(log_time_order=False)]
        meta = {m.name: dict(m.metadata) for m in r.iter_metadata()}
        att = {a.name: a.data for a in r.iter_attachments()}
    return summary, msgs, meta, att


def test_run_exits_0_and_reports_logs_and_table(small_run):
    proto, out, r = small_run
    assert r.returncode == 0, r.stderr
    protocol = load_protocol(proto)
    for pid in participants(protocol):
        path = output_path(protocol, pid, 1, out)
        assert f"log written to {path}" in r.stdout
        assert f"{pid}: 4 of 4 trials" in r.stdout
    assert "hits" in r.stdout and "all_down" in r.stdout


def test_logs_decode_with_schemas_monotonic_times_and_the_planned_trials(small_run):
    proto, out, r = small_run
    assert r.returncode == 0, r.stderr
    protocol = load_protocol(proto)
    for pid in participants(protocol):
        plan = plan_session(protocol, pid, ledger_path(protocol, out))
        summary, msgs, meta, att = read_log(output_path(protocol, pid, 1, out))
        # every channel has a JSON schema, and every message satisfies the schema stored in the file
        for ch in summary.channels.values():
            assert ch.schema_id in summary.schemas and summary.schemas[ch.schema_id].encoding == "jsonschema"
        validators = {}
        last = defaultdict(lambda: -1)
        for topic, sc, t, msg in msgs:
            v = validators.setdefault(sc.id, jsonschema.Draft202012Validator(json.loads(sc.data)))
            v.validate(msg)
            assert t >= last[topic], f"{topic}: log time went back"
            last[topic] = t
        trial_msgs = [m for tp, _, _, m in msgs if tp == "/trial"]
        ends = [m for m in trial_msgs if m["event"] in ("end", "aborted")]
        assert len(ends) == len(plan.trials)
        assert [(m["trial_index"], m["trial_key"], m["seed"]) for m in trial_msgs if m["event"] == "prepare"] == [
            (t.index, t.key, t.seed) for t in plan.trials
        ]
        assert all(m["event"] == "end" and m["outcome"]["end_reason"] == "all_down" for m in ends)
        # the life cycle of each trial, in order
        for t in plan.trials:
            evs = [m["event"] for m in trial_msgs if m["trial_index"] == t.index]
            assert evs == ["prepare", "activator_shown", "activator_hit", "motion_start", "end"]
        topics = {tp for tp, *_ in msgs}
        assert {"/session", "/trial", "/target/state", "/target/shapes", "/hits", "/render/frames", "/log", "/sensor/scripted_hits/hit"} <= topics
        # metadata and the raw protocol
        sess = meta["session"]
        assert sess["participant"] == pid and int(sess["wall_time_of_zero_ns"]) > 1.6e18
        assert json.loads(sess["trial_seeds"]) == [[t.index, t.key, t.seed] for t in plan.trials]
        assert "target:swinging_plate" in json.loads(sess["plugin_versions"])
        assert json.loads(meta["protocol"]["resolved"])["study"] == protocol.study
        assert att["protocol.yaml"] == proto.read_bytes()
        # frame timing: 60 Hz on the session clock
        frames = [m for tp, _, _, m in msgs if tp == "/render/frames"]
        iv = sorted(m["interval_ns"] for m in frames if m["interval_ns"] is not None)
        assert abs(iv[len(iv) // 2] - 1e9 / 60) < 1e6
        assert [m["frame"] for m in frames] == list(range(len(frames)))


def test_existing_log_is_never_overwritten_without_resume(small_run, platform_cmd):
    proto, out, r = small_run
    assert r.returncode == 0
    again = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(out), "--participant", "P01"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "--resume" in again.stderr and "Traceback" not in again.stderr


def test_resume_of_a_complete_session_runs_nothing(small_run, platform_cmd):
    proto, out, r = small_run
    again = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(out), "--participant", "P02", "--resume"], capture_output=True, text=True, timeout=60)
    assert again.returncode == 0 and "nothing to resume" in again.stdout


def test_unknown_participant_is_bad_input(small_run, platform_cmd):
    proto, out, _ = small_run
    r = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(out), "--participant", "P1"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "P01" in r.stderr and "Traceback" not in r.stderr


def test_resume_with_a_changed_protocol_is_refused(small_run, platform_cmd, tmp_path):
    proto, out, r = small_run
    assert r.returncode == 0
    changed = tmp_path / "changed.yaml"
    changed.write_text(proto.read_text().replace("seed: 12345", "seed: 54321"))
    again = subprocess.run(platform_cmd + ["run", str(changed), "--out", str(out), "--participant", "P01", "--resume"],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 2 and "changed since the session started" in again.stderr and "Traceback" not in again.stderr


def test_out_that_is_a_file_is_bad_input(small_run, platform_cmd, tmp_path):
    proto, _, _ = small_run
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("")
    r = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(blocker)], capture_output=True, text=True, timeout=60)
    assert r.returncode == 2 and "--out" in r.stderr and str(blocker) in r.stderr and "Traceback" not in r.stderr


def test_a_trial_without_an_activator_hit_is_not_started_and_left_for_resume(tmp_path, example_plugin, platform_cmd, data_root):
    """activator_timeout_s bounds the wait; activator_repeats retries; --resume runs the trial again."""
    import shlex

    proto = data_root / "swinging_no_activator.yaml"
    r = subprocess.run(platform_cmd + ["run", str(proto), "--out", str(tmp_path), "--no-realtime"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    text = " ".join(r.stderr.split())  # the progress console wraps long lines
    line = "[P01] trial 1/1 P01/main/r1/c-default/t001: not started: no hit on the activator within activator_timeout_s = 0.3 s"
    assert text.count(line) == 2 and text.count("[P01] trial") == 2, r.stderr
    assert "0 of 1 trials finished" in r.stdout and "1 trial(s) not started" in r.stdout, r.stdout
    log = tmp_path / "swing_no_activator" / "P01.mcap"
    events = [m for _, _, m in salvage(log).decoded("/trial")]
    assert [e["event"] for e in events].count("not_started") == 2 and not any(e["event"] == "end" for e in events)
    again = shlex.split(next(x for x in r.stdout.splitlines() if x.startswith("  platform run ")))
    assert again[-1] == "--resume"
    r2 = subprocess.run(platform_cmd + again[1:], capture_output=True, text=True, timeout=120)
    assert r2.returncode == 0, r2.stderr
    assert "resuming at trial 1/1 (0 of 1 finished)" in r2.stderr, r2.stderr
