"""Spots where the learned background lags the screen (the second look), and a
pulse that rose too dim to be a spot in its first exposure."""

from __future__ import annotations

import numpy as np
import pytest

from sensors.detection import DetectorConfig, Reject, SpotDetector
from sensors.frames import Frame
from sensors.latch import HitLatch, LatchConfig
from sensors.second_look import SecondLook
from sensors.synthetic_views import SpotScene, add_gaussian_spot, finish

FPS = 30.0
PATCH = (slice(150, 300), slice(200, 400))  # rows, cols of projected content (+40 DN)
DOT = (204.0, 220.0)  # 4 px inside the patch's left edge
VANISH, DOT_ON, DOT_OFF = 20, 27, 33  # frame numbers after priming


def stale_patch_run(config=None):
    """Content shown while the background was learned vanishes; a few frames later,
    while the background still holds it (its edges stay unlearned for ~0.8 s in a
    quiet room), a held dot comes on beside its former edge. The frame itself is
    flat there. Returns [(spots, rejected reasons near the dot)] per frame."""
    scene = SpotScene(noise_sd=2.0, seed=1)

    def screen(i, shown):
        img = scene.background(i)
        if shown:
            img[PATCH] += 40.0
        return img

    det = SpotDetector(config or DetectorConfig())
    det.prime([finish(screen(i, True), 2.0) for i in range(15)])
    latch, hits, out = HitLatch(), [], []
    for k in range(40):
        i = 15 + k
        img = screen(i, k < VANISH)
        if DOT_ON <= k < DOT_OFF:
            add_gaussian_spot(img, *DOT, 60.0, 1.3)
        frame = Frame(finish(img, 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS)
        d = det.process(frame)
        hits += latch.update(d, frame)
        out.append((list(d), {c.reason for c in d.rejected if np.hypot(c.x - DOT[0], c.y - DOT[1]) < 6}))
    return out, hits + latch.flush()


def test_a_dot_beside_content_the_background_still_holds_is_found_in_every_frame_it_is_on():
    frames, hits = stale_patch_run()
    for k, (spots, _) in enumerate(frames):
        if DOT_ON <= k < DOT_OFF:
            assert len(spots) == 1 and spots[0].frame_level, (k, spots)
            assert np.hypot(spots[0].x - DOT[0], spots[0].y - DOT[1]) < 0.3, (k, spots[0])
        else:
            # the stale patch's edges alone are no spot, nor is the frame after the dot
            assert spots == [], (k, spots)
    assert [(h.onset_index, round(h.x), round(h.y)) for h in hits] == [(15 + DOT_ON, 204, 220)]


def test_without_the_second_look_that_dot_is_turned_down(monkeypatch):
    """The case above depends on the second look: the first alone rejects the dot."""
    monkeypatch.setattr(SecondLook, "_second_look", lambda self, *args: [])
    frames, hits = stale_patch_run()
    _, reasons = frames[DOT_ON]
    assert frames[DOT_ON][0] == [] and reasons & {Reject.BESIDE_LARGE, Reject.TOO_LARGE, Reject.CHANGED_REGION}, reasons
    assert hits == []


def test_the_audits_share_of_rejections_does_not_decide_what_the_second_look_sees():
    """The audit keeps ``max_rejected`` candidates a frame; in a busy room people's
    outlines filled that share and the stale candidates after them never had their
    second look (busy room seed 48 written once: 4 misses). With a share of none the
    dot is still found, and the audit still keeps none."""
    frames, hits = stale_patch_run(DetectorConfig(max_rejected=0))
    assert [len(spots) for spots, _ in frames[DOT_ON:DOT_OFF]] == [1] * (DOT_OFF - DOT_ON)
    assert all(reasons == set() for _, reasons in frames)
    assert [(h.onset_index, round(h.x), round(h.y)) for h in hits] == [(15 + DOT_ON, 204, 220)]


def rising_dots(first_amplitude=7.0):
    """Twelve dots, each rising late in one exposure (dim there: ~6 sigma of the
    filtered noise, at the spot threshold: about half are turned down as weak, the
    rest not even candidates), then a duplicated frame (the driver resending it),
    then the dot at full brightness in the next exposure."""
    scene = SpotScene(noise_sd=2.0, seed=3)
    frames = [Frame(finish(scene.background(i), 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS) for i in range(21)]
    i, firsts = 21, []
    for n in range(12):
        x = 60.0 + 45 * n
        for amp in (first_amplitude, None, 30.0, 0.0, 0.0):
            if amp is None:  # the duplicate: the same bytes again
                frames.append(Frame(frames[-1].image.copy(), i, None, int(i * 1e9 / FPS), 1 / FPS))
            else:
                img = scene.background(i)
                if amp:
                    add_gaussian_spot(img, x, 240.0, amp, 1.3)
                frames.append(Frame(finish(img, 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS))
            if amp == first_amplitude:
                firsts.append((i, x))
            i += 1
    return frames, firsts


def onsets(frames, firsts, rise_px):
    det = SpotDetector(DetectorConfig())
    det.prime([f.image for f in frames[:15]])
    latch = HitLatch(LatchConfig(rise_px=rise_px))
    hits, weak_first = [], set()
    for f in frames[15:]:
        d = det.process(f)
        hits += latch.update(d, f)
        for i, x in firsts:
            if f.index == i and not any(abs(s.x - x) < 3 for s in d) and any(
                    c.reason == Reject.WEAK and abs(c.x - x) < 2.5 for c in d.rejected):
                weak_first.add(i)
    hits += latch.flush()
    return {i: [h.onset_index for h in hits if abs(h.x - x) < 3] for i, x in firsts}, weak_first


def test_a_pulse_too_dim_for_a_spot_in_its_first_exposure_is_a_hit_at_that_exposure():
    frames, firsts = rising_dots()
    got, weak_first = onsets(frames, firsts, LatchConfig().rise_px)
    assert len(weak_first) >= 3, weak_first  # the case is exercised (noise decides per dot)
    for i, _ in firsts:
        # one hit each: at its first exposure where that saw it at all
        assert got[i] == ([i] if i in weak_first else got[i][:1]) and len(got[i]) == 1, (i, got[i])
    # without the rule those dots start one exposure (two frames) late
    late, _ = onsets(frames, firsts, 0.0)
    assert all(late[i] == [i + 2] for i in weak_first), late


def light_switch_run(amplitude, glints=()):
    """The room light jumps 30 % and a lamp's glow comes up (the guard suppresses the
    usual detection for that frame and three more); a dot far from the lamp comes on
    in the second guarded frame, held for four. ``glints``: (x, y) of small sharp reflections that
    come on with the light and stay. Returns (statuses, hits)."""
    scene = SpotScene(noise_sd=2.0, seed=5)
    yy, xx = np.mgrid[0:480, 0:640].astype(np.float32)
    glow = 50.0 * np.exp(-((xx - 500) ** 2 + (yy - 120) ** 2) / (2 * 70.0**2))
    det = SpotDetector(DetectorConfig())
    det.prime([finish(scene.background(i), 2.0) for i in range(15)])
    latch, hits, statuses = HitLatch(), [], []
    for k in range(16):
        i = 15 + k
        img = scene.background(i)
        if k >= 4:
            img = img * np.float32(1.3) + glow
            for x, y in glints:
                add_gaussian_spot(img, x, y, 40.0, 1.3)
        if amplitude and 5 <= k < 9:
            add_gaussian_spot(img, 150.0, 360.0, amplitude, 1.4)
        frame = Frame(finish(img, 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS)
        d = det.process(frame)
        statuses.append(d.status)
        hits += latch.update(d, frame)
    return statuses, hits + latch.flush()


def test_a_dot_that_comes_on_while_the_light_switch_is_suppressed_is_one_hit_at_its_onset():
    statuses, hits = light_switch_run(40.0)
    assert statuses[4:6] == ["suppressed", "suppressed"], statuses  # the dot's onset is in a guarded frame
    assert [(h.onset_index, round(h.x), round(h.y)) for h in hits] == [(15 + 5, 150, 360)], hits


def test_a_light_switched_on_with_a_lamps_glow_gives_no_hit():
    """The guard's own look sees the frame alone: a global step and a lamp's glow are
    smooth on a spot's scale, and a dim dot (below k_confirm) it does not take."""
    for amplitude in (0.0, 6.0):
        statuses, hits = light_switch_run(amplitude)
        assert "suppressed" in statuses and hits == [], (amplitude, hits)


def test_glints_that_come_on_with_the_light_are_no_hits():
    """Something shiny the lamp lights comes on with the light, in the frame that trips
    the guard: no laser onset (then or later, when it is part of the picture)."""
    statuses, hits = light_switch_run(0.0, glints=[(200.0, 300.0), (420.0, 380.0), (90.0, 90.0)])
    assert statuses[4] == "suppressed" and hits == [], hits
