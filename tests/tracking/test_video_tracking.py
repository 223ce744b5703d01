"""Tracking rendered videos against the truth they were rendered from."""

from __future__ import annotations

import numpy as np
import pytest

from deathstar.video import audio, media, tracker

DELAY = 0.1


def _track(rv):
    samples, rate, offset = media.read_audio(rv.path)
    shots = audio.detect_shots(samples, rate, offset)
    t0 = shots.shots[0].t + DELAY
    return shots, tracker.track(rv.path, t0)


@pytest.fixture(scope="module")
def tracked_240(video_240):
    return _track(video_240)


@pytest.fixture(scope="module")
def tracked_24(video_24):
    return _track(video_24)


@pytest.fixture(scope="module")
def tracked_24_shaky(video_24_shaky):
    return _track(video_24_shaky)


def _errors(result, truth, col):
    return result.frames[col].to_numpy() - truth[col].to_numpy()


@pytest.mark.parametrize("which", ["240", "24", "24_shaky"])
def test_angle_rms_error_within_two_hundredths_of_a_radian(which, request):
    rv = request.getfixturevalue(f"video_{which}")
    _, result = request.getfixturevalue(f"tracked_{which}")
    assert len(result.frames) == len(rv.truth)
    for col in ("theta1", "theta2"):
        err = _errors(result, rv.truth, col)
        ok = np.isfinite(err)
        assert ok.mean() > 0.8, f"{col}: only {ok.mean():.0%} of frames kept"
        rms = float(np.sqrt(np.mean(err[ok] ** 2)))
        assert rms <= 0.02, f"{which} fps {col}: RMS error {rms:.4f} rad"


@pytest.mark.parametrize("which", ["240", "24", "24_shaky"])
def test_gross_occlusions_are_flagged_not_passed_on(which, request):
    rv = request.getfixturevalue(f"video_{which}")
    _, result = request.getfixturevalue(f"tracked_{which}")
    hidden = ((rv.truth.star_visible < 0.5) | (rv.truth.arm_visible < 0.5)).to_numpy()
    assert hidden.sum() >= 3, "the rendered video should contain a gross occlusion"
    for col in ("theta1", "theta2"):
        out = result.frames[col].to_numpy()
        err = np.abs(out - rv.truth[col].to_numpy())
        # Hidden frames: a gap, or (rarely) a value that is still right.
        assert np.all(~np.isfinite(out[hidden]) | (err[hidden] < 0.05))
        # No frame at all carries a gross error.
        assert np.nanmax(err) < 0.1, f"{col}: a {np.nanmax(err):.3f} rad error was passed on"
    # The raw (unfiltered) track really was wrong somewhere, so the gates did work.
    raw_err = np.abs(np.angle(np.exp(1j * (result.frames.theta1_raw - rv.truth.theta1).to_numpy())))
    assert np.nanmax(raw_err) > 0.1
    assert result.rejected["total"] == int(result.frames.theta1.isna().sum())


@pytest.mark.parametrize("which", ["240", "24"])
def test_shots_found_within_one_frame_and_no_echo_counted(which, request):
    rv = request.getfixturevalue(f"video_{which}")
    shots, _ = request.getfixturevalue(f"tracked_{which}")
    found = np.array([s.t for s in shots.shots])
    assert found.size == rv.shot_times_video_s.size
    assert np.max(np.abs(found - rv.shot_times_video_s)) < 1.0 / rv.fps


def test_geometry_matches_the_rendered_scene(video_240, tracked_240):
    _, result = tracked_240
    g = result.geometry
    px_per_m = video_240.px_per_m
    # Within ~1 px (camera shake averages out; the reference frame is the median anchor position).
    assert abs(g.pivot_u - video_240.pivot_px[0]) < 1.5
    assert abs(g.pivot_v - video_240.pivot_px[1]) < 1.5
    assert abs(g.L2_px / px_per_m - 0.80) < 0.03
    assert abs(g.L1_px / px_per_m - 0.73) < 0.03


@pytest.mark.parametrize("which, median_px, p99_px", [("240", 0.5, 1.5), ("24", 0.8, 3.5)])
def test_hub_centre_is_where_the_star_centre_was_rendered(which, median_px, p99_px, request):
    """Pixel-level check of the star centre (before shake removal) on frames where the star is visible.

    Not on the shaky video: there the whole image moves by pixels within one
    exposure, so any blob's blur centroid and the mid-exposure truth differ
    (for the anchors as much as for the star, so the angles stay right).
    At 23.976 fps the long exposure blurs the edges of the colour masks more
    (and H.264 keeps colour at half resolution), hence the looser bounds;
    a hub found in a blurred arm instead (the bug this guards) is ~8 px off.
    """
    rv = request.getfixturevalue(f"video_{which}")
    _, result = request.getfixturevalue(f"tracked_{which}")
    visible = (rv.truth.star_visible > 0.95).to_numpy()
    du = (result.frames.star_u - rv.truth.star_u).to_numpy()[visible]
    dv = (result.frames.star_v - rv.truth.star_v).to_numpy()[visible]
    dist = np.hypot(du, dv)
    dist = dist[np.isfinite(dist)]
    assert np.median(dist) < median_px
    assert np.percentile(dist, 99) < p99_px
