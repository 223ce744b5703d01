"""Session log: schemas, round trip through mcap's own reader, torn files, kill -9 durability, recover."""

from __future__ import annotations

import json
import os
import random
import re
import signal
import subprocess
import sys
import textwrap
import time

import jsonschema
import pytest
from mcap.reader import make_reader

from motorlab.cli import main as cli_main
from motorlab.logging import SCHEMAS, SessionLog, schema_name_for
from motorlab.logging.reader import recover, salvage

SAMPLES = {
    "/session": {"event": "start", "study": "s", "participant": "P01", "part": 1, "planned_trials": 3, "finished_trials": []},
    "/trial": {"trial_index": 0, "trial_key": "P01/b/r1/c-x/t001", "event": "end", "participant": "P01", "t_ns": 5,
               "block": "b", "block_index": 0, "condition": "x", "practice": False, "repetition": 1, "seed": 7,
               "outcome": {"end_reason": "all_down"}},
    "/target/state": {"trial_index": 0, "t": 0.5, "state": {"theta": 0.1}},
    "/target/shapes": {"trial_index": 0, "t": 0.5, "shapes": [{"id": "plate", "x": 1.0, "y": 2.0, "radius": 3.0, "active": True}]},
    "/hits": {"trial_index": 0, "phase": "motion", "t_ns": 9, "t_trial": 0.2, "x": 1.0, "y": 2.0, "target_id": None,
              "miss_distance_px": 4.0, "nearest_id": "plate", "sensor": "cam", "latency_s": 0.05},
    "/sensor/cam/spot": {"sensor": "cam", "kind": "spot", "trial_index": 0, "t_ns": 8, "t_device_ns": None, "t_arrival_ns": 9, "data": {"x": 1}},
    "/render/frames": {"frame": 3, "t_flip_ns": 50, "t_deadline_ns": 49, "interval_ns": 16_666_667, "dropped": False, "trial_index": None},
    "/log": {"timestamp": {"sec": 1, "nsec": 2}, "level": 2, "message": "hello", "name": "t", "file": "f.py", "line": 3},
}


@pytest.mark.parametrize("topic", sorted(SAMPLES))
def test_every_topic_has_a_schema_the_samples_satisfy(topic):
    schema = SCHEMAS[schema_name_for(topic)]
    jsonschema.Draft202012Validator.check_schema(schema)
    jsonschema.validate(SAMPLES[topic], schema)
    broken = dict(SAMPLES[topic])
    broken.pop(schema["required"][0])  # the schema really constrains: drop a required field
    with pytest.raises(jsonschema.ValidationError):
        jsonschema.validate(broken, schema)


def test_foxglove_log_uses_foxglove_names():
    s = SCHEMAS["foxglove.Log"]
    assert set(s["properties"]) == {"timestamp", "level", "message", "name", "file", "line"}
    assert set(s["properties"]["timestamp"]["properties"]) == {"sec", "nsec"}


def test_unknown_topic_is_refused():
    with pytest.raises(KeyError, match="unknown log topic"):
        schema_name_for("/nope")


@pytest.mark.parametrize("threaded", [False, True])
def test_round_trip_through_mcap_reader(tmp_path, threaded):
    p = tmp_path / "s.mcap"
    with SessionLog(p, threaded=threaded) as log:
        log.metadata("session", {"participant": "P01", "seeds": [1, 2]})
        log.attach("protocol.yaml", "application/yaml", b"study: x\n")
        for i in range(100):
            for topic, msg in SAMPLES.items():
                log.write(topic, msg, i * 1000)
        log.write("/target/state", {"trial_index": 0, "t": 1.0, "state": {"theta": float("nan")}}, 10**6)
        log.checkpoint()
    with open(p, "rb") as fh:
        r = make_reader(fh)
        summary = r.get_summary()
        assert summary.statistics.message_count == 100 * len(SAMPLES) + 1
        for ch in summary.channels.values():
            sc = summary.schemas[ch.schema_id]
            assert sc.encoding == "jsonschema" and ch.message_encoding == "json"
            assert sc.name == schema_name_for(ch.topic)
        last: dict[str, int] = {}
        validators: dict[int, jsonschema.Draft202012Validator] = {}
        for sc, ch, m in r.iter_messages(log_time_order=False):
            msg = json.loads(m.data)
            if sc.id not in validators:  # the schema stored in the file, not our module's copy
                validators[sc.id] = jsonschema.Draft202012Validator(json.loads(sc.data))
            validators[sc.id].validate(msg)
            assert m.log_time >= last.get(ch.topic, -1)
            last[ch.topic] = m.log_time
        md = {m.name: m.metadata for m in r.iter_metadata()}
        assert json.loads(md["session"]["seeds"]) == [1, 2]
        assert [a.data for a in r.iter_attachments()] == [b"study: x\n"]
    nan_msg = [m for _, _, m in salvage(p).decoded("/target/state")][-1]
    assert nan_msg["state"]["theta"] is None  # NaN is not JSON: stored as null, file stays valid


def test_salvage_of_every_truncation_never_raises_and_grows(tmp_path):
    p = tmp_path / "s.mcap"
    with SessionLog(p, chunk_bytes=4096) as log:
        log.metadata("session", {"participant": "P01"})
        for i in range(3000):
            log.write("/target/state", {"trial_index": 0, "t": i / 60, "state": {"i": i}}, i)
    data = p.read_bytes()
    counts = []
    for cut in sorted(random.Random(1).sample(range(9, len(data)), 40)):
        q = tmp_path / "torn.mcap"
        q.write_bytes(data[:cut])
        s = salvage(q)
        assert not s.complete or cut == len(data)
        got = [m["state"]["i"] for _, _, m in s.decoded()]
        assert got == list(range(len(got)))  # a prefix, in order, nothing invented
        counts.append(len(got))
    assert counts == sorted(counts) and counts[-1] > 2000


_WRITER = textwrap.dedent(
    """
    import sys, time
    from motorlab.logging import SessionLog
    log = SessionLog(sys.argv[1], threaded=sys.argv[2] == "1")
    t0 = time.perf_counter_ns(); i = 0
    log.metadata("session", {"participant": "P01", "t0_wall_ns": time.time_ns()}); trial = 0; next_end = t0 + 300_000_000
    while True:
        now = time.perf_counter_ns()
        log.write("/target/state", {"trial_index": trial, "t": (now - t0) / 1e9, "state": {"i": i}}, now - t0)
        i += 1
        if now >= next_end:
            log.write("/trial", {"trial_index": trial, "trial_key": str(trial), "event": "end", "participant": "P01", "t_ns": now - t0}, now - t0)
            log.checkpoint()
            print(trial, flush=True)
            trial += 1; next_end = now + 300_000_000
        log.tick()
        time.sleep(0.001)
    """
)


@pytest.mark.parametrize("threaded", ["0", "1"])
def test_kill_9_loses_at_most_a_second_and_no_finished_trial(tmp_path, threaded):
    rng = random.Random(int(threaded) + 11)
    for k in range(2):
        p = tmp_path / f"k{k}.mcap"
        proc = subprocess.Popen([sys.executable, "-c", _WRITER, str(p), threaded], stdout=subprocess.PIPE, text=True)
        ended = []
        deadline = time.monotonic() + rng.uniform(1.2, 2.5)
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if line:
                ended.append(int(line))
        t_kill_ns = time.time_ns()
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait()
        ended += [int(x) for x in proc.stdout.read().split()]
        s = salvage(p)
        assert not s.complete
        t0_wall = int(json.loads(s.metadata_dict("session")["t0_wall_ns"]))
        assert ended, "the writer never reached a trial end"
        got_ends = {m["trial_index"] for _, _, m in s.decoded("/trial")}
        assert set(ended) <= got_ends, "a trial whose end was checkpointed is missing"
        last_state_s = max(t for _, t, _ in s.decoded("/target/state")) / 1e9
        lost_s = (t_kill_ns - t0_wall) / 1e9 - last_state_s
        assert 0 <= lost_s <= 1.0, f"kill -9 lost {lost_s:.2f} s of data"


def test_recover_cli_writes_a_valid_file_and_reports(tmp_path, capsys):
    p = tmp_path / "s.mcap"
    log = SessionLog(p, chunk_bytes=2048)
    log.metadata("session", {"participant": "P01"})
    log.attach("protocol.yaml", "application/yaml", b"x: 1\n")
    for i in range(2000):
        log.write("/target/state", {"trial_index": 0, "t": i / 60, "state": {"i": i}}, i * 1_000_000)
        if i % 100 == 0:
            log.write("/render/frames", {"frame": i, "t_flip_ns": i, "interval_ns": None, "dropped": False}, i * 1_000_000)
    log._sink.flush()  # simulate the writer dying: no footer, then tear the last chunk
    data = p.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: len(data) - 700])
    with pytest.raises(Exception):
        with open(torn, "rb") as fh:
            make_reader(fh).get_summary().statistics  # noqa: B018 - mcap refuses the torn file
    out = tmp_path / "fixed.mcap"
    assert cli_main(["recover", str(torn), "-o", str(out)]) == 0
    text = capsys.readouterr().out
    s = salvage(torn)
    n_state = sum(1 for _ in s.decoded("/target/state"))
    import re

    assert re.search(rf"/target/state\s+{n_state}\n", text) and "time span" in text and "torn" in text
    with open(out, "rb") as fh:
        r = make_reader(fh)
        assert r.get_summary().statistics.message_count == len(s.messages)
        assert [m.name for m in r.iter_metadata()] == ["session"]
        assert [a.name for a in r.iter_attachments()] == ["protocol.yaml"]
        decoded = [json.loads(m.data)["state"]["i"] for _, ch, m in r.iter_messages(topics=["/target/state"])]
        assert decoded == list(range(n_state))
    torn.unlink()


@pytest.mark.parametrize("content", [b"", b"hello world", b"\x89MCAP0\r\n" + b"\xff" * 3])
def test_recover_refuses_non_mcap_with_exit_2(tmp_path, capsys, content):
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(content)
    rc = cli_main(["recover", str(bad), "-o", str(tmp_path / "o.mcap")])
    cap = capsys.readouterr()
    err = cap.err
    if content.startswith(b"\x89MCAP"):  # MCAP magic then garbage: a valid, empty recovery
        assert rc == 0 and "saved 0 messages" in cap.out
    else:
        assert rc == 2 and "not an MCAP file" in err and str(bad) in err


def test_recover_refuses_missing_file_and_same_output(tmp_path, capsys):
    assert cli_main(["recover", str(tmp_path / "none.mcap"), "-o", str(tmp_path / "o.mcap")]) == 2
    p = tmp_path / "s.mcap"
    SessionLog(p).close()
    assert cli_main(["recover", str(p), "-o", str(p)]) == 2
    assert "must differ" in capsys.readouterr().err


def test_recover_refuses_unwritable_outputs_with_exit_2(tmp_path, capsys):
    p = tmp_path / "s.mcap"
    SessionLog(p).close()
    for out, needle in ((tmp_path, "is a directory"), (p / "o.mcap", "is a file, not a directory"),
                        (tmp_path / "none" / "o.mcap", "does not exist")):
        assert cli_main(["recover", str(p), "-o", str(out)]) == 2
        err = capsys.readouterr().err
        assert needle in err and "Traceback" not in err
    assert sorted(x.name for x in tmp_path.iterdir()) == ["s.mcap"]  # nothing half-written left behind


def test_architecture_table_lists_every_topic_schema_and_field():
    """docs/ARCHITECTURE.md is what the analysis layer reads: keep it in sync with schemas.py."""
    from pathlib import Path

    from motorlab.logging.schemas import TOPICS

    doc = (Path(__file__).resolve().parents[2] / "docs" / "ARCHITECTURE.md").read_text()
    rows = {line.split("|")[1].strip().strip("`"): line for line in doc.splitlines() if line.startswith("| `/")}
    for topic, name in {**TOPICS, "/sensor/<name>/<kind>": "motorlab.SensorEvent"}.items():
        assert topic in rows, f"{topic} missing from docs/ARCHITECTURE.md"
        row = rows[topic]
        assert f"`{name}`" in row
        for field in SCHEMAS[name]["properties"]:
            assert field in row, f"{topic}: field {field!r} not documented"


def _session_with_chunks(path, n=2000):
    """A complete log of many small chunks: (path, messages written per topic)."""
    log = SessionLog(path, chunk_bytes=2048)
    log.metadata("session", {"participant": "P01"})
    written = {"/target/state": 0, "/render/frames": 0}
    for i in range(n):
        log.write("/target/state", {"trial_index": 0, "t": i / 60, "state": {"i": i}}, i * 1_000_000)
        written["/target/state"] += 1
        if i % 10 == 0:
            log.write("/render/frames", {"frame": i, "t_flip_ns": i, "interval_ns": None, "dropped": False}, i * 1_000_000)
            written["/render/frames"] += 1
    log.close()
    return written


def test_recover_drops_a_chunk_whose_crc_fails_counts_its_messages_and_exits_1(tmp_path, capsys):
    p = tmp_path / "s.mcap"
    written = _session_with_chunks(p)
    with open(p, "rb") as fh:
        chunks = make_reader(fh).get_summary().chunk_indexes
    assert len(chunks) > 5
    victim = chunks[len(chunks) // 2]
    data = bytearray(p.read_bytes())
    data[victim.chunk_start_offset + victim.chunk_length // 2] ^= 0xFF  # one flipped byte inside its records
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    out = tmp_path / "fixed.mcap"
    assert cli_main(["recover", str(bad), "-o", str(out)]) == 1
    text = capsys.readouterr().out
    with open(out, "rb") as fh:
        kept = {t: 0 for t in written}
        for _, ch, m in make_reader(fh).iter_messages():
            json.loads(m.data)  # everything written out decodes
            kept[ch.topic] += 1
    lost = {t: written[t] - kept[t] for t in written}
    first, last = victim.message_start_time // 1_000_000, victim.message_end_time // 1_000_000  # the chunk held i in [first, last]
    assert lost == {"/target/state": last - first + 1, "/render/frames": sum(1 for i in range(first, last + 1) if i % 10 == 0)}
    s = salvage(bad)
    assert s.dropped_chunks == 1 and s.dropped == {t: n for t, n in lost.items() if n}  # counted by topic, exactly the loss
    assert "CORRUPT: left out 1 chunk(s)" in text
    assert re.search(rf"/target/state\s+{lost['/target/state']}\n", text.split("CORRUPT")[1])


def test_recover_of_a_torn_tail_alone_exits_0_and_reports_no_corruption(tmp_path, capsys):
    p = tmp_path / "s.mcap"
    _session_with_chunks(p, n=500)
    data = p.read_bytes()
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(data[: len(data) // 2])  # a kill: no footer, the last chunk cut
    assert cli_main(["recover", str(torn), "-o", str(tmp_path / "o.mcap")]) == 0
    text = capsys.readouterr().out
    assert "torn" in text and "CORRUPT" not in text


def test_recover_drops_json_messages_that_do_not_decode_and_exits_1(tmp_path, capsys):
    from mcap.writer import Writer

    p = tmp_path / "j.mcap"
    with open(p, "wb") as fh:
        w = Writer(fh)
        w.start()
        sid = w.register_schema("motorlab.TargetState", "jsonschema", b"{}")
        cid = w.register_channel("/target/state", "json", sid)
        for i, blob in enumerate([b'{"t": 0}', b'{"t": 1', b'{"t": 2}', b"\xff\xfe"]):
            w.add_message(cid, log_time=i, data=blob, publish_time=i)
        w.finish()
    out = tmp_path / "o.mcap"
    assert cli_main(["recover", str(p), "-o", str(out)]) == 1
    text = capsys.readouterr().out
    assert "left out 2 JSON messages that do not decode" in text
    with open(out, "rb") as fh:
        assert [json.loads(m.data)["t"] for _, _, m in make_reader(fh).iter_messages()] == [0, 2]
