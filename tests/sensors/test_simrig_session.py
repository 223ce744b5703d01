"""The rig session end to end on a simulated clock, and the live sensor plugin."""

import math
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from motorlab.api import SensorContext, Shape
from motorlab.clock import SessionClock
from motorlab.errors import BadInput
from sensors.simrig.accuracy import rig_accuracy
from sensors.simrig.offline import SwingingStar, run_trials
from sensors.simrig.session import RigSession
from sensors.simulated_rig import SimulatedRigSensor

NS = 1_000_000_000


def bouncing_plate(speed=2000.0, x0=100.0, x1=1180.0, y=360.0, radius=40.0):
    """A plate sweeping left and right at constant speed (triangle wave), projector px."""
    span = x1 - x0

    def x_at(t):
        u = (speed * max(t, 0.0)) % (2 * span)
        return x0 + (u if u <= span else 2 * span - u)

    def view(t):
        return [Shape("plate1", x_at(t), y, radius)]

    return view, x_at


def test_fast_plate_is_scored_against_its_past_position():
    """2000 px/s, ~100 ms round trip: hits tested where the plate was at the hit's
    compensated time agree with the ground truth; tested where it is on arrival, they miss."""
    view, x_at = bouncing_plate()
    settings = {"noise_floor_px": 0.0, "noise_gain": 0.0, "drop_rate": 0.0, "camera_delay_s": 0.08,
                "display_lag_s": 0.02, "plate4_first": False}
    rig = RigSession(settings, view, seed=1, t_start_ns=0)
    assert 0.095 < rig.latency_s < 0.115
    t0_ns = int(0.5 * NS)
    events = []
    for k in range(int(24.0 * 60)):
        now = int(k * NS / 60)
        if now >= t0_ns and rig._t0_ns is None:
            rig.begin_trial(0, t0_ns)
        rig.on_main(now)
        rig.on_camera(now)
        events += rig.drain()
    truths = [e for e in events if e.kind == "truth"]
    hits = [e for e in events if e.kind == "hit"]
    assert len(truths) >= 20
    r = 40.0
    agree_past = agree_now = n_truth_hits = 0
    for tr in truths:
        t_target = (tr.data["t_target_ns"] - t0_ns) / NS
        truly_hit = abs(tr.data["x"] - x_at(t_target)) <= r and abs(tr.data["y"] - 360.0) <= r
        n_truth_hits += truly_hit
        seen = [h for h in hits if abs(h.t_ns - tr.t_ns) < 0.1 * NS]
        if not seen:  # the lead went past a turnaround and off the screen: nothing to detect
            assert not (0 <= tr.data["x"] <= 1280)
            agree_past += not truly_hit
            agree_now += not truly_hit
            continue
        h = seen[0]
        past = math.hypot(h.data["x"] - x_at((h.t_ns - t0_ns) / NS), h.data["y"] - 360.0) <= r
        now = math.hypot(h.data["x"] - x_at((h.t_arrival_ns - t0_ns) / NS), h.data["y"] - 360.0) <= r
        agree_past += past == truly_hit
        agree_now += now == truly_hit
    n = len(truths)
    assert n_truth_hits >= 0.6 * n  # the shooter leads a constant-speed plate well (not past turnarounds)
    assert agree_past >= 0.95 * n
    # ~200 px late: the present position scores the true hits as misses
    assert agree_now <= n - 0.5 * n_truth_hits


def test_offline_trials_complete_with_every_pulse_detected():
    rig, records = run_trials({}, n_trials=2, seed=7)
    assert all(r.finished for r in records)  # every plate went down on the simulated target
    for r in records:
        truths = [e for e in r.events if e.kind == "truth"]
        hits = [e for e in r.events if e.kind == "hit"]
        assert truths[0].data["intended"] == "activator"
        plate_truths = [e for e in truths if e.data["intended"] != "activator"]
        assert plate_truths[0].data["intended"] == "plate4"  # the 3-Gun rule is on by default
        assert len(hits) == len(truths)
        for tr, h in zip(sorted(truths, key=lambda e: e.t_ns), sorted(hits, key=lambda e: e.t_ns)):
            assert math.hypot(tr.data["x"] - h.data["x"], tr.data["y"] - h.data["y"]) < 4.0
            assert abs(h.t_ns - tr.data["t_target_ns"]) < NS / 30
    st = rig.camera.stats
    assert st.dropped / st.exposed == pytest.approx(0.01, abs=0.015)
    events = [e for r in records for e in r.events]
    acc = rig_accuracy([e for e in events if e.kind == "truth"], [e for e in events if e.kind == "hit"])
    assert acc.found == acc.pulses == acc.hits and acc.false_hits == 0
    assert acc.position_error_px["mean"] < 1.5 and acc.time_error_s["max_abs"] < 1 / 30


def test_accuracy_counts_a_displaced_hit_as_false_and_its_pulse_as_lost():
    truths = [{"t_ns": k * NS, "data": {"t_target_ns": k * NS, "x": 100.0 * k, "y": 50.0}} for k in range(1, 5)]
    hits = [{"t_ns": k * NS + 5_000_000, "data": {"x": 100.0 * k + 1.0, "y": 50.0}} for k in range(1, 5)]
    hits[2]["data"]["x"] += 200.0
    acc = rig_accuracy(truths, hits)
    assert (acc.pulses, acc.hits, acc.found, acc.false_hits) == (4, 4, 3, 1)
    assert acc.position_error_px["mean"] == pytest.approx(1.0)
    assert acc.time_error_s["mean"] == pytest.approx(0.005)


def test_plugin_runs_in_real_time_and_shoots_the_activator():
    clock = SessionClock()
    star = SwingingStar()
    ctx = SensorContext(clock=clock, projector_size=(1280, 720), seed=3, target_view=lambda t=None: star.shapes(0.0))
    sensor = SimulatedRigSensor()
    sensor.configure({"reaction_median_s": 0.15, "camera_delay_s": 0.05}, ctx)
    sensor.start()
    events = []
    try:
        # Wait for the conditions, with deadlines generous for a loaded machine (unloaded: a hit
        # in ~0.5 s, a fresh frame at every poll).
        t_end = time.perf_counter() + 60.0
        while time.perf_counter() < t_end and sum(e.kind == "hit" for e in events) < 3:
            events += sensor.poll()
            time.sleep(1 / 60)
        t_end = time.perf_counter() + 20.0
        while True:  # the camera thread keeps delivering: its newest frame is a recent one
            health = sensor.health()
            fresh = health.last_frame_ns is not None and 0 < clock.now_ns() - health.last_frame_ns < 0.5 * NS
            if fresh or time.perf_counter() > t_end:
                break
            events += sensor.poll()
            time.sleep(1 / 60)
    finally:
        sensor.stop()
    assert health.ok, health.reason
    assert fresh, f"newest frame {(clock.now_ns() - (health.last_frame_ns or 0)) / NS:.2f} s old"
    kinds = {e.kind for e in events}
    assert {"status", "truth", "hit"} <= kinds
    # The activator stays up (no host registers the hits), so the shooter shoots it again: each hit
    # is paired with its own pulse (nearest target time). One onset hit in ~300 lands up to ~10 px
    # off (a pulse caught dimly at an exposure's end, tests/sensors/test_simrig_camera.py): the
    # median of three is held to the single-hit bound, each hit to the tail.
    hits = [e for e in events if e.kind == "hit"][:3]
    truths = [e for e in events if e.kind == "truth"]
    assert len(hits) == 3 and all(t.data["intended"] == "activator" for t in truths)
    own = [min(truths, key=lambda t: abs(t.data["t_target_ns"] - h.t_ns)) for h in hits]
    assert len({id(t) for t in own}) == 3
    assert all(abs(t.data["t_target_ns"] - h.t_ns) < NS / 30 for h, t in zip(hits, own))
    miss = [math.hypot(h.data["x"] - t.data["x"], h.data["y"] - t.data["y"]) for h, t in zip(hits, own)]
    assert np.median(miss) < 4.0 and max(miss) < 15.0, miss
    assert all(h.t_ns < h.t_arrival_ns <= clock.now_ns() for h in hits)
    ts = [e.t_arrival_ns for e in events if e.kind in ("hit", "frame", "status") and e.t_arrival_ns]
    assert ts == sorted(ts)


def test_plugin_rejects_bad_settings_naming_the_field():
    ctx = SensorContext(clock=SessionClock())
    with pytest.raises(BadInput, match="strategy"):
        SimulatedRigSensor().configure({"strategy": "random"}, ctx)
    with pytest.raises(BadInput, match="unknown setting.*fps"):
        SimulatedRigSensor().configure({"fps": 30}, ctx)
    with pytest.raises(BadInput, match="exposure_s"):
        SimulatedRigSensor().configure({"camera_fps": 60.0, "exposure_s": 0.03}, ctx)


def test_passes_the_core_sensor_conformance_check():
    from tests.conftest import check_sensor_under_load

    rep = check_sensor_under_load(SimulatedRigSensor, settings={"upside_down": True, "drop_rate": 0.1})
    assert not rep.warnings
    assert any("last_frame_ns advances" in p for p in rep.passed)


def test_same_seed_same_run_other_seed_other_run():
    def run(seed):
        _, recs = run_trials({"drop_rate": 0.05}, n_trials=1, seed=seed)
        return [(e.kind, e.t_ns, round(e.data["x"], 6), round(e.data["y"], 6))
                for r in recs for e in r.events if e.kind in ("truth", "hit")]

    a, b, c = run(21), run(21), run(22)
    assert a == b and len(a) >= 12
    assert a != c


def test_a_camera_thread_failure_shows_in_health_and_status(monkeypatch):
    clock = SessionClock()
    ctx = SensorContext(clock=clock, target_view=lambda t=None: [])
    sensor = SimulatedRigSensor()
    sensor.configure({}, ctx)
    sensor.start()
    try:
        def broken(now_ns):
            raise RuntimeError("synthetic failure")

        monkeypatch.setattr(sensor._rig, "on_camera", broken)
        t_end = time.perf_counter() + 30.0  # generous: the thread fails at its next frame (~0.1 s unloaded)
        while sensor.health().ok and time.perf_counter() < t_end:
            time.sleep(0.02)
        health = sensor.health()
        events = sensor.poll()
    finally:
        sensor.stop()
    assert not health.ok and "synthetic failure" in health.reason
    assert any(e.kind == "status" and e.data.get("status") == "error" for e in events)


def test_latency_comes_from_the_selftest_file_the_protocol_names(tmp_path):
    path = tmp_path / "latency.json"
    path.write_text('{"latency_s": 0.123, "round_trip_s": 0.1, "n": 30, "method": "median of 30 flashes"}')
    rig = RigSession({"latency_file": str(path)}, None, seed=1)
    assert rig.latency_s == 0.123 and rig.camera.pipeline.latch.config.latency_s == 0.123
    assert rig.describe()["latency"]["source"] == f"file {path}"
    path.write_text('{"latency_s": "fast"}')
    with pytest.raises(BadInput, match="latency_file.*latency_s"):
        RigSession({"latency_file": str(path)}, None, seed=1)
    with pytest.raises(BadInput, match="latency_file.*not found"):
        RigSession({"latency_file": str(tmp_path / "none.json")}, None, seed=1)


def test_a_restart_keeps_the_sessions_calibration_and_latency():
    ctx = SensorContext(clock=SessionClock(), target_view=lambda t=None: [])
    sensor = SimulatedRigSensor()
    sensor.configure({}, ctx)
    sensor.start()
    try:
        first = sensor._rig
        sensor.stop()
        sensor.start()  # what the host does after a stall
        second = sensor._rig
    finally:
        sensor.stop()
    assert second is not first
    assert second.latency is first.latency and second.camera.calibration is first.camera.calibration
    assert second.camera.pipeline.mapping is first.camera.calibration.mapping
    sensor.configure({"camera_delay_s": 0.03}, ctx)  # reconfigured: a new rig, measured afresh
    sensor.start()
    try:
        assert sensor._rig.latency["latency_s"] < first.latency["latency_s"] - 0.02
    finally:
        sensor.stop()
