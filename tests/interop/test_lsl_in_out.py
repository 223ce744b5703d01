"""Lab Streaming Layer in and out (docs/spec/lsl.md), against send and receive times taken in this process."""

from __future__ import annotations

import threading
import time
import uuid

import numpy as np
import pylsl
import pytest

from motorlab.api import SensorContext
from motorlab.clock import SessionClock
from motorlab.lsl.markers import MARKER_EVENTS


def _topic(run, source):
    return f"/lsl/{run.emg_name}/{source}"


def test_two_streams_of_one_name_get_distinct_topics(interop_messages, interop_run):
    lsl_topics = sorted(t for t in interop_messages if t.startswith("/lsl/"))
    assert lsl_topics == [_topic(interop_run, "emg-A"), _topic(interop_run, "emg-B")]
    strings = [m["values"] for _, _, m in interop_messages[_topic(interop_run, "emg-B")]]
    assert strings and all(len(v) == 1 and isinstance(v[0], str) for v in strings)
    # recorded from when the inlet opened, then in order, none lost, none invented
    first = interop_run.strings_sent.index(strings[0][0])
    assert [v[0] for v in strings] == interop_run.strings_sent[first:]


def test_recorded_session_times_match_send_times_within_1ms(interop_messages, interop_run):
    recorded = [m for _, _, m in interop_messages[_topic(interop_run, "emg-A")]]
    assert len(recorded) > 100
    sent = {stamp: (before, after, values) for stamp, before, after, values in interop_run.sent}
    origin = interop_run.clock._origin_ns  # the session clock is perf_counter_ns minus this
    worst = 0
    for m in recorded:
        assert {"lsl_timestamp", "t_ns", "values"} <= set(m)
        before, after, values = sent[m["lsl_timestamp"]]  # the stamp as sent, unchanged
        np.testing.assert_allclose(m["values"], values, rtol=1e-6)  # float32 on the wire
        early, late = (before - origin) - m["t_ns"], m["t_ns"] - (after - origin)
        worst = max(worst, early, late)  # how far outside the interval the send instant lies in
    assert worst < 1_000_000, f"recorded session time up to {worst / 1e6:.3f} ms from the send time"
    # the first sample the inlet saw is the first sent after it opened: recording is contiguous
    ks = [int(m["values"][0]) for m in recorded]
    assert ks == list(range(ks[0], ks[0] + len(ks)))


def test_a_stream_that_stops_mid_trial_is_a_health_event_and_the_trial_completes(interop_messages, interop_run):
    health = [m for _, _, m in interop_messages["/sensor/lsl_inlet/health"]]
    lost = [h for h in health if h["data"]["status"] == "lost"]
    assert len(lost) == 1 and lost[0]["data"]["source_id"] == "emg-A"  # the irregular emg-B is never lost for silence
    silence_s = (lost[0]["t_ns"] - (interop_run.stopped_perf_ns - interop_run.clock._origin_ns)) / 1e9
    assert 0.98 <= silence_s < 2.0  # 100 Hz: lost after max(1 s, 10 periods) = 1 s (from the last sample, sent <= 10 ms before the stop)
    trial = lost[0]["trial_index"]
    assert trial is not None
    events = [m["event"] for _, _, m in interop_messages["/trial"] if m["trial_index"] == trial]
    assert events[-1] == "end" and "aborted" not in events
    ends = [m for _, _, m in interop_messages["/trial"] if m["event"] == "end"]
    assert len(ends) == 2  # the session went on
    assert any("lost" in m["message"] for _, _, m in interop_messages["/log"])


def test_the_marker_outlet_is_received_by_an_inlet(interop_messages, interop_run):
    markers = interop_run.markers
    events = [m["event"] for _, m in markers]
    assert set(events) == set(MARKER_EVENTS)
    assert events[0] == "session_start" and events[-1] == "session_end"
    # Stamped on LSL's clock with the event's own session time: LSL time = (origin + t_ns) on this host's monotonic clock.
    origin_s = interop_run.clock._origin_ns / 1e9
    offsets = np.array([stamp - (origin_s + m["t_ns"] / 1e9) for stamp, m in markers])
    assert np.max(np.abs(offsets)) < 1e-3
    # Every logged hit and trial phase is there, at its logged time.
    logged_hits = sorted(m["t_ns"] for _, _, m in interop_messages["/hits"])
    assert sorted(m["t_ns"] for _, m in markers if m["event"] == "hit") == logged_hits
    motion = {m["trial_index"]: m["t_ns"] for _, _, m in interop_messages["/trial"] if m["event"] == "motion_start"}
    assert {m["trial_index"]: m["t_ns"] for _, m in markers if m["event"] == "motion_start"} == motion
    # A plate departure per plate down, at its departure time from the target's own state.
    last_state = {}
    for _, _, m in interop_messages["/target/state"]:
        last_state[m["trial_index"]] = m["state"]
    for trial, state in last_state.items():
        deps = sorted((m["plate"], m["t_ns"]) for _, m in markers if m["event"] == "plate_departure" and m["trial_index"] == trial)
        assert [p for p, _ in deps] == sorted(state["plates_down"])
        for plate, t_ns in deps:
            assert t_ns == motion[trial] + int(round(state["departures"][plate - 1] * 1e9))


def test_single_stream_topic_and_not_found_health_without_a_session():
    """The plugin alone: one stream of its name -> /lsl/<name>; a name nobody sends -> not_found, no exception."""
    from sensors.lsl_inlet import LslInletSensor

    name = f"solo-{uuid.uuid4().hex[:8]}"
    outlet = pylsl.StreamOutlet(pylsl.StreamInfo(name, "EEG", 1, 0, pylsl.cf_int32, "solo"))
    clock = SessionClock()
    sensor = LslInletSensor()
    sensor.configure({"name": name, "resolve_timeout_s": 3.0}, SensorContext(clock=clock))
    sensor.start()
    try:
        stop = threading.Event()

        def send():
            k = 0
            while not stop.is_set():
                outlet.push_sample([k])
                k += 1
                time.sleep(0.01)

        sender = threading.Thread(target=send, daemon=True)
        sender.start()
        deadline = time.monotonic() + 5
        got = []
        while time.monotonic() < deadline and len([e for e in got if e.kind == "sample"]) < 10:
            got += sensor.poll()
            time.sleep(0.02)
        stop.set()
    finally:
        sensor.stop()
    samples = [e for e in got if e.kind == "sample"]
    assert len(samples) >= 10 and {e.topic for e in samples} == {f"/lsl/{name}"}
    assert all(isinstance(v, int) for e in samples for v in e.data["values"])
    assert sensor.health().last_frame_ns is None  # never a reason to abort a trial

    missing = LslInletSensor()
    missing.configure({"name": f"nobody-{uuid.uuid4().hex[:8]}", "resolve_timeout_s": 0.2}, SensorContext(clock=clock))
    (event,) = missing.poll()
    assert event.kind == "health" and event.data["status"] == "not_found"


def test_name_is_required():
    from motorlab.errors import BadInput
    from sensors.lsl_inlet import LslInletSensor

    with pytest.raises(BadInput, match="'name' is required"):
        LslInletSensor().configure({}, SensorContext(clock=SessionClock()))
