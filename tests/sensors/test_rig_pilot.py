"""The simulated rig through the real path, checked on a pilot log.

`platform run` on a shortened protocols/pilot.yaml (the real scheduler, the
Death Star target, the simulated rig) writes one log; everything here is
read back from it with mcap's own reader and checked against independent
truth: the rig's ground-truth pulses, the exact projector-to-camera mapping
the synthetic camera renders with, the display's own flip times.
"""

from __future__ import annotations

import base64
import json
from collections import defaultdict

import cv2
import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from motorlab.logging import foxglove as fg
from sensors.latch import LatchConfig
from sensors.simrig.accuracy import rig_accuracy
from sensors.simrig.camera_rig import expected_latency_s
from sensors.simrig.geometry import apply
from sensors.simrig.latency_budget import budget_rows, read_topics
from sensors.simrig.session import build_configs, settings_defaults
from sensors.simrig.virtual_sessions import run_protocol
from tests.conftest import short_pilot_protocol

NS = 1_000_000_000
SENSOR = "simulated_rig"


@pytest.fixture(scope="module")
def pilot(short_pilot_log):
    """(messages by topic as (log_time, message, bytes), schema names by topic, stdout) of one short pilot session."""
    log, stdout = short_pilot_log
    topics: dict[str, list] = defaultdict(list)
    schemas: dict[str, str] = {}
    with open(log, "rb") as fh:
        for sc, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            topics[ch.topic].append((m.log_time, json.loads(m.data), len(m.data)))
            schemas[ch.topic] = sc.name
    return topics, schemas, stdout


def _data(topics, kind):
    return [m["data"] for _, m, _ in topics[f"/sensor/{SENSOR}/{kind}"]]


def _configured(topics):
    """(log time, data) of every rig start: a stalled sensor is restarted, and recalibrates."""
    return [(lt, m["data"]) for lt, m, _ in topics[f"/sensor/{SENSOR}/status"] if m["data"].get("status") == "configured"]


def _hits_with_their_rig(topics):
    starts = _configured(topics)
    for lt, m, _ in topics[f"/sensor/{SENSOR}/hit"]:
        yield m["data"], [d for t, d in starts if t <= lt][-1]


def _motion_starts(topics):
    return {m["trial_index"]: m["t_ns"] for _, m, _ in topics["/trial"] if m["event"] == "motion_start"}


def test_every_departure_follows_the_rule_per_hit(pilot):
    topics, _, _ = pilot
    delay = {m["trial_index"]: m["params"]["target_params"]["shot_to_departure_s"]
             for _, m, _ in topics["/trial"] if m["event"] == "prepare"}
    assert set(delay.values()) == {0.1}  # Table 1; pilot.yaml does not override it
    t0 = _motion_starts(topics)
    frames = sorted((m["t_flip_ns"], m["t_deadline_ns"]) for _, m, _ in topics["/render/frames"])
    flips = np.array([f for f, _ in frames])
    applied = [(lt, m) for lt, m, _ in topics["/hits"] if m["phase"] == "motion" and m.get("departure_s") is not None]
    assert len(applied) >= 5
    final = {}
    for _, m, _ in topics["/target/state"]:
        final[m["trial_index"]] = m["state"]["departures"]
    rig = _configured(topics)[0][1]
    for log_time, h in applied:
        # every hit of the rig arrives the same time after its own time: half an exposure + the measured latency
        assert h["latency_s"] == pytest.approx(rig["exposure_s"] / 2 + rig["latency_s"], abs=2e-9)
        wanted = h["t_trial"] + delay[h["trial_index"]]
        assert h["departure_s"] == pytest.approx(max(wanted, h["first_frame_s"]), abs=1e-9)
        assert h["late_by_s"] == pytest.approx(max(0.0, h["first_frame_s"] - wanted), abs=1e-9)
        if h["first_frame_s"] <= wanted:
            assert h["late_by_s"] == 0.0
        # Independently, from the display's flips: the first frame not yet shown when the hit
        # arrived, or, if the host learnt of it later, the newest frame shown by then.
        arrival = h["t_ns"] + round(h["latency_s"] * NS)
        first_after = frames[int(np.searchsorted(flips, arrival, side="left"))][1]
        newest_shown = frames[int(np.searchsorted(flips, log_time, side="right")) - 1][1]
        expect = (max(first_after, newest_shown) - t0[h["trial_index"]]) / NS
        assert h["first_frame_s"] == pytest.approx(expect, abs=2e-6)
        plate = int(h["target_id"].removeprefix("plate"))
        assert final[h["trial_index"]][plate - 1] == pytest.approx(h["departure_s"], abs=1e-12)  # the target did it


def test_each_hit_is_resolved_once_and_the_rig_saw_every_pulse(pilot):
    topics, _, _ = pilot
    sensor_hits = _data(topics, "hit")
    resolved = [m for _, m, _ in topics["/hits"]]
    assert sorted(m["t_ns"] for m in resolved) == sorted(m["t_ns"] for _, m, _ in topics[f"/sensor/{SENSOR}/hit"])
    assert len({m["t_ns"] for m in resolved}) == len(resolved) == len(sensor_hits)
    truths = [{"t_ns": m["t_ns"], "data": m["data"]} for _, m, _ in topics[f"/sensor/{SENSOR}/truth"]]
    hits = [{"t_ns": m["t_ns"], "data": m["data"]} for _, m, _ in topics[f"/sensor/{SENSOR}/hit"]]
    acc = rig_accuracy(truths, hits)
    # every pulse the camera could see before the session ended, one hit each, at the right place and time
    assert acc.found >= acc.pulses - 1 and acc.false_hits == 0 and acc.found >= 6
    assert acc.position_error_px["mean"] < 1.5
    assert abs(acc.time_error_s["mean"]) < 0.01 and acc.time_error_s["max_abs"] < 1 / 30


LATCH_AT_ONSET = getattr(LatchConfig(), "emit", "pulse_end") == "onset"


@pytest.mark.xfail(not LATCH_AT_ONSET, strict=True, reason="this latch reports a hit when its pulse ends (one frame "
                   "after), not at its rising edge (issue 10: the detection side's change)")
def test_hits_arrive_with_their_onset_frame(pilot):
    topics, _, _ = pilot
    for d, (_, m, _) in zip(_data(topics, "hit"), topics[f"/sensor/{SENSOR}/hit"]):
        assert m["t_arrival_ns"] == d["onset_arrival_ns"]


def test_run_summary_prints_the_measured_hit_latency(pilot):
    topics, _, stdout = pilot
    assert "hit time - true pulse: median" in stdout and "arrival - true pulse: median" in stdout
    assert "departures late_by_s: median" in stdout
    truths = {m["data"]["t_true_ns"]: m["data"] for _, m, _ in topics[f"/sensor/{SENSOR}/truth"]}
    t_true = np.array(sorted(truths))
    lag = []
    for _, m, _ in topics["/hits"]:
        k = int(np.argmin(np.abs(t_true - m["t_ns"])))
        lag.append((m["t_ns"] + m["latency_s"] * NS - t_true[k]) / NS)
    line = next(ln for ln in stdout.splitlines() if "arrival - true pulse: median" in ln)
    printed = float(line.split("median")[1].split("ms")[0]) / 1e3
    assert printed == pytest.approx(float(np.median(lag)), abs=1e-3)


def test_the_rig_maps_hits_with_a_calibration_fitted_from_its_own_camera_frames(pilot):
    topics, _, _ = pilot
    # The truth the synthetic camera renders with (independent of the fit).
    _, _, view, _ = build_configs(settings_defaults(), (1280, 720))
    pw, ph = view.projector_size
    grid = np.stack(np.meshgrid(np.linspace(2, pw - 2, 17), np.linspace(2, ph - 2, 17)), -1).reshape(-1, 2)
    starts = _configured(topics)
    assert starts
    for _, cfg in starts:
        cal = cfg["calibration"]
        assert cal["frames"] >= 3 and "synthetic camera frames" in cal["source"] and cal["n_corners"] >= 20
        assert np.allclose(cfg["projector_to_camera_exact"], view.projector_to_camera())
        H_fit = np.array(cal["homography"])
        back = cv2.perspectiveTransform(apply(view.projector_to_camera(), grid).reshape(-1, 1, 2), H_fit).reshape(-1, 2)
        err = np.hypot(*(back - grid).T)
        # within the accuracy the calibration itself reports (its residuals on the board's corners)
        assert err.mean() <= cal["residual_px"]["mean"] and np.percentile(err, 95) <= cal["residual_px"]["p95"]
        assert err.max() > 1e-3  # a fit, not the exact mapping
    # ... and the sensor really used it: camera px of each hit through the fitted mapping give its position.
    for d, cfg in _hits_with_their_rig(topics):
        H_fit = np.array(cfg["calibration"]["homography"])
        fitted = cv2.perspectiveTransform(np.array([[[d["x_cam"], d["y_cam"]]]]), H_fit)[0, 0]
        assert np.hypot(*(fitted - (d["x"], d["y"]))) < 1e-6


def test_latency_is_the_selftest_measurement_not_the_analytic_constant(pilot):
    topics, _, _ = pilot
    _, cam, _, lag = build_configs(settings_defaults(), (1280, 720))
    analytic = expected_latency_s(cam, lag)
    for _, cfg in _configured(topics):
        lat = cfg["latency"]
        assert "selftest flash round trip" in lat["source"] and lat["n"] >= 20
        assert lat["latency_s"] != analytic and abs(lat["latency_s"] - analytic) < 0.006  # measured, and right
        assert cfg["latency_s"] == lat["latency_s"]
    for d, cfg in _hits_with_their_rig(topics):
        assert d["latency_s"] == cfg["latency"]["latency_s"]


def test_audit_frames_decode_and_line_up_with_their_hits(pilot):
    topics, schemas, _ = pilot
    images = {m["timestamp"]["sec"] * NS + m["timestamp"]["nsec"]: m for _, m, _ in topics[f"/sensor/{SENSOR}/camera_image"]}
    notes = {m["texts"][0]["timestamp"]["sec"] * NS + m["texts"][0]["timestamp"]["nsec"]: m
             for _, m, _ in topics[f"/sensor/{SENSOR}/camera_annotations"]}
    assert schemas[f"/sensor/{SENSOR}/camera_image"] == "foxglove.CompressedImage"
    vi = jsonschema.Draft7Validator(fg.schema("foxglove.CompressedImage"))
    va = jsonschema.Draft7Validator(fg.schema("foxglove.ImageAnnotations"))
    hits = {m["t_ns"]: m["data"] for _, m, _ in topics[f"/sensor/{SENSOR}/hit"]}
    audits = [m["data"] for _, m, _ in topics[f"/sensor/{SENSOR}/audit"]]
    assert len(audits) >= len(hits) - 1 >= 5  # the session's very last hit may end before its window does
    for a in audits:
        hit = hits[a["hit"]["t_ns"]]
        assert (a["hit"]["onset_frame"], a["hit"]["x_cam"], a["hit"]["y_cam"]) == (hit["onset_frame"], hit["x_cam"], hit["y_cam"])
        # the two frames delivered before the hit's first frame, that frame, and the two after (a dropped
        # frame is skipped: the audit lists every delivered frame of the window)
        delivered = [f["frame_index"] for f in a["frames"]]
        onset = hit["onset_frame"]
        expect = [k for k in delivered if k < onset][-2:] + [onset] + [k for k in delivered if k > onset][:2]
        assert [i["frame_index"] for i in a["images"]] == expect and len(expect) == 5
        for ref in a["images"]:
            msg = images[ref["timestamp_ns"]]
            vi.validate(msg)
            va.validate(notes[ref["timestamp_ns"]])
            img = cv2.imdecode(np.frombuffer(base64.b64decode(msg["data"]), np.uint8), cv2.IMREAD_GRAYSCALE)
            x0, y0, w, h = ref["crop"]
            assert img.shape == (h, w)
            if ref["frame_index"] == hit["onset_frame"]:  # the spot is where the hit says, in the crop
                yy, xx = np.unravel_index(np.argmax(cv2.GaussianBlur(img, (3, 3), 0)), img.shape)
                assert np.hypot(xx + x0 - hit["x_cam"], yy + y0 - hit["y_cam"]) < 2.0
        listed = [c for f in a["frames"] for c in f["candidates"] if c["accepted"]]
        # the spot the hit was made from (its position refined over the pulse's frames) is listed
        assert any(np.hypot(c["x"] - hit["x_cam"], c["y"] - hit["y_cam"]) < 1.0 for c in listed)
        assert all(abs(f["t_ns"] - a["frames"][0]["t_ns"]) <= 2 * a["window_s"] * NS + 1 for f in a["frames"])


def test_audit_stays_within_its_budget(pilot):
    topics, _, _ = pilot
    audit_topics = [f"/sensor/{SENSOR}/{k}" for k in ("camera_image", "camera_annotations", "audit", "rejected")]
    total = sum(n for t in audit_topics for _, _, n in topics.get(t, []))
    n_hits = len(topics[f"/sensor/{SENSOR}/hit"])
    times = [lt for msgs in topics.values() for lt, _, _ in msgs]
    minutes = (max(times) - min(times)) / NS / 60
    assert total / n_hits <= 100_000
    assert total / minutes <= 5_000_000


# -- the same pilot on a virtual clock: the rig's own latency, without the machine's load ----------


@pytest.fixture(scope="module")
def virtual_pilot(tmp_path_factory):
    """Topics of the shortened pilot, every main-block condition once, run by the real scheduler on
    a virtual clock (sensors.simrig.virtual_sessions.run_protocol): the host polls at every frame."""
    protocol = short_pilot_protocol(iti_s=0.7, conditions=None)
    out = run_protocol(protocol, tmp_path_factory.mktemp("virtual_pilot"), "shortened pilot")
    assert out.status == "completed", out
    return read_topics(out.log)


def test_with_the_papers_latency_every_departure_is_at_most_one_display_frame_late(virtual_pilot):
    """Issue 10's goal: median late_by_s at most one display frame. A plate leaves at
    max(hit + 0.1 s, the first frame not yet shown when the hit arrived); the rig's hits arrive
    display lag + half a camera period + camera delay (the paper's ~0.1 s) after their own time."""
    topics = virtual_pilot
    rig = next(m["data"] for _, m in topics[f"/sensor/{SENSOR}/status"] if m["data"].get("status") == "configured")
    chain = rig["exposure_s"] / 2 + rig["latency_s"]  # arrival - hit time, the same for every hit
    assert chain == pytest.approx(0.1, abs=0.003)  # Brown (2016) Section 4: "roughly 0.1 s"
    t0 = {m["trial_index"]: m["t_ns"] for _, m in topics["/trial"] if m["event"] == "motion_start"}
    frames = sorted((m["t_flip_ns"], m["t_deadline_ns"]) for _, m in topics["/render/frames"])
    flips = np.array([f for f, _ in frames])
    period = float(np.median(np.diff(flips))) / NS
    arrivals = {m["t_ns"]: m["t_arrival_ns"] for _, m in topics[f"/sensor/{SENSOR}/hit"]}
    late = []
    for _, h in topics["/hits"]:
        if h["phase"] != "motion" or h.get("departure_s") is None:
            continue
        arrival = arrivals[h["t_ns"]]
        assert (arrival - h["t_ns"]) / NS == pytest.approx(chain, abs=2e-9)
        # on a virtual clock the host has every hit at the first flip after it arrived
        first = (frames[int(np.searchsorted(flips, arrival, side="left"))][1] - t0[h["trial_index"]]) / NS
        wanted = h["t_trial"] + 0.1
        assert h["first_frame_s"] == pytest.approx(first, abs=1e-9)
        assert h["departure_s"] == pytest.approx(max(wanted, first), abs=1e-9)
        assert h["late_by_s"] == pytest.approx(max(0.0, first - wanted), abs=1e-9)
        assert h["late_by_s"] <= max(0.0, chain - 0.1) + period + 1e-9
        late.append(h["late_by_s"])
    assert len(late) >= 10
    assert np.median(late) <= period
    # the budget (benchmarks/bench_rig_latency.py) adds up to what the target did
    for r in budget_rows(topics):
        assert r["late_by_s"] == pytest.approx(max(0.0, r["arrival_minus_hit_s"] - r["delay_s"] + r["frame_wait_s"]), abs=2e-9)
