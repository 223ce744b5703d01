"""Spot detection against synthetic frames with known ground truth."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from sensors.detection import DetectorConfig, SpotDetector
from sensors.frames import Frame
from sensors.pipeline import LaserPipeline
from sensors.synthetic_views import SpotScene

FPS = 30.0
NOISE = 2.0


def frame(img, i):
    return Frame(img, i, None, int(round(i * 1e9 / FPS)), 1 / FPS)


def warm(det, scene, n=14):
    for i in range(n):
        det.process(frame(scene.frame(i), i))
    return n


def test_pulses_at_6_sigma_found_995_percent():
    """1000 single-frame pulses whose peak is 6 x the per-pixel noise sd."""
    rng = np.random.default_rng(3)
    scene = SpotScene(noise_sd=NOISE, seed=5)
    pipe = LaserPipeline()
    truth, hits = {}, []
    i = 0
    for i in range(14):
        pipe.process(frame(scene.frame(i), i))
    for k in range(125):
        i += 1
        # 8 pulses a frame, one per cell of a 4 x 2 grid, anywhere (sub-pixel) inside its cell
        pulses = [(rng.uniform(20 + c % 4 * 150, 140 + c % 4 * 150), rng.uniform(20 + c // 4 * 230, 220 + c // 4 * 230), 6 * NOISE, 1.3)
                  for c in range(8)]
        truth[i] = pulses
        hits += pipe.process(frame(scene.frame(i, pulses), i))
        i += 1  # one dark frame: each pulse is its own hit
        hits += pipe.process(frame(scene.frame(i), i))
    hits += pipe.flush()
    matched = 0
    for h in hits:
        pulses = truth.get(h.onset_index, [])
        assert pulses, f"false hit at frame {h.onset_index} ({h.x:.1f}, {h.y:.1f})"
        if min(np.hypot(h.x - x, h.y - y) for x, y, _, _ in pulses) < 2.0:
            matched += 1
    assert matched >= 0.995 * 1000, matched


def test_no_false_hits_with_ambient_drift_blob_and_flicker():
    """900 shot-free frames (30 s at 30 fps; the blob crosses the view ~11 times): the full 10 minutes is in benchmarks/bench_detection.py."""
    scene = SpotScene(noise_sd=NOISE, seed=7, flicker_amplitude=0.05, flicker_hz=7.0, ambient_drift=0.3,
                      drift_period_s=20.0, blob_speed_px_s=400.0, blob_delta=35.0)
    pipe = LaserPipeline()
    hits = []
    for i in range(900):
        hits += pipe.process(frame(scene.frame(i), i))
    hits += pipe.flush()
    assert hits == [], [(h.onset_index, round(h.x), round(h.y), round(h.sigma_score, 1)) for h in hits[:5]]
    # and the blob did not blind the detector: frames were analysed, not suppressed
    assert pipe.detector.frames_suppressed < 10


def test_dark_blob_and_pulse_next_to_it():
    """A darker person-sized blob must not lower thresholds elsewhere; a pulse beside it is still found."""
    scene = SpotScene(noise_sd=NOISE, seed=8, blob_speed_px_s=90.0, blob_delta=-25.0)
    pipe = LaserPipeline()
    hits = []
    for i in range(240):
        spots = [(600.0, 80.0, 40.0, 1.3)] if i == 200 else []
        hits += pipe.process(frame(scene.frame(i, spots), i))
    hits += pipe.flush()
    assert len(hits) == 1 and hits[0].onset_index == 200
    assert np.hypot(hits[0].x - 600, hits[0].y - 80) < 0.5


@pytest.mark.parametrize("amplitude", [6 * NOISE, 40.0, 120.0, 400.0, 2000.0])  # from 6 sigma; the last two saturate and bloom
def test_centre_error_below_quarter_pixel(amplitude):
    rng = np.random.default_rng(int(amplitude))
    scene = SpotScene(noise_sd=NOISE, seed=2)
    det = SpotDetector()
    i = warm(det, scene)
    errs, sds, saturated, n_truth = [], [], 0, 0
    for i in range(i, i + 40):
        truth = [(rng.uniform(30 + c * 150, 130 + c * 150), rng.uniform(30, 450), amplitude, rng.uniform(1.0, 1.8)) for c in range(4)]
        spots = det.process(frame(scene.frame(i, truth), i))
        n_truth += 4
        assert len(spots) == 4 or (amplitude < 20 and len(spots) >= 2)  # a narrow 6-sigma spot can be missed
        for s in spots:
            errs.append(min(np.hypot(s.x - x, s.y - y) for x, y, _, _ in truth))
            sds.append(s.position_sd_px)
            saturated += s.saturated
    assert np.mean(errs) <= 0.25
    assert len(errs) >= 0.95 * n_truth
    if amplitude >= 400:
        assert saturated == len(errs)  # the test really covers saturated spots
    # the reported uncertainty is honest: mean radial error ~ 1.25 x per-axis sd, within a factor 3
    assert 1 / 3 < np.mean(errs) / (1.25 * np.mean(sds)) < 3


def test_illumination_jump_suppresses_briefly_and_says_why():
    scene = SpotScene(noise_sd=NOISE, seed=9)
    det = SpotDetector(DetectorConfig(guard_frames=3))
    i = warm(det, scene)
    base = scene.base.copy()
    scene.base = base * 1.6  # the room lights come on
    statuses = []
    for j in range(i, i + 12):
        d = det.process(frame(scene.frame(j), j))
        statuses.append(d.status)
        assert len(d) == 0
        if j == i:
            assert d.status == "suppressed" and "jump" in d.reason
    assert statuses[-1] == "ok"
    # afterwards a pulse is found again
    d = det.process(frame(scene.frame(i + 12, [(320.0, 240.0, 30.0, 1.3)]), i + 12))
    assert d.status == "ok" and len(d) == 1


def test_a_lamp_lighting_a_third_of_the_view_neither_blinds_nor_fools_the_detector():
    """The local level is removed before thresholding: the lit region's interior is
    flat, its edge is not spot-shaped; a pulse inside the lit part is still found."""
    scene = SpotScene(noise_sd=NOISE, seed=10)
    det = SpotDetector()
    i = warm(det, scene)
    from sensors.synthetic_views import add_gaussian_spot, finish

    def lit(j, spots=()):
        img = scene.background(j)
        img[:, :230] += 40.0  # a lamp lights a third of the view (the median brightness stays put)
        for s in spots:
            add_gaussian_spot(img, *s)
        return det.process(frame(finish(img, NOISE), j))

    first = lit(i)
    assert first.status == "ok" and len(first) == 0
    assert any(c.reason in ("too_large", "beside_large", "ring") for c in first.rejected)  # the lit edge was looked at
    for j in range(i + 1, i + 6):  # a spot on content that changed is trusted once it has held still for 4 frames
        assert len(lit(j)) == 0
    d = lit(i + 6, [(120.3, 200.6, 40.0, 1.3)])
    assert d.status == "ok"
    assert [(round(s.x), round(s.y)) for s in d] == [(120, 201)]


def test_too_many_bright_pixels_trips_the_guard():
    scene = SpotScene(noise_sd=NOISE, seed=10)
    det = SpotDetector()
    i = warm(det, scene)
    from sensors.synthetic_views import finish

    det.config.max_bright_fraction = 0.01
    img = scene.background(i)
    img[::12, ::12] += 60.0  # a projected dot pattern: 0.7 % of the pixels, ~6 % once filtered; the median stays put
    d = det.process(frame(finish(img, NOISE), i))
    assert d.status == "suppressed" and "bright pixels" in d.reason and len(d) == 0


def test_projection_mask_excludes_outside():
    scene = SpotScene(noise_sd=NOISE, seed=11)
    mask = np.zeros((480, 640), np.uint8)
    mask[100:400, 100:540] = 255
    det = SpotDetector(mask=mask)
    i = warm(det, scene)
    d = det.process(frame(scene.frame(i, [(50.0, 50.0, 60.0, 1.3), (300.0, 200.0, 60.0, 1.3)]), i))
    assert [(round(s.x), round(s.y)) for s in d] == [(300, 200)]


def test_held_laser_is_not_learned_into_the_background():
    scene = SpotScene(noise_sd=NOISE, seed=12)
    det = SpotDetector()
    i = warm(det, scene)
    for j in range(i, i + 150):  # 5 s held on (the background would absorb it in ~3 s if learned)
        d = det.process(frame(scene.frame(j, [(200.0, 150.0, 25.0, 1.3)]), j))
    assert len(d) == 1 and abs(d[0].x - 200) < 0.5


def test_detector_rejects_wrong_frames():
    det = SpotDetector()
    with pytest.raises(ValueError, match="uint8"):
        det.process(Frame(np.zeros((4, 4), np.float32), 0))


def test_config_names_unknown_fields():
    from motorlab.errors import BadInput

    with pytest.raises(BadInput, match="k_sigmaa.*valid fields"):
        DetectorConfig.from_dict({"k_sigmaa": 3})


def test_prime_learns_background_robustly_so_opening_shots_count():
    scene = SpotScene(noise_sd=NOISE, seed=14)
    shot = [(330.0, 250.0, 60.0, 1.3)]
    opening = [scene.frame(i, shot if i == 2 else []) for i in range(15)]
    det = SpotDetector()
    det.prime(opening)
    d = det.process(frame(opening[2], 2))  # the shot inside the priming frames is still found
    assert d.status == "ok" and len(d) == 1 and np.hypot(d[0].x - 330, d[0].y - 250) < 0.3
    assert det.process(frame(opening[3], 3)) == []
