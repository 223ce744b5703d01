"""Blob measurement and camera-motion removal on small synthetic images with exact answers."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from deathstar.video import anchors, tracker
from deathstar.video.paint import ARM_BGR, STAR_BGR, HSVRange, parse_hsv
from motorlab.errors import BadInput


def test_camera_motion_recovers_rotation_scale_and_translation_from_two_anchors():
    ref = np.array([[40.0, 200.0], [300.0, 205.0]])
    rng = np.random.default_rng(0)
    frames, truth = [], []
    for _ in range(60):
        ang, scale, d = rng.normal(0, 0.01), 1 + rng.normal(0, 0.005), rng.normal(0, 2, 2)
        c, s = math.cos(ang) * scale, math.sin(ang) * scale
        R = np.array([[c, -s], [s, c]])
        pts = ref @ R.T + d
        frames.append([(pts[0, 0], pts[0, 1], 700.0), (pts[1, 0], pts[1, 1], 700.0)])
        truth.append((R, d))
    M, ok, refs = anchors.camera_motion(frames, 21, 0.2)
    assert len(refs) == 2 and ok.all()
    # Mapping a shaken frame's point back must land where it would be in the reference frame
    # (the reference is the median pose, so compare relative to frame 0's correction).
    probe = np.array([160.0, 120.0])
    back = []
    for k, (R, d) in enumerate(truth):
        shaken = R @ probe + d
        u, v = anchors.apply(M[k : k + 1], np.array([shaken[0]]), np.array([shaken[1]]))
        back.append((u[0], v[0]))
    back = np.array(back)
    assert np.max(np.abs(back - back.mean(axis=0))) < 0.2  # the probe no longer shakes


def test_an_anchor_under_smoke_is_not_trusted():
    frames = [[(40.0, 200.0, 700.0), (300.0, 200.0, 700.0)] for _ in range(60)]
    frames[30] = [(44.0, 203.0, 350.0), (300.0, 200.0, 700.0)]  # left anchor half hidden and biased
    M, ok, _ = anchors.camera_motion(frames, 21, 0.2)
    assert ok[30]
    # Translation from the right anchor only: the biased left one does not move the correction.
    assert M[30, 0, 2] == pytest.approx(0.0, abs=1e-9) and M[30, 1, 2] == pytest.approx(0.0, abs=1e-9)


def _star_image(cx, cy, th1_deg, plates_on):
    img = np.full((240, 320, 3), (70, 100, 80), np.uint8)
    for i in range(5):
        phi = math.radians(th1_deg) + i * 2 * math.pi / 5
        end = (cx - 60 * math.sin(phi), cy - 60 * math.cos(phi))  # image v down: y up -> minus
        colour = ARM_BGR if i == 3 else STAR_BGR
        cv2.line(img, (int(round(cx * 16)), int(round(cy * 16))), (int(round(end[0] * 16)), int(round(end[1] * 16))), colour, 8, cv2.LINE_AA, 4)
        if plates_on[i]:
            cv2.circle(img, (int(round(end[0] * 16)), int(round(end[1] * 16))), 10 * 16, (235, 235, 235), -1, cv2.LINE_AA, 4)
    cv2.circle(img, (int(round(cx * 16)), int(round(cy * 16))), 12 * 16, STAR_BGR, -1, cv2.LINE_AA, 4)
    return img


@pytest.mark.parametrize("plates_on", [(1, 1, 1, 0, 1), (0, 1, 0, 0, 1), (0, 0, 0, 0, 0)])
def test_hub_centre_does_not_move_when_plates_leave(plates_on):
    img = _star_image(161.3, 118.6, 17.0, plates_on)
    blobs, _ = tracker.measure_frame(img, tracker.TrackSettings())
    assert blobs.star[0] == pytest.approx(161.3, abs=0.3)
    assert blobs.star[1] == pytest.approx(118.6, abs=0.3)
    # The arm points along plate 4's phase: phi_4 = theta1 + 3 alpha.
    du, dv = blobs.arm[0] - blobs.star[0], blobs.arm[1] - blobs.star[1]
    phi4 = math.atan2(-du, -dv)
    expected = math.radians(17.0) + 3 * 2 * math.pi / 5
    assert abs(math.remainder(phi4 - expected, 2 * math.pi)) < 0.01


def test_hsv_ranges_parse_and_wrap_through_red():
    r = parse_hsv("170,10,100,255,50,255", "--hsv-arm")
    assert r == HSVRange(170, 10, 100, 255, 50, 255)
    hsv = np.array([[[175, 200, 200], [5, 200, 200], [90, 200, 200]]], np.uint8)
    assert tracker.hsv_mask(hsv, r).ravel().tolist() == [255, 255, 0]
    with pytest.raises(BadInput, match="--hsv-arm"):
        parse_hsv("0,200,0,255,0,255", "--hsv-arm")
