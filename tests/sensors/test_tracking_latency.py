"""Kalman tracking (filterpy) and latency estimation against synthetic truth."""

import numpy as np
import pytest

from sensors.latency import estimate_latency_from_hits
from sensors.tracking import AimTracker, refine_pulse, smooth_trace


def aim_trace(n=240, fps=120.0, seed=0, noise=0.5, drop=0.1):
    """A smooth aim movement (minimum-jerk swing) sampled by a camera with dropped frames."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    tau = np.clip(t / t[-1], 0, 1)
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    truth = np.stack([100 + 400 * s, 300 - 150 * s], axis=1)
    z = truth + rng.normal(0, noise, truth.shape)
    dropped = rng.random(n) < drop
    dropped[0] = False
    z[dropped] = np.nan
    return t, truth, z, dropped


def test_rts_smoothing_beats_raw_measurements_and_fills_dropped_frames():
    t, truth, z, dropped = aim_trace()
    xs, sd = smooth_trace(t, z, meas_sd=0.5, accel_psd=2e4)
    seen = ~dropped
    raw_rms = np.sqrt(np.mean((z[seen] - truth[seen]) ** 2))
    smooth_rms = np.sqrt(np.mean((xs[:, :2] - truth) ** 2))
    assert smooth_rms < 0.6 * raw_rms
    # dropped frames are predicted, not missing, and close to the truth
    assert np.all(np.isfinite(xs[dropped, :2]))
    assert np.sqrt(np.mean((xs[dropped, :2] - truth[dropped]) ** 2)) < raw_rms
    # the reported uncertainty is of the right size (within a factor 2 of the error)
    assert 0.5 < smooth_rms / np.sqrt(np.mean(sd**2)) < 2.0


def test_online_tracker_predicts_only_on_dropped_frames():
    t, truth, z, dropped = aim_trace(seed=1)
    tr = AimTracker(meas_sd=0.5, accel_psd=2e4)
    errs = []
    for ti, zi, d, true in zip(t, z, dropped, truth):
        upd_before = None if tr.kf is None else tr.kf.x.copy()
        state = tr.step(ti, None if d else zi)
        if d and upd_before is not None:
            # a pure predict: position advanced by velocity * dt, velocity unchanged
            assert np.allclose(state[2:], upd_before[2:, 0])
        errs.append(np.hypot(*(state[:2] - true)))
    assert np.mean(errs[20:]) < 1.0


def test_refined_pulse_averages_frames_and_reports_smaller_uncertainty():
    rng = np.random.default_rng(4)
    truth = np.array([321.3, 111.7])
    errs1, errs3, sds = [], [], []
    for _ in range(200):
        obs = [(int(k * 33e6), *(truth + rng.normal(0, 0.3, 2)), 0.3) for k in range(3)]
        x, y, sd, t0 = refine_pulse(obs)
        assert t0 == 0
        errs1.append(np.hypot(obs[0][1] - truth[0], obs[0][2] - truth[1]))
        errs3.append(np.hypot(x - truth[0], y - truth[1]))
        sds.append(sd)
    assert np.mean(errs3) < 0.8 * np.mean(errs1)
    assert np.mean(sds) < 0.3
    assert 0.5 < np.mean(errs3) / (1.25 * np.mean(sds)) < 2.0


def plates_moving(speed=2000.0, n_plates=3, t_end=2.0, dt=1 / 240):
    t = np.arange(0, t_end, dt)
    tracks = {}
    for k in range(n_plates):
        phase = k * 2.1
        x = 640 + 400 * np.sin(speed / 400 * t + phase)  # peak speed = speed px/s
        y = 360 + 200 * np.cos(speed / 400 * t + phase) * (0.5 + 0.2 * k)
        tracks[f"plate{k + 1}"] = np.stack([t, x, y], axis=1)
    return tracks


@pytest.mark.parametrize("true_delay", [0.05, 0.1, 0.25])
def test_latency_from_hits_recovers_injected_delay(true_delay):
    """Hits aimed at plate centres (2000 px/s), reported `true_delay` late, 20 % genuine misses."""
    rng = np.random.default_rng(int(true_delay * 1000))
    tracks = plates_moving()
    hits = []
    for _ in range(40):
        name = rng.choice(list(tracks))
        tr = tracks[name]
        t_true = rng.uniform(0.3, 1.6)
        x = np.interp(t_true, tr[:, 0], tr[:, 1]) + rng.normal(0, 3)
        y = np.interp(t_true, tr[:, 0], tr[:, 2]) + rng.normal(0, 3)
        if rng.random() < 0.2:
            x += rng.uniform(60, 150)
        hits.append({"t": t_true + true_delay, "x": x, "y": y})
    est = estimate_latency_from_hits(hits, tracks)
    assert abs(est.delay_s - true_delay) < 0.005
    assert est.median_miss_px < 10
