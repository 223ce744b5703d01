"""Synthetic camera + the real detection pipeline against the pulses' ground truth."""

import math
import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from sensors.simrig.camera_model import CameraConfig, SyntheticCamera
from sensors.simrig.camera_rig import CameraRig, expected_latency_s
from sensors.simrig.geometry import ViewGeometry, apply
from sensors.simrig.session import build_configs, settings_defaults
from sensors.simrig.shooter import Pulse

NS = 1_000_000_000


def pulse_train(n, seed, t0=1.0, spacing=0.31, recoil=0.0, size=(1280, 720)):
    rng = np.random.default_rng(seed)
    pw, ph = size
    return [Pulse(i, t0 + spacing * i + float(rng.uniform(0, 0.1)), 0.025, float(rng.uniform(40, pw - 40)),
                  float(rng.uniform(40, ph - 40)), 0.0, -recoil, "x", 0, 0, 0, 0) for i in range(n)]


def run_pulses(pulses, camera=CameraConfig(), view=ViewGeometry(), display_lag=0.0, seed=0):
    latency = expected_latency_s(camera, display_lag)
    rig = CameraRig(camera, view, seed, t0_s=0.0, latency_s=latency)
    rig.add_pulses(pulses)
    frames = rig.process_until(pulses[-1].t_on_s + 1.0)
    hits = [h for f in frames for h in f.hits] + rig.flush()
    return rig, frames, hits


def match(pulses, hits, max_px=6.0, max_s=0.1):
    """Pair every pulse with the hit nearest in time that is close in space."""
    pairs, used = [], set()
    for p in pulses:
        best = None
        for j, h in enumerate(hits):
            if j in used:
                continue
            dt = h.t_onset_ns / NS - p.t_on_s
            d = math.hypot(h.x - p.x, h.y - p.y)
            if abs(dt) <= max_s and d <= max_px and (best is None or abs(dt) < best[1]):
                best = (j, abs(dt), dt, d)
        if best is not None:
            used.add(best[0])
            pairs.append((p, hits[best[0]], best[2], best[3]))
    return pairs, len(hits) - len(used)


def test_default_rig_finds_99_percent_of_pulses_at_the_right_place_and_time():
    # the plugin's default settings: 30 fps, 20 ms exposure, 1 % dropped frames, jitter,
    # flicker, drift, noise, blooming, keystone
    _, cam, view, _ = build_configs(settings_defaults(), (1280, 720))
    assert cam.drop_rate > 0
    pulses = pulse_train(300, seed=1, spacing=0.2)
    rig, frames, hits = run_pulses(pulses, camera=cam, view=view)
    pairs, false_hits = match(pulses, hits)
    # hits at onset use the first frame only (no smoothing of later frames): 296/300
    # within 6 projector px here, against 300/300 when hits waited for the pulse's end
    assert len(pairs) >= 0.985 * len(pulses)
    # the one unmatched hit is a pulse reported from its first frame 10 projector px
    # (2.5 camera px) from the truth, 15 ms off: beyond match()'s 6 px, not a spurious hit
    assert false_hits <= 1
    d = np.array([p[3] for p in pairs])
    dt = np.array([p[2] for p in pairs])
    # position: projector px (4 projector px per camera px at 320x240)
    assert np.mean(d) < 1.5 and np.percentile(d, 95) < 3.0
    # compensated onset within one frame, and unbiased on average
    assert np.max(np.abs(dt)) <= cam.period_s
    assert abs(np.mean(dt)) < 0.004
    saturated = [h for _, h, _, _ in pairs if h.peak >= 254.5]
    assert len(saturated) > 0.3 * len(pairs)  # blooming/saturation really was exercised


def test_upside_down_camera_with_strong_perspective_maps_back():
    view = ViewGeometry(upside_down=True, keystone=0.15)
    corners = apply(view.projector_to_camera(), [[0, 0], [1280, 720]])
    assert corners[0][0] > corners[1][0] and corners[0][1] > corners[1][1]  # really upside down
    pulses = pulse_train(40, seed=2)
    _, _, hits = run_pulses(pulses, view=view)
    pairs, false_hits = match(pulses, hits, max_px=4.0)
    assert len(pairs) >= 39 and false_hits == 0
    assert np.mean([p[3] for p in pairs]) < 1.5


def test_no_extra_hits_from_blooming_halo_at_640x480():
    # The faint halo of a saturated spot must not become a hit of its own (an
    # earlier detector made one from halo islands at this resolution).
    pulses = pulse_train(40, seed=2, spacing=0.2)
    _, _, hits = run_pulses(pulses, view=ViewGeometry(camera_size=(640, 480)))
    pairs, false_hits = match(pulses, hits, max_px=4.0)
    assert len(pairs) >= 39 and false_hits == 0


def test_recoil_smear_gives_one_hit_nearer_its_start():
    # 60 projector px ~ 13 camera px of muzzle rise during the 25 ms pulse
    pulses = pulse_train(30, seed=3, recoil=60.0)
    _, frames, hits = run_pulses(pulses)
    pairs, false_hits = match(pulses, hits, max_px=30.0)
    # 28/30 with hits at onset (the first frame only), 29/30 when they waited for the pulse's end
    assert len(pairs) >= 28
    # A smear the detector rejects in its first frame is reported from the next one, farther up
    # the streak (see the long-streak test below). Most pulses must still be one hit near their start.
    assert false_hits <= 2
    to_start = np.array([p[3] for p in pairs])
    to_end = np.array([math.hypot(h.x - p.x, h.y - (p.y - 60.0)) for p, h, _, _ in pairs])
    assert np.mean(to_start < to_end) > 0.9


def _first_sight(p, frames, recoil):
    """How far (projector px) an accelerating recoil beam had moved when the first
    delivered exposure overlapping its pulse opened, and how long (s) they overlap."""
    t1 = p.t_on_s + p.duration_s
    for f in frames:
        a, b = f.timing.t_start_s, f.timing.t_end_s
        if b > p.t_on_s and a < t1:
            u = max(0.0, (a - p.t_on_s) / p.duration_s)
            return recoil * u * u, min(b, t1) - max(a, p.t_on_s)
    return math.inf, 0.0


def test_long_recoil_streak_gives_one_hit_at_its_start_where_a_camera_can_see_it():
    """160 projector px of accelerating muzzle rise in a 25 ms pulse, 30 fps, 20 ms
    exposure, seeds 3-12 (300 pulses). A pulse that began while the shutter was
    closed had moved ~40 px by the first exposure that saw it, and one that began
    under 1 ms before an exposure closed left a sliver no detector sees: no camera
    reports their start (measured: 14 of 300, 11 and 3). Every other pulse is a hit
    within 40 px of its start, and every pulse is one hit, never two. (Until the
    latch followed a smear across the closed shutter and the ring allowed for the
    dim fast end, 20 more were reported from their second frame.)"""
    recoil = 160.0
    visible = pulses_seen = n_pulses = 0
    dist = []
    for seed in range(3, 13):
        pulses = pulse_train(30, seed=seed, recoil=recoil)
        _, frames, hits = run_pulses(pulses)
        assert any(any(s.is_streak for s in f.detections) for f in frames)
        assert len(hits) == len(pulses), seed  # one hit a pulse ...
        in_time, extra = match(pulses, hits, max_px=math.inf, max_s=0.05)
        assert len(in_time) == len(pulses) and extra == 0, seed  # ... each within 50 ms of its own
        sight = [_first_sight(p, frames, recoil) for p in pulses]
        seen = [p for p, (moved, overlap) in zip(pulses, sight) if moved <= 30.0 and overlap >= 0.001]
        pairs, _ = match(seen, hits, max_px=40.0)
        assert len(pairs) == len(seen), (seed, len(pairs), len(seen))
        visible += len(seen)
        n_pulses += len(pulses)
        pulses_seen += len(match(pulses, hits, max_px=40.0)[0])
        dist += [p[3] for p in pairs]
    assert visible >= 0.85 * n_pulses  # (the case is not empty)
    assert pulses_seen >= 0.95 * n_pulses
    assert np.median(dist) < 8.0


def test_dropped_frames_and_jitter_are_as_configured():
    cam = CameraConfig(drop_rate=0.2, jitter_s=0.004, delay_s=0.05)
    rig = CameraRig(cam, ViewGeometry(camera_size=(320, 240)), 4, t0_s=0.0, latency_s=0.0)
    frames = rig.process_until(60.0)
    assert rig.stats.dropped / rig.stats.exposed == pytest.approx(0.2, abs=0.03)
    idx = np.array([f.frame.index for f in frames])
    assert np.all(np.diff(idx) >= 1) and np.any(np.diff(idx) > 1)  # gaps in the counter show drops
    lag = np.array([f.timing.t_arrival_s - f.timing.t_end_s for f in frames])
    assert np.mean(lag) == pytest.approx(0.05, abs=0.001)
    assert np.std(lag) == pytest.approx(0.004, rel=0.15)


def test_flicker_beats_with_the_exposure_and_partial_overlap_dims_the_spot():
    cam = CameraConfig(flicker_fraction=0.2, drift_fraction=0.0, read_noise_dn=0.0, shot_noise_gain=0.0, exposure_s=0.004)
    c = SyntheticCamera(cam, ViewGeometry(camera_size=(160, 120)), np.random.default_rng(0))
    short = [c.ambient_factor(t, t + 0.004) for t in np.arange(0, 1, 1 / 30)]
    long_ = [c.ambient_factor(t, t + 0.01) for t in np.arange(0, 1, 1 / 30)]  # a whole flicker period at 100 Hz
    assert np.ptp(short) > 0.1 and np.ptp(long_) < 1e-9
    full = Pulse(0, 0.0, 0.01, 640, 360, 0, 0, "x", 0, 0, 0, 0)
    quarter = Pulse(0, 0.0075, 0.01, 640, 360, 0, 0, "x", 0, 0, 0, 0)
    cam2 = CameraConfig(read_noise_dn=0.0, shot_noise_gain=0.0, exposure_s=0.01, spot_peak_dn=200.0,
                        ambient_dn=0.0, flicker_fraction=0.0, drift_fraction=0.0)
    c2 = SyntheticCamera(cam2, ViewGeometry(camera_size=(160, 120)), np.random.default_rng(0))
    a = c2.render(0.0, 0.01, [full]).astype(float).sum()
    b = c2.render(0.0, 0.01, [quarter]).astype(float).sum()
    assert b / a == pytest.approx(0.25, rel=0.05)  # integrated brightness ~ overlap
