"""The real-time runtime: hits resolved against the past, sensor stalls, resume planning, frame pacing."""

from __future__ import annotations

import math

import pytest

from motorlab.api import SensorEvent
from motorlab.cli import main as cli_main
from motorlab.clock import SessionClock
from motorlab.display import FramePacer
from motorlab.logging.reader import salvage
from motorlab.scheduler import items_to_run
from motorlab.scheduler.hits import resolve_hit


def _run(proto, out, capsys):
    rc = cli_main(["run", str(proto), "--out", str(out), "--no-realtime"])
    cap = capsys.readouterr()
    assert rc == 0, cap.err
    return cap


def test_fast_target_hit_with_latency_is_scored_on_the_past_position(tmp_path, capsys, example_plugin, data_root):
    from swinging_plate.target import SwingingPlate

    _run(data_root / "swinging_latency.yaml", tmp_path, capsys)
    s = salvage(tmp_path / "swing_latency" / "P01.mcap")
    hits = [h for _, _, h in s.decoded("/hits") if h["phase"] == "motion"]
    prepares = {m["trial_index"]: m for _, _, m in s.decoded("/trial") if m["event"] == "prepare"}
    assert len(hits) == 2
    for h in hits:
        assert h["target_id"] == "plate" and h["latency_s"] >= 0.1
        assert h["t_trial"] == pytest.approx(0.27, abs=1e-6)
        # independent truth: a fresh plugin instance, same parameters and seed
        tg = SwingingPlate()
        tg.reset(prepares[h["trial_index"]]["params"]["target_params"], prepares[h["trial_index"]]["seed"])
        tg.step(h["t_trial"])
        then = tg.shapes()[0]
        assert math.hypot(then.x - h["x"], then.y - h["y"]) < 0.5  # history is interpolated between 60 Hz steps
        tg.step(h["t_trial"] + h["latency_s"])
        now = tg.shapes()[0]
        assert math.hypot(now.x - h["x"], now.y - h["y"]) > 3 * now.radius, "the present position would have been a miss"
        # and the log agrees: the plate as drawn when the hit arrived was far from the shot
        drawn = [m for _, t, m in s.decoded("/target/shapes") if m["trial_index"] == h["trial_index"] and m["t"] >= h["t_trial"] + h["latency_s"]]
        plate = next(sh for sh in drawn[0]["shapes"] if sh["id"] == "plate")
        assert math.hypot(plate["x"] - h["x"], plate["y"] - h["y"]) > plate["radius"]
    ends = [m for _, _, m in s.decoded("/trial") if m["event"] == "end"]
    assert all(m["outcome"]["end_reason"] == "all_down" and m["outcome"]["hits"] == 1 for m in ends)


def test_sensor_stall_aborts_within_1s_and_the_session_goes_on(tmp_path, capsys, example_plugin, data_root):
    _run(data_root / "swinging_stall.yaml", tmp_path, capsys)
    s = salvage(tmp_path / "swing_stall" / "P01.mcap")
    ev = [m for _, _, m in s.decoded("/trial")]
    by = {(m["trial_index"], m["event"]): m for m in ev}
    assert (1, "aborted") in by and (1, "end") not in by
    assert "stalled" in by[(1, "aborted")]["reason"]
    # the scripted camera stops delivering frames when trial 1's motion starts
    delay_s = (by[(1, "aborted")]["t_ns"] - by[(1, "motion_start")]["t_ns"]) / 1e9
    assert 0.3 < delay_s < 1.0, delay_s
    assert by[(0, "end")]["outcome"]["end_reason"] == "all_down"
    assert by[(2, "end")]["outcome"]["end_reason"] == "all_down", "the session goes on after the abort"
    logs = [m for _, _, m in s.decoded("/log")]
    assert any(m["level"] == 4 and "aborted" in m["message"] for m in logs)


class _Plate:
    """Minimal target: one element moving right at 1000 px/s, an activator at rest."""

    def hit_test(self, x, y, t):
        from motorlab.api import HitResult

        cx = 1000.0 * t
        d = math.hypot(x - cx, y) - 10.0
        da = math.hypot(x - 500.0, y - 500.0) - 10.0
        if da < d:
            return HitResult("activator" if da <= 0 else None, da, "activator", t)
        return HitResult("plate" if d <= 0 else None, d, "plate", t)


def test_resolver_uses_the_hit_time_and_phase_rules():
    ev = SensorEvent("hit", t_ns=1_300_000_000, data={"x": 300.0, "y": 0.0}, t_arrival_ns=1_400_000_000)
    r = resolve_hit(_Plate(), ev, sensor="cam", trial_index=0, phase="motion", t0_ns=1_000_000_000, now_ns=1_500_000_000)
    assert r.message["t_trial"] == pytest.approx(0.3) and r.result.target_id == "plate" and r.counts
    assert r.message["latency_s"] == pytest.approx(0.1)
    # activator phase: the target is at rest and only the activator counts
    r2 = resolve_hit(_Plate(), SensorEvent("hit", 5, {"x": 0.0, "y": 0.0}), sensor="cam", trial_index=0, phase="activator", t0_ns=None, now_ns=10)
    assert r2.result.target_id == "plate" and not r2.counts
    r3 = resolve_hit(_Plate(), SensorEvent("hit", 5, {"x": 500.0, "y": 500.0}), sensor="cam", trial_index=0, phase="activator", t0_ns=None, now_ns=10)
    assert r3.counts and r3.message["latency_s"] == pytest.approx(5e-9)
    # in motion, the activator no longer counts
    r4 = resolve_hit(_Plate(), SensorEvent("hit", 1_000_000_000, {"x": 500.0, "y": 500.0}), sensor="cam", trial_index=0, phase="motion", t0_ns=1_000_000_000, now_ns=2)
    assert r4.result.target_id == "activator" and not r4.counts


class _T:
    def __init__(self, i):
        self.index, self.target_params = i, {}


class _S:
    def __init__(self, name):
        self.text = name


def test_items_to_run_skips_finished_trials_and_repeats_the_last_screen():
    welcome, brk, end = _S("welcome"), _S("break"), _S("end")
    items = [welcome, _T(0), _T(1), brk, _T(2), _T(3), end]
    assert items_to_run(items, set()) == items
    got = items_to_run(items, {0, 1, 2})
    assert got[0] is brk and [x.index for x in got[1:] if hasattr(x, "index")] == [3] and got[-1] is end
    got = items_to_run(items, {0, 2})  # an aborted/finished trial later than an unfinished one is still skipped
    assert got[0] is welcome and [x.index for x in got if hasattr(x, "index")] == [1, 3]
    assert items_to_run(items, {0, 1, 2, 3}) == []


class _FakeClock:
    def __init__(self):
        self.t = 0

    def now_ns(self):
        return self.t


def test_pacer_marks_late_flips_dropped_and_skips_to_the_next_deadline():
    c = _FakeClock()
    p = FramePacer(c, 60.0)
    period = p.period_ns
    d0 = p.next_deadline()
    c.t = d0
    f0 = p.flipped(d0, c.t)
    assert f0.interval_ns is None and not f0.dropped
    d1 = p.next_deadline()
    assert d1 == d0 + period
    c.t = d1 + int(0.1 * period)  # 10 % late: not dropped
    f1 = p.flipped(d1, c.t)
    assert not f1.dropped
    c.t += int(1.5 * period)  # the next frame overran by 1.5 periods
    d2 = p.next_deadline()
    assert d2 > c.t and (d2 - d0) % period == 0, "deadlines stay on the original grid"
    c.t = d2
    assert p.flipped(d2, c.t).dropped


def test_deadline_loop_keeps_the_rate_without_drift():
    """Frames come at the period (Clock.tick drifted 3-8 % on these machines), never before their deadline."""
    from motorlab.display import drop_realtime_priority, request_realtime_priority

    clock = SessionClock()
    p = FramePacer(clock, 60.0)
    flips, deadlines = [], []
    request_realtime_priority()  # as `platform run` does; restored below
    try:
        for _ in range(61):
            d = p.next_deadline()
            p.wait(d)
            flips.append(clock.now_ns())
            deadlines.append(d)
            p.flipped(d, flips[-1])
    finally:
        drop_realtime_priority()
    assert all(f >= d for f, d in zip(flips, deadlines)), "flipped before its deadline"
    iv = sorted(b - a for a, b in zip(flips, flips[1:]))
    median = iv[len(iv) // 2]  # robust to the odd late frame on a loaded machine
    assert abs(median - p.period_ns) < 0.01 * p.period_ns
    late = sorted(f - d for f, d in zip(flips, deadlines))
    assert late[len(late) // 2] < 1_000_000, "the typical frame is within 1 ms of its deadline"


def test_every_frame_is_logged_and_slow_frames_are_flagged_dropped(tmp_path):
    import time as _time

    from motorlab.display import Display
    from motorlab.logging import SessionLog
    from motorlab.scheduler.rig import Rig, TargetView
    from motorlab.scheduler.sensors import SensorHub

    clock = SessionClock()
    log = SessionLog(tmp_path / "f.mcap")
    disp = Display((320, 240), headless=True)
    rig = Rig(clock, disp, FramePacer(clock, 60.0), log, SensorHub(log, clock=clock), TargetView())
    slow = {5, 12, 20}

    for i in range(30):
        def prepare(deadline, i=i):
            if i in slow:
                _time.sleep(0.03)  # overruns the 16.7 ms frame

        rig.frame(prepare, trial_index=None)
    log.close()
    disp.close()
    frames = [m for _, _, m in salvage(tmp_path / "f.mcap").decoded("/render/frames")]
    assert [m["frame"] for m in frames] == list(range(30))
    flagged = {m["frame"] for m in frames if m["dropped"]}
    assert slow <= flagged
    for m in frames:
        if m["interval_ns"] is not None:
            assert m["dropped"] == (m["interval_ns"] > 1.2 * 1e9 / 60)
        if m["frame"] in slow:
            assert m["prepare_ns"] >= 30_000_000


def test_a_diverging_target_aborts_its_trial_with_the_reason(tmp_path, example_plugin):
    """NaN in the state (divergence) is detected and named; the session goes on to the next trial."""
    from dataclasses import dataclass, field
    from pathlib import Path

    from swinging_plate.target import SwingingPlate

    from motorlab.scheduler import SessionConfig, SessionRunner

    class Diverging(SwingingPlate):
        def state(self):
            st = super().state()
            if self._p.get("amplitude_deg") == 77.0 and self._t > 0.1:
                st["omega"] = math.inf
            return st

    @dataclass
    class Spec:
        index: int
        key: str
        seed: int
        target_params: dict
        participant: str = "P01"
        target: str = "swinging_plate"
        condition: str = "c"
        sensors: list = field(default_factory=lambda: [("scripted_hits", {"activator_after_s": 0.02, "hit_times_s": [0.3], "latency_s": 0.02})])
        activator_delay_s: float = 0.0
        timeout_s: float = 1.0
        iti_s: float = 0.0
        end_condition: str = "all_down"

    runner = SessionRunner(SessionConfig("s", "P01", [Spec(0, "a", 1, {"amplitude_deg": 77.0}), Spec(1, "b", 2, {})], Path(tmp_path / "d.mcap"), realtime=False))
    runner._targets["swinging_plate"] = (Diverging, Diverging())
    res = runner.run()
    assert res.trials[0].status == "aborted" and "state.omega is not finite" in res.trials[0].reason
    assert res.trials[1].status == "end" and res.trials[1].outcome["all_down"]


def test_a_sensor_that_cannot_be_configured_is_bad_input_and_leaves_no_log(tmp_path, capsys, example_plugin, data_root):
    proto = tmp_path / "p.yaml"
    proto.write_text((data_root / "swinging_stall.yaml").read_text())
    from motorlab import testing

    # the protocol is valid; the device is what refuses (as a camera that is not plugged in would)
    orig = testing.ScriptedHitSensor.configure

    def refuse(self, settings, context):
        raise OSError("no camera at /dev/video0")

    testing.ScriptedHitSensor.configure = refuse
    try:
        rc = cli_main(["run", str(proto), "--out", str(tmp_path), "--no-realtime"])
    finally:
        testing.ScriptedHitSensor.configure = orig
    err = capsys.readouterr().err
    assert rc == 2 and "could not be configured" in err and "/dev/video0" in err
    assert not list(tmp_path.rglob("*.mcap")), "a session that never started leaves no log to block the next run"
