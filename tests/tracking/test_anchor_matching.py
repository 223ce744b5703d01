"""Anchors found by place and size, against blob lists with exact answers.

The blob lists imitate compressed footage: small blobs of the anchor's
colour beside an anchor in about half of the frames (so the number of
anchor-coloured blobs changes from frame to frame), and an anchor hidden by
smoke now and then. Every frame where one true anchor is visible must keep
its camera correction.
"""

from __future__ import annotations

from collections import Counter

import numpy as np

from deathstar.video import anchors

TRUE = [(40.0, 200.0, 700.0), (300.0, 205.0, 650.0)]  # (u, v, area): two 26 px squares


def _frames(n, seed, true=TRUE, artefact_share=0.6, hidden_share=0.15, hide=None):
    """Shaken anchors (pure translation, so one anchor corrects exactly) plus artefact blobs beside them."""
    rng = np.random.default_rng(seed)
    frames, shake = [], []
    for k in range(n):
        d = rng.normal(0, 2.0, 2) + (rng.normal(0, 5.0, 2) if rng.random() < 0.1 else 0.0)  # wobble, sometimes a recoil kick
        blobs = []
        for j, (u, v, a) in enumerate(true):
            hidden = hide(k, j) if hide else rng.random() < hidden_share
            if not hidden:
                blobs.append((u + d[0], v + d[1], a * rng.uniform(0.97, 1.03)))
            if rng.random() < artefact_share:  # chroma / block artefact just outside the anchor's edge
                side = np.sqrt(a)
                ang = rng.uniform(0, 2 * np.pi)
                r = rng.uniform(0.6, 1.2) * side
                blobs.append((u + d[0] + r * np.cos(ang), v + d[1] + r * np.sin(ang), float(rng.integers(12, 40))))
        rng.shuffle(blobs)
        frames.append([tuple(b) for b in blobs])
        shake.append(d)
    return frames, np.array(shake)


def _residual_shake(M, ok, shake, probe=(170.0, 120.0)):
    """Where a fixed scene point lands after the correction, relative to its median: 0 if the shake is removed."""
    u, v = anchors.apply(M[ok], probe[0] + shake[ok, 0], probe[1] + shake[ok, 1])
    return np.hypot(u - np.median(u), v - np.median(v))


def test_two_anchors_with_artefact_blobs_and_smoke_keep_every_frame_with_one_anchor_seen():
    frames, shake = _frames(600, seed=1)
    counts = Counter(len(f) for f in frames)
    mode = counts.most_common(1)[0][0]
    # The condition that broke the count rule: the blob count differs from its mode in many frames.
    assert sum(c for n, c in counts.items() if n != mode) / len(frames) > 0.4
    M, ok, refs = anchors.camera_motion(frames, 121, 0.2)
    assert len(refs) == 2
    for r, (u, v, a) in zip(refs, TRUE):
        assert abs(r.u - u) < 0.5 and abs(r.v - v) < 0.5 and abs(r.area / a - 1) < 0.05
    seen = np.array([any(abs(b[2] - a) < 0.1 * a for b in f for _, _, a in TRUE) for f in frames])
    assert ok[seen].all(), f"{(~ok[seen]).sum()} frames with an anchor in view lost their camera correction"
    assert not ok[~seen].any(), "a frame with both anchors hidden must not be corrected from an artefact blob"
    assert np.max(_residual_shake(M, ok, shake)) < 0.1  # two-anchor frames: the references' medians differ by hundredths of a pixel


def test_a_single_anchor_with_artefacts_in_most_frames_is_still_the_anchor():
    frames, shake = _frames(400, seed=2, true=TRUE[:1], artefact_share=0.55, hidden_share=0.0)
    assert Counter(len(f) for f in frames).most_common(1)[0][0] == 2  # the mode counts an artefact as an anchor
    M, ok, refs = anchors.camera_motion(frames, 121, 0.2)
    assert len(refs) == 1 and abs(refs[0].area - 700) < 30
    assert ok.all()
    assert np.max(_residual_shake(M, ok, shake)) < 0.1  # two-anchor frames: the references' medians differ by hundredths of a pixel


def test_an_artefact_never_stands_in_for_an_anchor_hidden_for_long():
    # The left anchor is hidden for 200 frames (longer than the area gate's half window),
    # while an artefact keeps appearing where it was.
    frames, shake = _frames(600, seed=3, artefact_share=1.0, hide=lambda k, j: j == 0 and 200 <= k < 400)
    M, ok, refs = anchors.camera_motion(frames, 121, 0.2)
    assert len(refs) == 2
    pts = anchors.match_anchors(frames, refs)
    assert np.isnan(pts[200:400, 0]).all()
    assert ok.all()  # the right anchor carries those frames
    assert np.max(_residual_shake(M, ok, shake)) < 0.1  # two-anchor frames: the references' medians differ by hundredths of a pixel
    # With only the hidden anchor in the scene, those frames have no correction at all.
    lone, _ = _frames(600, seed=3, true=TRUE[:1], artefact_share=1.0, hide=lambda k, j: 200 <= k < 400)
    _, ok1, _ = anchors.camera_motion(lone, 121, 0.2)
    assert not ok1[200:400].any() and ok1[:200].all() and ok1[400:].all()
