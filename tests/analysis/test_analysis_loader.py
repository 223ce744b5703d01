"""Loader round trip: values read equal values logged (platform logger, torn log, many sessions)."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pandas as pd
import pytest
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader, breakup_chunk

from motorlab.errors import BadInput
from motorlab_analysis import load_session

NS = 1_000_000_000


def _rows_equal(table: pd.DataFrame, logged: list[tuple[int, dict]], fields: list[str]) -> None:
    assert len(table) == len(logged)
    table = table.sort_values("log_time_ns", kind="stable").reset_index(drop=True)
    order = sorted(range(len(logged)), key=lambda i: logged[i][0])  # the loader sorts by log time (stable)
    for row, i in zip(table.itertuples(index=False), order):
        t_ns, msg = logged[i]
        assert row.log_time_ns == t_ns
        assert row.t == pytest.approx(t_ns / NS, abs=1e-12)
        for f in fields:
            got, want = getattr(row, f), msg[f]
            if want is None:
                assert got is None or pd.isna(got), f
            else:
                assert got == want, f


def test_hits_and_trial_events_round_trip(scripted):
    path, truth = scripted
    data = load_session(path)
    _rows_equal(data.hits, truth.logged["/hits"],
                ["trial_index", "phase", "t_ns", "t_trial", "x", "y", "target_id", "miss_distance_px", "nearest_id",
                 "sensor", "latency_s"])
    _rows_equal(data.trials, truth.logged["/trial"], ["trial_index", "trial_key", "event", "block", "condition",
                                                      "practice", "participant", "t_ns"])
    prepares = data.trials[data.trials["event"] == "prepare"].reset_index(drop=True)
    logged = [m for _, m in truth.logged["/trial"] if m["event"] == "prepare"]
    assert list(prepares["params_target_params_b1"]) == [m["params"]["target_params"]["b1"] for m in logged]
    ends = data.trials[data.trials["event"] == "end"]
    assert list(ends["outcome_hits"]) == [m["outcome"]["hits"] for _, m in truth.logged["/trial"] if m["event"] == "end"]


def test_state_and_shapes_round_trip(scripted):
    path, truth = scripted
    data = load_session(path)
    logged = truth.logged["/target/state"]
    state = data.state
    assert len(state) == len(logged)
    np.testing.assert_array_equal(state["theta1"], [m["state"]["theta1"] for _, m in logged])
    np.testing.assert_array_equal(state["omega2"], [m["state"]["omega2"] for _, m in logged])
    np.testing.assert_array_equal(state["t_trial"], [m["t"] for _, m in logged])  # the message's t is trial time
    np.testing.assert_array_equal(state["masses_3"], [m["state"]["masses"][2] for _, m in logged])
    shapes = data.shapes
    flat = [(t, m["trial_index"], m["t"], s) for t, m in truth.logged["/target/shapes"] for s in m["shapes"]]
    assert len(shapes) == len(flat)
    np.testing.assert_array_equal(shapes["x"], [s["x"] for *_, s in flat])
    assert list(shapes["id"]) == [s["id"] for *_, s in flat]
    assert list(shapes["active"]) == [s["active"] for *_, s in flat]
    np.testing.assert_array_equal(shapes["log_time_ns"], [t for t, *_ in flat])


def test_metadata_and_attachment(scripted):
    path, truth = scripted
    data = load_session(path)
    row = data.sessions.iloc[0]
    assert row["participant"] == truth.participant
    assert row["wall_time_of_zero_ns"] == truth.wall_time_of_zero_ns
    assert row["wall_time_of_zero"] == pd.Timestamp(truth.wall_time_of_zero_ns, unit="ns", tz="UTC")
    assert row["protocol"] == "scripted-pilot"
    assert row["versions"] == {"motorlab": "0.1.0", "deathstar": "0.1.0"}
    assert row["git_revision"] == "0123abc" and not row["torn"]
    sid = row["session"]
    assert data.attachments[sid]["protocol.yaml"] == b"name: scripted-pilot\n"
    protocol_json = data.metadata[sid]["protocol"]["json"]  # JSON text in the record, decoded by the loader
    assert protocol_json == {"name": "scripted-pilot", "blocks": 2}
    assert (data.hits["participant"] == truth.participant).all()


def _messages_in_complete_chunks(path, cut: int) -> int:
    """Independent count: messages inside chunks that end before byte ``cut`` (from the intact file's index)."""
    with open(path, "rb") as fh:
        summary = make_reader(fh).get_summary()
        count = 0
        for index in summary.chunk_indexes:
            if index.chunk_start_offset + index.chunk_length > cut:
                continue
            fh.seek(index.chunk_start_offset)
            chunk = next(StreamReader(fh, skip_magic=True, emit_chunks=True).records)
            count += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
    return count


def test_torn_log_salvages_every_complete_chunk(scripted, tmp_path):
    path, truth = scripted
    with open(path, "rb") as fh:
        chunks = sorted(make_reader(fh).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 3, "the fixture must span several chunks for this test to mean anything"
    middle = chunks[len(chunks) // 2]
    cut = middle.chunk_start_offset + middle.chunk_length // 2  # mid-chunk, no footer
    torn = tmp_path / "torn.mcap"
    shutil.copyfile(path, torn)
    with open(torn, "r+b") as fh:
        fh.truncate(cut)
    with pytest.raises(Exception):  # the seeking reader refuses it: this really is a torn file
        with open(torn, "rb") as fh:
            list(make_reader(fh).iter_messages())
    data = load_session(torn)
    expected = _messages_in_complete_chunks(path, cut)
    all_logged = sorted((t, topic, m) for topic, ms in truth.logged.items() for t, m in ms)
    assert 0 < expected < len(all_logged)
    assert data.sessions.iloc[0]["torn"]
    assert data.sessions.iloc[0]["n_messages"] == expected
    # What was salvaged is exactly what was logged: per topic, the first k messages, value for value.
    salvaged = 0
    for topic, logged in truth.logged.items():
        table = data[topic]
        k = len(table)
        salvaged += len({*table["log_time_ns"]}) if topic == "/target/shapes" else k
        if topic == "/hits":
            first = logged[:k]
            assert list(table["t_ns"]) == [m["t_ns"] for _, m in first]
            assert list(table["x"]) == [m["x"] for _, m in first]
        if topic == "/target/state":
            assert list(table["theta1"]) == [m["state"]["theta1"] for _, m in logged[:k]]
    assert salvaged == expected
    assert data.sessions.iloc[0]["participant"] == truth.participant  # metadata precedes the first chunk


def test_many_sessions_concatenate_with_keys(two_sessions):
    folder, sessions = two_sessions
    data = load_session(folder)  # a directory of logs
    assert sorted(data.sessions["participant"]) == ["P01", "P02"]
    assert data.participants == ["P01", "P02"]
    for path, truth in sessions:
        sid = data.sessions.loc[data.sessions["path"] == str(path), "session"].iloc[0]
        for topic in ("/hits", "/trial", "/target/state"):
            mine = data[topic][data[topic]["session"] == sid]
            assert len(mine) == len(truth.logged[topic])
            assert (mine["participant"] == truth.participant).all()
        mine = data.hits[data.hits["session"] == sid]
        np.testing.assert_array_equal(np.sort(mine["t_ns"]), np.sort([m["t_ns"] for _, m in truth.logged["/hits"]]))
    same = load_session([p for p, _ in sessions])  # an explicit list gives the same tables
    pd.testing.assert_frame_equal(same.hits, data.hits)


def test_bad_inputs_name_the_file(tmp_path):
    with pytest.raises(BadInput, match="no such file"):
        load_session(tmp_path / "missing.mcap")
    text = tmp_path / "notes.mcap"
    text.write_text("participant,time\n")
    with pytest.raises(BadInput, match="notes.mcap.*not an MCAP"):
        load_session(text)
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(BadInput, match="holds no .mcap"):
        load_session(empty)


def test_any_truncation_loads_and_summarises_without_error(scripted, tmp_path):
    """Cut the log anywhere past its header: what loads only grows with the cut, and summaries never fail."""
    from motorlab_analysis.summary import aggregate, trial_summary

    path, truth = scripted
    raw = path.read_bytes()
    previous = -1
    for fraction in (0.001, 0.05, 0.2, 0.45, 0.7, 0.95, 0.9999):
        cut = tmp_path / "cut.mcap"
        cut.write_bytes(raw[: int(len(raw) * fraction)])
        data = load_session(cut)
        n = int(data.sessions.iloc[0]["n_messages"])
        assert n >= previous and bool(data.sessions.iloc[0]["torn"])
        previous = n
        summary = trial_summary(data)
        assert len(summary) <= len(truth.trials)
        assert set(summary.get("status", [])) <= {"completed", "aborted", "incomplete"}
        aggregate(summary)
    assert previous == sum(len(v) for v in truth.logged.values())  # the footer alone was lost at the last cut


def test_empty_file_is_bad_input_saying_so(tmp_path):
    empty = tmp_path / "killed.mcap"
    empty.write_bytes(b"")
    with pytest.raises(BadInput, match="empty"):
        load_session(empty)


def test_a_copy_of_a_log_is_loaded_once(scripted, tmp_path):
    """A torn log beside its recovered copy must not count its trials twice."""
    path, truth = scripted
    folder = tmp_path / "study"
    folder.mkdir()
    raw = path.read_bytes()
    (folder / "session-1.mcap").write_bytes(raw[: len(raw) // 2])  # the torn original
    (folder / "session-1.recovered.mcap").write_bytes(raw)  # a full copy
    with pytest.warns(UserWarning, match="same session part"):
        data = load_session(folder)
    assert list(data.sessions["path"]) == [str(folder / "session-1.recovered.mcap")]
    assert len(data.hits) == len(truth.logged["/hits"])


def test_json_decoder_factory_plugs_into_mcaps_reader(scripted):
    from motorlab_analysis.decoding import JsonDecoderFactory

    path, truth = scripted
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[JsonDecoderFactory()])
        decoded = [(m.log_time, obj) for _, c, m, obj in reader.iter_decoded_messages(topics=["/hits"], log_time_order=False)]
    assert decoded == truth.logged["/hits"]
