"""The audit trail on frames with known content: hits' windows, rejected candidates, the image budget."""

from __future__ import annotations

import base64
import json
from dataclasses import dataclass

import cv2
import numpy as np
import pytest

from sensors.audit import AuditConfig, AuditTrail
from sensors.detection import Detections
from sensors.frames import Frame, exposure_midpoint_ns
from sensors.latch import Hit

FPS = 30.0
NS = 1_000_000_000


@dataclass
class Rejected:  # the shape of a detector's rejected candidate: x, y (camera px), reason
    x: float
    y: float
    reason: str
    sigma_score: float = 0.0


def frame(k: int, spot=None) -> Frame:
    rng = np.random.default_rng(k)
    img = np.clip(30 + rng.normal(0, 2, (240, 320)), 0, 255).astype(np.uint8)
    if spot is not None:
        cv2.circle(img, (int(spot[0]), int(spot[1])), 2, 250, -1)
    return Frame(img, k, t_device_ns=None, t_arrival_ns=int((k + 3) * NS / FPS), exposure_s=0.02)


def test_a_hit_gets_its_frames_candidates_and_reasons_and_rejections_in_trials_are_reported():
    events = []
    trail = AuditTrail(events.append, AuditConfig(reject_bytes_per_s=1e9))
    spot = (200.0, 120.0)
    onset = 20
    for k in range(60):
        lit = onset <= k < onset + 2
        f = frame(k, spot if lit else None)
        d = Detections([])
        if lit:
            from sensors.detection import Spot

            d = Detections([Spot(x=spot[0], y=spot[1], peak=250.0, area=13, sigma_score=40.0, bbox=(198, 118, 5, 5), flux=1e3)])
        if k in (onset + 1, 45):  # near the hit, and far from it while the trial runs
            d.rejected = [Rejected(60.0, 50.0, "speck", 9.0)]
        hits = []
        if k == onset:
            hits = [Hit(onset_index=onset, t_onset_ns=exposure_midpoint_ns(f) - 100_000_000, x=900.0, y=400.0,
                        n_frames=1, uncertainty_px=0.1, t_arrival_ns=f.t_arrival_ns, latency_s=0.1,
                        x_cam=spot[0], y_cam=spot[1])]
        trail.observe(f, d, hits, in_trial=True)
    audits = [e for e in events if e.kind == "audit"]
    assert len(audits) == 1
    a = audits[0].data
    assert [i["frame_index"] for i in a["images"]] == list(range(onset - 2, onset + 3))
    stamps = [i["timestamp_ns"] for i in a["images"]]
    images = [e for e in events if e.kind == "camera_image" and e.t_ns in stamps]
    assert len(images) == 5
    onset_img = next(e for e in images if e.t_ns == a["images"][2]["timestamp_ns"])
    img = cv2.imdecode(np.frombuffer(base64.b64decode(onset_img.data["data"]), np.uint8), cv2.IMREAD_GRAYSCALE)
    x0, y0, _, _ = a["images"][2]["crop"]
    yy, xx = np.unravel_index(np.argmax(img), img.shape)
    assert abs(xx + x0 - spot[0]) <= 2 and abs(yy + y0 - spot[1]) <= 2
    # every frame within 0.5 s of the hit, with the rejected candidate and its reason
    window = [f["frame_index"] for f in a["frames"]]
    assert window == list(range(onset - 15, onset + 16))
    near = [c for f in a["frames"] for c in f["candidates"] if not c["accepted"]]
    assert near == [{"x": 60.0, "y": 50.0, "accepted": False, "reason": "speck", "sigma_score": 9.0}]
    # the rejection far from the hit, while the trial runs, is reported on its own (with an image)
    rej = [e for e in events if e.kind == "rejected"]
    assert [e.data["frame_index"] for e in rej] == [45]
    assert rej[0].data["candidates"][0]["reason"] == "speck" and rej[0].data["image"] is not None


def test_rejections_outside_trials_are_not_reported_and_images_respect_the_budget():
    events = []
    trail = AuditTrail(events.append, AuditConfig(reject_bytes_per_s=3000.0))
    for k in range(90):
        d = Detections([])
        d.rejected = [Rejected(100.0, 100.0, "ring")]
        trail.observe(frame(k), d, [], in_trial=k >= 30)
    rej = [e for e in events if e.kind == "rejected"]
    assert [e.data["frame_index"] for e in rej] == list(range(30, 90))  # every one while the trial runs
    with_image = sum(e.data["image"] is not None for e in rej)
    sizes = [len(e.data["data"]) for e in events if e.kind == "camera_image"]
    assert 0 < with_image < len(rej)
    # one second's worth to start, 2 s of refill, and the last image may overshoot
    assert sum(sizes) <= 3000.0 * (1 + 2.0) + max(sizes)


def test_a_crowded_frame_lists_the_nearest_candidates_and_counts_the_rest_within_the_hit_budget():
    events = []
    trail = AuditTrail(events.append)
    rng = np.random.default_rng(5)
    crowd = [Rejected(float(x), float(y), "local_change" if k % 2 else "too_large")
             for k, (x, y) in enumerate(rng.uniform(0, 240, (60, 2)))]  # a person walking through the view
    for k in range(40):
        f = frame(k)
        d = Detections([])
        d.rejected = crowd
        hits = [Hit(onset_index=5, t_onset_ns=exposure_midpoint_ns(f), x=1.0, y=1.0, n_frames=1, uncertainty_px=0.1,
                    t_arrival_ns=f.t_arrival_ns, x_cam=100.0, y_cam=100.0)] if k == 5 else []
        trail.observe(f, d, hits, in_trial=True)
    (a,) = [e.data for e in events if e.kind == "audit"]
    for fr in a["frames"]:
        listed = [c for c in fr["candidates"] if not c["accepted"]]
        assert len(listed) == 10 and sum(fr["more_by_reason"].values()) == 50
        d_listed = max(np.hypot(c["x"] - 100, c["y"] - 100) for c in listed)
        d_all = sorted(np.hypot(c.x - 100, c.y - 100) for c in crowd)
        assert d_listed == pytest.approx(d_all[9])  # the 10 nearest the hit
    hit_bytes = sum(len(json.dumps(e.data)) for e in events if e.kind in ("audit", "camera_image", "camera_annotations")
                    and (e.kind == "audit" or e.t_ns in {i["timestamp_ns"] for i in a["images"]}))
    assert hit_bytes <= 100_000
