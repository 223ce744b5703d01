"""The hit latch: pulses, a held laser, repeated pulses, streaks, dropped frames, timing."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from sensors.frames import Frame, exposure_midpoint_ns
from sensors.pipeline import LaserPipeline
from sensors.synthetic_views import SpotScene

NOISE = 2.0


def run(script, fps=30.0, n=None, latency_s=0.0, drop=(), seed=0, streaks=None):
    """script: {frame: [(x, y, amp, sigma), ...]}; frames in ``drop`` never reach the pipeline."""
    scene = SpotScene(noise_sd=NOISE, seed=seed, fps=fps)
    pipe = LaserPipeline(latency_s=latency_s)
    n = n or (max(list(script) + list(streaks or {}) + [0]) + 10)
    hits, frames = [], {}
    for i in range(n):
        img = scene.frame(i, script.get(i, []), (streaks or {}).get(i, []))
        if i in drop:
            continue
        f = Frame(img, i, i * 1000, int(round(1e9 * (i + 1) / fps)), exposure_s=0.5 / fps)
        frames[i] = f
        hits += pipe.process(f)
    return hits + pipe.flush(), frames


SPOT = (300.0, 200.0, 40.0, 1.3)


@pytest.mark.parametrize("length", [1, 2, 3])
def test_pulse_of_1_to_3_frames_is_one_hit(length):
    start = 20
    hits, frames = run({start + k: [SPOT] for k in range(length)})
    assert len(hits) == 1
    h = hits[0]
    assert h.onset_index == start and h.n_frames == length and not h.held
    assert np.hypot(h.x - SPOT[0], h.y - SPOT[1]) < 0.3


def test_laser_held_on_is_one_hit():
    hits, _ = run({i: [SPOT] for i in range(20, 140)})
    assert len(hits) == 1 and hits[0].held and hits[0].onset_index == 20


@pytest.mark.parametrize("fps", [30.0, 60.0, 120.0])
def test_two_pulses_100ms_apart_are_two_hits(fps):
    step = int(round(0.1 * fps))
    a, b = 20, 20 + step
    hits, _ = run({a: [SPOT], b: [SPOT]}, fps=fps)
    assert [h.onset_index for h in hits] == [a, b]


def test_dropped_frame_inside_a_held_laser_does_not_split_it():
    hits, _ = run({i: [SPOT] for i in range(20, 60)}, drop={30, 31, 45})
    assert len(hits) == 1


def test_two_lasers_at_once_are_two_hits():
    hits, _ = run({20: [SPOT, (500.0, 400.0, 40.0, 1.3)]})
    assert sorted((round(h.x), round(h.y)) for h in hits) == [(300, 200), (500, 400)]


def test_hit_time_is_first_frame_exposure_midpoint_minus_latency():
    hits, frames = run({20: [SPOT], 21: [SPOT]}, latency_s=0.0425)
    (h,) = hits
    f = frames[20]
    assert h.t_onset_ns == exposure_midpoint_ns(f) - 42_500_000
    assert h.t_onset_ns == f.t_arrival_ns - int(round(f.exposure_s * 0.5e9)) - 42_500_000
    assert h.t_device_ns == f.t_device_ns and h.latency_s == 0.0425


@pytest.mark.parametrize("amplitude", [25.0, 300.0])  # dim, and saturated along its length
@pytest.mark.parametrize("angle", [0.0, 0.7, 2.0, 3.9])
def test_40px_recoil_streak_gives_one_hit_at_its_start(angle, amplitude):
    start = np.array([250.0, 220.0])
    end = start + 40.0 * np.array([np.cos(angle), np.sin(angle)])
    hits, _ = run({}, streaks={20: [(tuple(start), tuple(end), amplitude, 1.3)]}, n=30)
    assert len(hits) == 1
    assert hits[0].is_streak
    assert np.hypot(hits[0].x - start[0], hits[0].y - start[1]) <= 2.0


def test_pulse_then_streak_in_next_frame_is_one_hit_at_the_pulse():
    """The shot frame shows the dot; the next frame shows the recoil smear starting there."""
    p0 = (250.0, 220.0)
    hits, _ = run({20: [(p0[0], p0[1], 60.0, 1.3)]}, streaks={21: [(p0, (p0[0] + 35, p0[1] - 20), 50.0, 1.3)]})
    assert len(hits) == 1 and hits[0].n_frames == 2
    assert np.hypot(hits[0].x - p0[0], hits[0].y - p0[1]) < 0.5


def test_smear_whose_first_exposure_was_too_dim_for_a_spot_is_a_hit_where_it_began():
    """A recoil smear spread over two exposures: the first saw only a faint dot (a weak
    candidate, no spot), the second the smear running away from it. The hit is the
    pulse's start, in the first exposure, not the smear's near end a frame later."""
    from sensors.detection import Reject

    began_weak = 0
    for seed in range(8):
        scene = SpotScene(noise_sd=NOISE, seed=seed)
        pipe = LaserPipeline()
        p0 = (250.0 + 30 * seed, 220.0)
        hits, weak_only = [], False
        for i in range(30):
            spots = [(p0[0], p0[1], 6.4, 1.3)] if i == 20 else []
            streaks = [((p0[0], p0[1] - 6), (p0[0], p0[1] - 30), 50.0, 1.3)] if i == 21 else []
            hits += pipe.process(Frame(scene.frame(i, spots, streaks), i, None, int(i * 33e6), 0.5 / 30))
            if i == 20:
                d = pipe.last_detections
                weak_only = not list(d) and any(c.reason == Reject.WEAK for c in d.rejected)
        hits += pipe.flush()
        assert len(hits) == 1, hits
        if weak_only:
            began_weak += 1
            h = hits[0]
            assert h.onset_index == 20 and np.hypot(h.x - p0[0], h.y - p0[1]) <= 1.5, (seed, h)
    assert began_weak >= 4  # the case really is a weak first exposure (measured: 5 of 8)


def test_short_accelerating_smear_seen_once_is_a_hit_at_its_brighter_start():
    """A muzzle flip that accelerates dwells at its start: a smear of 8 px, too short
    for a streak, seen in one exposure only, is a hit at its bright end, not at its
    centroid (which lies ~2.5 px along it)."""
    errs = []
    for seed in range(6):
        p0 = np.array([200.3 + 40 * seed, 240.6])
        u = np.linspace(0.0, 1.0, 33)
        path = [tuple(p0 + np.array([0.0, -8.0]) * v * v) for v in u]  # position ~ t^2
        spots = [(x, y, 120.0 / len(u) * 6.0, 1.3) for x, y in path]
        hits, _ = run({20: spots}, seed=seed, n=30)
        assert len(hits) == 1
        errs.append(np.hypot(hits[0].x - p0[0], hits[0].y - p0[1]))
    # measured: 0.4 px from the start (the brightest pixel, whole pixels); the centroid is 2.6-2.7 px from it
    assert max(errs) <= 1.5, errs


def test_refined_multi_frame_pulse_is_more_accurate_than_its_first_frame():
    """LaserPipeline(refine=True): a 3-frame pulse's frames are Kalman-smoothed back to its onset."""
    rng = np.random.default_rng(8)
    scene = SpotScene(noise_sd=NOISE, seed=13)
    plain, refined = LaserPipeline(), LaserPipeline(refine=True)
    truth, e_plain, e_ref = {}, [], []
    for i in range(14 + 4 * 25):
        k = (i - 14) % 4
        if i >= 14 and k == 0:
            truth[i] = [(rng.uniform(40 + c * 150, 120 + c * 150), rng.uniform(40, 440), 12.0, 1.3) for c in range(4)]
        onset = i - k if i >= 14 else None
        spots = truth.get(onset, []) if k < 3 else []
        f = Frame(scene.frame(i, spots), i, None, int(i * 1e9 / 30), 1 / 30)
        for pipe, errs in ((plain, e_plain), (refined, e_ref)):
            for h in pipe.process(f):
                # a 6-sigma dot missed in its first frame is its pulse seen one frame late
                pulses = truth.get(h.onset_index) or truth[h.onset_index - 1]
                errs.append(min(np.hypot(h.x - x, h.y - y) for x, y, _, _ in pulses))
                if pipe is refined and h.onset_index in truth:
                    assert h.n_frames == 3 and h.uncertainty_px < 0.25
    assert len(e_ref) == len(e_plain) >= 95
    assert np.mean(e_ref) < 0.85 * np.mean(e_plain)  # measured 0.75-0.77: pixel-phase bias does not average out


def test_recoil_jump_right_after_onset_is_the_same_pulse_but_not_after_a_dark_frame():
    a, b = (300.0, 200.0, 40.0, 1.3), (300.0, 160.0, 40.0, 1.3)  # 40 px apart: beyond radius_px (25)
    hits, _ = run({20: [a], 21: [b]})
    assert len(hits) == 1 and hits[0].n_frames == 2 and abs(hits[0].y - 200) < 0.3
    hits, _ = run({20: [a], 22: [b]})  # a dark frame between: two shots
    assert [round(h.y) for h in hits] == [200, 160]
    hits, _ = run({20: [a], 21: [(420.0, 200.0, 40.0, 1.3)]})  # 120 px away: another laser
    assert len(hits) == 2


def weak_onset_then(next_spot):
    """A weak onset (score 5.6, unconfirmed: noise-like) in frame 20, then ``next_spot``
    in frame 21 with no light at the onset's centre; the hits (onset frame, x, y)."""
    from sensors.detection import Detections, Spot
    from sensors.latch import HitLatch

    def frame(i):
        return Frame(np.zeros((480, 640), np.uint8), i, None, int(i * 1e9 / 30), 0.5 / 30)

    def dets(i, spots):
        d = Detections(spots, frame_index=i)
        d.confirms = lambda x, y, need=0.0: False
        return d

    weak = Spot(300.0, 200.0, 50.0, 9, 5.6, (298, 198, 5, 5), 60.0, confirmed=False)
    latch, hits = HitLatch(), []
    for i, spots in ((19, []), (20, [weak]), (21, [next_spot]), (22, []), (23, [])):
        hits += latch.update(dets(i, spots), frame(i))
    return [(h.onset_index, round(h.x, 1), round(h.y, 1)) for h in hits + latch.flush()]


def test_a_weak_onset_is_continued_by_a_dot_at_its_place_or_a_recoil_streak_but_not_by_a_dot_beside_it():
    """A dim pulse that began in one exposure stays where it is in the next (0.1-0.6
    px measured on room videos); recoil smears the next sight of it. A round dot
    8.5 px away is a pulse of its own, and the noise-like onset is dropped (upside
    down 45 slot 1012: the onset took a noise blob's frame and place)."""
    from sensors.detection import Spot

    dot_there = Spot(300.4, 200.2, 90.0, 12, 12.0, (298, 198, 5, 5), 300.0)
    assert weak_onset_then(dot_there) == [(20, 300.0, 200.0)]
    dot_beside = Spot(308.5, 200.0, 200.0, 12, 25.0, (306, 198, 5, 5), 800.0)
    assert weak_onset_then(dot_beside) == [(21, 308.5, 200.0)]
    streak = Spot(312.0, 200.0, 200.0, 40, 15.0, (311, 198, 20, 5), 900.0, is_streak=True, length_px=18.0,
                  other_end=(330.0, 200.0), axis=(1.0, 0.0), motion_px=18.0)
    assert weak_onset_then(streak) == [(20, 300.0, 200.0)]


def smears_then_a_lone_uniform_one(directions):
    """Streaks with a clear start, one every 10 frames, running along ``directions``
    (unit vectors), then an ambiguous (uniform) streak from (300, 260) up to (300,
    240) measured with its brighter end at the top, seen once alone. Its hit (x, y)."""
    from sensors.detection import Detections, Spot
    from sensors.latch import HitLatch

    def frame(i):
        return Frame(np.zeros((480, 640), np.uint8), i, None, int(i * 1e9 / 30), 0.5 / 30)

    def streak(x0, y0, x1, y1, ambiguous):
        n = np.hypot(x1 - x0, y1 - y0)
        return Spot(x0, y0, 200.0, 60, 20.0, (int(min(x0, x1)), int(min(y0, y1)), 20, 20), 900.0, is_streak=True,
                    length_px=n, other_end=(x1, y1), axis=((x1 - x0) / n, (y1 - y0) / n), motion_px=n, ambiguous=ambiguous)

    script = {10 * (k + 1): streak(100.0 + 60 * k, 300.0, 100.0 + 60 * k + 20 * dx, 300.0 + 20 * dy, False)
              for k, (dx, dy) in enumerate(directions)}
    lone = 10 * (len(directions) + 1)
    script[lone] = streak(300.0, 240.0, 300.0, 260.0, True)
    latch, hits = HitLatch(), []
    for i in range(lone + 5):
        hits += latch.update(Detections([script[i]] if i in script else [], frame_index=i), frame(i))
    hits += latch.flush()
    return [(round(h.x), round(h.y)) for h in hits if h.onset_index == lone]


def test_a_lone_uniform_smear_begins_where_the_session_s_smears_begin():
    """Six smears whose start was seen ran up (the muzzle flips up): the lone uniform
    one, brighter at its top by chance, began at its bottom. When the smears seen
    before run every which way, it stays at the end it was measured with."""
    up = [(np.sin(a), -np.cos(a)) for a in (-0.3, -0.1, 0.0, 0.1, 0.2, 0.3)]
    assert smears_then_a_lone_uniform_one(up) == [(300, 260)]
    anyway = [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (0.7, 0.7), (-0.7, -0.7)]
    assert smears_then_a_lone_uniform_one(anyway) == [(300, 240)]
    assert smears_then_a_lone_uniform_one(up[:4]) == [(300, 240)]  # too few to trust yet


def test_the_recoil_prior_turns_an_axis_the_way_smears_run():
    from sensors.recoil_prior import RecoilPrior

    p = RecoilPrior()
    for k in range(5):
        p.add((0.0, 10.0), (0.5 * (k - 2), 0.0))  # upwards, a little either side
    assert p.forward((0.0, 1.0)) == (-0.0, -1.0) and p.forward((0.0, -1.0)) == (0.0, -1.0)
    assert p.forward((1.0, 0.0)) is None  # across the way they run: no say
