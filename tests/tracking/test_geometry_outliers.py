"""Angle conventions, the pivot circle fit and the outlier gates, against independent truth."""

from __future__ import annotations

import math

import numpy as np
import pytest

from deathstar.dynamics import positions
from deathstar.video import geometry as geo
from deathstar.video import outliers


def _pixels(x, y, pivot=(200.0, 40.0), scale=90.0, roll=0.0):
    """World metres (y up) -> image pixels (v down), with a camera rolled by ``roll``."""
    c, s = math.cos(roll), math.sin(roll)
    xr, yr = c * x - s * y, s * x + c * y
    return pivot[0] + scale * xr, pivot[1] - scale * yr


@pytest.mark.parametrize("roll", [0.0, 0.05])
def test_angles_follow_the_spec_convention_from_dynamics_positions(roll):
    rng = np.random.default_rng(0)
    th1 = rng.uniform(-7, 7, 200)
    th2 = rng.uniform(0.2, 2.9, 200)
    (xs, ys), (xp, yp) = positions(th1, th2)
    su, sv = _pixels(xs, ys, roll=roll)
    # The coloured arm's centroid lies halfway along plate 4's arm (i = 4).
    au, av = _pixels(0.5 * (xs + xp[:, 3]), 0.5 * (ys + yp[:, 3]), roll=roll)
    g = geo.Geometry(200.0, 40.0, 90 * 0.8, 90 * 0.73, roll, 0.0, 1.0, "test")
    got2 = geo.theta2_from_star(g, su, sv)
    got1 = geo.theta1_from_arm(g, su, sv, au, av)
    wrap = lambda a: np.angle(np.exp(1j * a))  # noqa: E731
    assert np.max(np.abs(wrap(got2 - th2))) < 1e-9
    assert np.max(np.abs(wrap(got1 - th1))) < 1e-9


def test_rest_pose_reads_as_theta1_zero_theta2_half_pi():
    (xs, ys), (xp, yp) = positions(0.0, math.pi / 2)
    su, sv = _pixels(np.array([xs]), np.array([ys]))
    au, av = _pixels(np.array([xp[3]]), np.array([yp[3]]))
    g = geo.Geometry(200.0, 40.0, 72.0, 65.7, 0.0, 0.0, 1.0, "test")
    assert geo.theta1_from_arm(g, su, sv, au, av)[0] == pytest.approx(0.0, abs=1e-12)
    assert geo.theta2_from_star(g, su, sv)[0] == pytest.approx(math.pi / 2, abs=1e-12)
    # Plate 4 is bottom right: below and to the right of the star centre in the image.
    assert au[0] > su[0] and av[0] > sv[0]


def test_circle_fit_recovers_pivot_through_noise_and_outliers():
    rng = np.random.default_rng(1)
    ang = rng.uniform(-2.3, -0.8, 400)
    u = 160 + 70 * np.cos(ang) + rng.normal(0, 0.3, 400)
    v = 50 - 70 * np.sin(ang) + rng.normal(0, 0.3, 400)
    bad = rng.choice(400, 30, replace=False)
    u[bad] += rng.uniform(-25, 25, 30)
    v[bad] += rng.uniform(-25, 25, 30)
    fit = geo.fit_circle(u, v)
    assert abs(fit.cx - 160) < 0.5 and abs(fit.cy - 50) < 0.5 and abs(fit.r - 70) < 0.5
    # The algebraic fit alone is pulled by the outliers more than the robust one.
    kx, ky, kr = geo.kasa_fit(u, v)
    assert math.hypot(kx - 160, ky - 50) > math.hypot(fit.cx - 160, fit.cy - 50)


def test_short_arc_falls_back_to_a_level_camera_and_the_plate_scale():
    ang = np.linspace(-1.62, -1.52, 200)  # a tenth of a radian: no usable curvature
    u, v = 160 + 70 * np.cos(ang), 50 - 70 * np.sin(ang)
    rest = geo.RestPose(np.array([160.0]), np.array([120.0]), "plate ring centre at rest", geo.RING_BIAS_PX)
    ring = geo.PlateRing(L1_px=70.0 / 1.1, sigma_px=0.2, frames=10, source="test")
    fit, method = geo.find_pivot(u, v, rest, ring, L2_over_L1=1.1)
    assert method.startswith("plate ring centre at rest, straight below the pivot")
    assert (fit.cx, fit.cy, fit.r) == pytest.approx((160.0, 50.0, 70.0), abs=1e-9)
    # The vertical uncertainty carries the ring's, scaled to L2; both carry the rest centre's bias.
    assert fit.sigma_v >= 0.2 * 1.1 and fit.sigma_u >= geo.RING_BIAS_PX


def test_plate_ring_at_rest_gives_L1_and_flying_plates_later_do_not_lengthen_it():
    n = 60
    rest = np.arange(n) < 12
    ring_r = np.where(rest, 62.0 + np.random.default_rng(4).normal(0, 0.2, n), np.nan)
    plate_dist = np.where(rest, 62.0, np.linspace(70.0, 140.0, n))  # after rest: plates flying ever farther out
    ring = geo.plate_ring(plate_dist, ring_r, rest)
    assert ring.source.startswith("plate ring at rest") and abs(ring.L1_px - 62.0) < 0.2
    assert ring.frames == 12 and geo.RING_BIAS_PX <= ring.sigma_px < 0.5
    # Without a rest pose the median distance is all there is: it says so.
    blind = geo.plate_ring(plate_dist, np.full(n, np.nan), np.zeros(n, bool))
    assert blind.source.startswith("plates' distance from the hub") and blind.L1_px > 62.0 * 1.1


def test_unwrap_survives_a_wild_sample_without_slipping_two_pi():
    t = np.linspace(0, 2, 200)
    truth = 6.0 * t  # spins through several turns
    wrapped = np.angle(np.exp(1j * truth))
    wrapped[100] = np.angle(np.exp(1j * (truth[100] + 3.15)))  # a wild sample, nearly opposite
    keep = np.arange(200) != 100
    for times in (None, t):  # with and without rate extrapolation
        out = geo.unwrap_from(wrapped, 0.0, times)
        assert np.max(np.abs(out[keep] - truth[keep])) < 1e-9
    # np.unwrap on the same data slips by 2 pi after the spike.
    assert np.max(np.abs(np.unwrap(wrapped)[keep] - truth[keep])) > 6


def test_angle_gate_rejects_spikes_keeps_smooth_fast_motion():
    fps = 24.0
    t = np.arange(0, 4, 1 / fps)
    rng = np.random.default_rng(2)
    x = 1.5 * np.sin(2 * np.pi * 0.6 * t) + 0.3 * t**2 + rng.normal(0, 0.004, t.size)  # fast and curved
    spikes = rng.choice(np.arange(5, t.size - 5), 8, replace=False)
    x[spikes] += rng.choice([-1, 1], 8) * rng.uniform(0.15, 1.0, 8)
    keep, thr = outliers.angle_gate(t, x, 3, 5.0, 0.03)
    assert not keep[spikes].any()
    clean = np.setdiff1d(np.arange(t.size), spikes)
    assert keep[clean].mean() > 0.97
    assert thr >= 0.03


def test_area_gate_flags_a_shrunken_blob():
    area = np.full(300, 1000.0) + np.random.default_rng(3).normal(0, 10, 300)
    area[100:130] *= 0.5  # smoke hides half the star for 30 frames
    ok = outliers.area_gate(area, 121, 0.2)
    assert not ok[100:130].any()
    assert ok[:100].all() and ok[130:].all()


def test_unwrap_keeps_count_of_turns_through_a_long_gap():
    t = np.arange(0, 3, 1 / 24)
    truth = 9.0 * t + 0.5 * np.sin(t)  # ~9 rad/s: a 0.5 s gap hides more than 4 rad of spin
    wrapped = np.angle(np.exp(1j * truth))
    wrapped[(t > 1.0) & (t < 1.5)] = np.nan
    out = geo.unwrap_from(wrapped, 0.0, t)
    ok = np.isfinite(out)
    assert np.max(np.abs(out[ok] - truth[ok])) < 1e-9
    # Without times (no extrapolation) the turn count after the gap is lost.
    blind = geo.unwrap_from(wrapped, 0.0)
    assert np.max(np.abs(blind[ok] - truth[ok])) > 6
