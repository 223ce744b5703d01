"""A pulse inside projected content that switched a frame or two before (the
surroundings changed by one uniform step) is a spot; what moves there, or a
flaw of the stale background, is not."""

from __future__ import annotations

import numpy as np
import pytest

from sensors.detection import DetectorConfig, Reject, SpotDetector
from sensors.frames import Frame
from sensors.latch import HitLatch
from sensors.spot_shape import SpotShape
from sensors.synthetic_views import SpotScene, add_gaussian_spot, finish
from sensors.uniform_step import stepped_uniformly

FPS = 60.0
PATCH = (slice(150, 300), slice(200, 400))  # rows, cols of the content that switches
SHOW, DOT_ON, DOT_OFF = 10, 12, 14  # frame numbers after priming: content on, the pulse's two frames
BBOX = (96, 96, 6, 6)  # a spot's component (x, y, w, h) in the unit tests' 200 x 200 frames


def frames_pair(step=30.0, sd=1.0, rise=12.0, seed=0):
    """(now, then, var): 3x3-filtered-like frames whose difference is ``step``
    plus noise of ``sd`` per frame, a pulse of ``rise`` on the spot's box."""
    rng = np.random.default_rng(seed)
    then = (50.0 + rng.normal(0, sd, (200, 200))).astype(np.float32)
    now = (50.0 + step + rng.normal(0, sd, (200, 200))).astype(np.float32)
    now[98:101, 98:101] += np.float32(rise)
    return now, then, np.full((200, 200), sd * sd, np.float32)


def test_a_uniform_step_with_a_pulse_on_it_is_a_step():
    now, then, var = frames_pair()
    assert stepped_uniformly(now, then, 1.0, var, BBOX, 7.5)


@pytest.mark.parametrize("case", ["no step", "no pulse", "texture", "moved dot", "edge near"])
def test_what_is_not_one_uniform_step_is_not(case):
    now, then, var = frames_pair(step=0.0 if case == "no step" else 30.0, rise=0.0 if case == "no pulse" else 12.0)
    yy, xx = np.mgrid[0:200, 0:200].astype(np.float32)
    if case == "texture":  # clothing folds moved: the difference varies by many sigmas
        now += np.float32(6.0) * np.sin(xx / 4.0).astype(np.float32)
    if case == "moved dot":  # a reflective dot that was 12 px away four frames before
        then += np.float32(40.0) * np.exp(-((xx - 111) ** 2 + (yy - 99) ** 2) / (2 * 1.3**2)).astype(np.float32)
    if case == "edge near":  # content's edge 10 px from the spot's box
        now[:, :86] -= np.float32(30.0)
    assert not stepped_uniformly(now, then, 1.0, var, BBOX, 7.5)


def test_content_s_own_edge_beyond_the_spot_s_neighbourhood_is_allowed():
    now, then, var = frames_pair()
    now[:, :80] -= np.float32(30.0)  # 16 px from the box: outside its near zone
    assert stepped_uniformly(now, then, 1.0, var, BBOX, 7.5)


def switch_run(dot=(300.0, 225.0), delta=40.0, flaw=False):
    """A patch of projected content comes on (``delta``) at frame SHOW; a pulse lands
    inside it, 75 px from its edges, in frames DOT_ON..DOT_OFF-1, within the change
    mask's lag (4 frames) of the switch. ``flaw``: the screen has a small dark mark
    while the background is learned, gone once the content is on (a stale
    background's own structure, which must not read as a spot). Returns (per frame:
    spots near the dot, rejection reasons near it), hits."""
    scene = SpotScene(noise_sd=2.0, seed=2, fps=FPS)

    def screen(i, shown):
        img = scene.background(i)
        if shown:
            img[PATCH] += np.float32(delta)
        elif flaw:
            img[224:227, 299:302] -= np.float32(25.0)
        return img

    det = SpotDetector(DetectorConfig())
    det.prime([finish(screen(i, False), 2.0) for i in range(15)])
    latch, hits, out = HitLatch(), [], []
    for k in range(24):
        i = 15 + k
        img = screen(i, k >= SHOW)
        if DOT_ON <= k < DOT_OFF and not flaw:
            add_gaussian_spot(img, *dot, 50.0, 1.3)
        frame = Frame(finish(img, 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS)
        d = det.process(frame)
        hits += latch.update(d, frame)
        near = [s for s in d if np.hypot(s.x - dot[0], s.y - dot[1]) < 6]
        out.append((near, {c.reason for c in d.rejected if np.hypot(c.x - dot[0], c.y - dot[1]) < 6}))
    return out, hits + latch.flush()


@pytest.mark.parametrize("delta", [40.0, -30.0])
def test_a_pulse_inside_content_that_just_switched_is_one_hit_at_its_onset(delta):
    frames, hits = switch_run(delta=delta)
    spots, _ = frames[DOT_ON]
    assert len(spots) == 1 and np.hypot(spots[0].x - 300.0, spots[0].y - 225.0) < 0.3, spots
    assert [(h.onset_index, round(h.x), round(h.y)) for h in hits] == [(15 + DOT_ON, 300, 225)]


def test_without_the_step_test_that_pulse_is_turned_down(monkeypatch):
    monkeypatch.setattr(SpotShape, "_stepped", lambda self, bbox: False)
    frames, hits = switch_run()
    spots, reasons = frames[DOT_ON]
    assert spots == [] and reasons & {Reject.CHANGED_REGION, Reject.LOCAL_CHANGE}, reasons
    assert hits == []


def test_a_flaw_of_the_stale_background_after_the_switch_is_no_hit():
    frames, hits = switch_run(flaw=True)
    assert hits == [] and all(s == [] for s, _ in frames), frames
