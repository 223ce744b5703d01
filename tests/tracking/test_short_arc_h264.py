"""Compressed footage of a fast string (short arcs), scored against the renderer's truth.

H.264 at crf 23 with sensor noise, five shots a quarter second apart (the
hinge swings through ~0.1 rad, far too little for a circle fit), and dense
smoke drifting over the left anchor for about half a second while the star
is in clear view. A frame counts as not occluded when the renderer says at
least 90 % of the star and of the coloured arm are in view (smoke, hulls and
departing plates all hide them) and at least one anchor is 90 % in view.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from deathstar.video import audio, media, tracker
from deathstar.video.renderer import RenderSettings, render_trial

SHOTS = [(-0.1, 4), (0.2, 1), (0.45, 5), (0.7, 2), (0.95, 3)]
DELAY = 0.1


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    settings = RenderSettings(fps=30.0, crf=23, noise_sigma=2.5, seed=42, anchor_occlusions_s=(1.6,))
    rv = render_trial(SHOTS, tmp_path_factory.mktemp("short_arc") / "trial.mkv", t_end=2.6, settings=settings)
    shots = audio.detect_shots(*media.read_audio(rv.path))
    return rv, tracker.track(rv.path, shots.shots[0].t + DELAY)


def test_frames_are_kept_where_the_target_is_in_view_even_with_one_anchor_under_smoke(clip):
    rv, result = clip
    clear = rv.in_view() & (rv.truth.t >= 0).to_numpy()
    one_anchor = clear & (rv.truth.anchor0_visible < 0.5).to_numpy()
    assert clear.sum() >= 40 and one_anchor.sum() >= 5, "the clip must have clear frames, some with the left anchor hidden"
    kept = np.isfinite(result.frames.theta1.to_numpy()) & np.isfinite(result.frames.theta2.to_numpy())
    assert kept[clear].mean() >= 0.9, f"kept {kept[clear].mean():.0%} of the {clear.sum()} frames where the target is in view"
    assert kept[one_anchor].all(), "a frame with one anchor in view keeps its shake correction"
    assert result.rejected.get("anchor_missing", 0) == 0


def test_short_arc_pivot_from_the_plate_ring_and_rest_pose_within_3_px_and_its_stated_uncertainty(clip):
    rv, result = clip
    g = result.geometry
    assert g.arc_rad < 0.6 and g.method.startswith("plate ring centre at rest, straight below the pivot")
    assert g.L1_source.startswith("plate ring at rest")
    assert abs(g.L1_px / (0.73 * rv.px_per_m) - 1) < 0.02
    du, dv = g.pivot_u - rv.pivot_px[0], g.pivot_v - rv.pivot_px[1]
    assert math.hypot(du, dv) <= 3.0
    # The stated uncertainty is honest (error within 3 sigma) and useful (well under 3 px).
    assert 0 < g.pivot_sigma_u < 1.5 and 0 < g.pivot_sigma_v < 1.5
    assert abs(du) <= 3 * g.pivot_sigma_u and abs(dv) <= 3 * g.pivot_sigma_v


def test_angles_stay_accurate_on_the_compressed_clip(clip):
    rv, result = clip
    for col in ("theta1", "theta2"):
        err = result.frames[col].to_numpy() - rv.truth[col].to_numpy()
        ok = np.isfinite(err)
        rms = float(np.sqrt(np.mean(err[ok] ** 2)))
        assert rms <= 0.013, f"{col}: RMS {rms:.4f} rad"
        assert np.max(np.abs(err[ok])) < 0.06, f"{col}: a {np.max(np.abs(err[ok])):.3f} rad error was passed on"
