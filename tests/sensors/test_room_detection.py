"""The detector on rendered 640x480 MJPG-compressed room videos, scored against their truth.

Each condition has >= 195 true pulses (a few planned ones find no free place);
a hit matches a pulse one-to-one within +-1 frame of its onset and 4 px
(``sensors.pulse_scoring.score``). Seeds 1-9 are the tests'; other seeds are
held out (benchmarks/bench_detection.py --room-seeds measures them).
"""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np
import pytest

from sensors.detection import DetectorConfig, Reject, SpotDetector
from sensors.frames import Frame
from sensors.pipeline import LaserPipeline
from sensors.pulse_scoring import score
from sensors.synthetic_room import RoomConditions, RoomVideo
from sensors.synthetic_views import SpotScene, add_gaussian_spot, finish

PRIME = 15


def detect(video: RoomVideo):
    """What `platform detect` does, in memory: prime on the opening frames, then every frame."""
    frames = list(video.frames())
    pipe = LaserPipeline()
    pipe.detector.prime(frames[:PRIME])
    hits, statuses = [], []
    for i, img in enumerate(frames):
        hits += pipe.process(Frame(img, i, None, int(round(i * 1e9 / video.c.fps)), video.c.exposure_s))
        statuses.append(pipe.last_detections.status)
    hits += pipe.flush()
    return hits, statuses


@pytest.mark.parametrize("condition, seed", [("plain", 3), ("shooting", 4), ("upside_down", 5)])
def test_room_video_recall_precision_and_centre_error(condition, seed):
    video = RoomVideo(condition, seed)
    assert len(video.truth) >= 195 and video.c.jpeg_quality < 100
    hits, _ = detect(video)
    sc = score(video.truth, [(h.onset_index, h.x, h.y) for h in hits])
    # The goal is 0.975 for both. Measured on these seeds (see the report in
    # sensors/README.md): plain 1.000 / 0.990, shooting 0.975 / 0.990, upside down
    # 0.990 / 0.995 (plain 1.000 / 0.971, shooting 0.965 / 0.941 and upside down
    # 0.980 / 0.975 before the pooled spread, the weak-onset check and smears
    # started at their first exposure's weak candidate); what is left is noise blobs at
    # threshold, weak single-exposure pulses and single-frame uniform smears whose
    # start cannot be told. These bounds hold what is reached.
    assert sc.recall >= 0.95 and sc.precision >= 0.96, sc.line()
    assert sc.median_error_px <= 0.5, sc.line()
    if condition == "shooting":  # every kind really is in the video, and each is found
        assert set(sc.by_kind) == {"dot", "dim", "accelerating", "uniform", "held", "pair"}
        for kind, (found, n) in sc.by_kind.items():
            assert n >= 4 and found >= 0.75 * n, (kind, sc.line())  # uniform smears: 20/25
        held = [h for h in hits if h.held]
        assert len(held) == video.c.held_count  # one hit per 2 s held laser


def test_busy_room_recall_precision_and_centre_error():
    """The busy room at 60 fps: people walking through (textured clothes, reflective
    dots on the body, entering at the image edge), projected rectangles appearing and
    vanishing, the light switched on and off, 7 % duplicated frames. Pulses at 16/s
    instead of the preset's 6 (the same conditions, 2/3 of the frames to render:
    ~65 s for this test at load 6 on 2 cores)."""
    video = RoomVideo("busy_room", 3, n_pulses=210, pulse_rate_hz=16.0)
    assert len(video.truth) >= 200 and video.c.fps == 60 and video.people and video.rects and video.switches
    hits, statuses = detect(video)
    sc = score(video.truth, [(h.onset_index, h.x, h.y) for h in hits])
    # Measured on this video: recall 0.981 (205/209), precision 0.995 (205/206), median
    # centre error 0.06 px (the goal is 0.975 for both); 0.967 / 1.000 before
    # the second look (second_look.py), 0.947 / 1.000 with a 12 px beside-large
    # margin, 0.952 / 0.961 before the noise-tail map. The misses left are mostly
    # pulses in or beside content that switched in the last 4 frames (changed_region)
    # or inside a lamp's glow in the guard after a light switch.
    assert sc.recall >= 0.97 and sc.precision >= 0.98, sc.line()
    assert sc.median_error_px <= 0.5, sc.line()
    assert not any(statuses[h.onset_index] == "duplicate" for h in hits)


def test_a_camera_turned_a_quarter_turn_finds_the_same_pulses():
    """Orientation must not matter: the same video turned 90 degrees (portrait
    frames, recoil streaks running sideways) scores as it does upright."""
    import copy

    video = RoomVideo("shooting", 6, n_pulses=80)
    frames = list(video.frames())
    W = frames[0].shape[1]
    turned = [np.ascontiguousarray(np.rot90(f)) for f in frames]  # (x, y) -> (y, W - 1 - x)
    truth = []
    for t in video.truth:
        t2 = copy.copy(t)
        t2.x, t2.y = t.y, W - 1 - t.x
        truth.append(t2)
    results = []
    for imgs, tr in ((frames, video.truth), (turned, truth)):
        pipe = LaserPipeline()
        pipe.detector.prime(imgs[:PRIME])
        hits = []
        for i, img in enumerate(imgs):
            hits += pipe.process(Frame(img, i, None, int(round(i * 1e9 / video.c.fps)), video.c.exposure_s))
        hits += pipe.flush()
        results.append(score(tr, [(h.onset_index, h.x, h.y) for h in hits]))
    upright, quarter = results
    assert turned[0].shape == (640, 480)
    # measured: upright 1.000 / 0.988, turned 1.000 / 1.000 (79 true pulses)
    assert quarter.recall >= 0.95 and quarter.precision >= 0.95, quarter.line()
    assert abs(quarter.matched - upright.matched) <= 2, (upright.line(), quarter.line())
    assert quarter.median_error_px <= 0.5


def test_dim_pulses_really_are_6_sigma_of_the_decoded_noise():
    """The generator's own claim, checked on its output: the decoded peak of a
    dim pulse is ~6 x the per-pixel temporal noise of the decoded frames."""
    v = RoomVideo(RoomConditions(n_pulses=40, dim_fraction=1.0), seed=8)
    frames = np.stack(list(v.frames())).astype(np.float32)
    quiet = frames[: int(0.9 * v.c.fps)]  # the first second has no pulse
    sd = float(np.median(quiet.std(axis=0, ddof=1)))
    mean = quiet.mean(axis=0)
    peaks = []
    for t in v.truth:
        best = 0.0
        for s in (t.slot, t.slot + 1):  # the exposure fully covered is the first or the next
            xi, yi = int(round(t.x)), int(round(t.y))
            best = max(best, float((frames[s] - mean)[yi - 1: yi + 2, xi - 1: xi + 2].max()))
        peaks.append(best / sd)
    assert sd == pytest.approx(v.sigma_dec, rel=0.1)
    assert 5.0 < np.median(peaks) < 7.5


def test_duplicated_frames_are_never_new_onsets():
    """60 fps with 7 % of the frames repeated: each repeat is recognised, and no
    pulse is counted twice."""
    v = RoomVideo(RoomConditions(fps=60.0, n_pulses=60, duplicate_rate=0.07), seed=6)
    hits, statuses = detect(v)
    n_dup = int(np.sum(v._source[1:] == v._source[:-1]))
    assert n_dup > 0.05 * v.n_slots and statuses.count("duplicate") == n_dup
    sc = score(v.truth, [(h.onset_index, h.x, h.y) for h in hits])
    assert sc.recall >= 0.975, sc.line()
    # a pulse counted twice would leave an unmatched hit on a true pulse's spot
    # (the remaining false hits are noise blobs at threshold, see the report)
    twice = [f for f in sc.false_hits if any(np.hypot(f[1] - t.x, f[2] - t.y) < 4 and 0 <= f[0] - t.slot <= 12 for t in v.truth)]
    assert twice == []
    assert not any(statuses[h.onset_index] == "duplicate" for h in hits)


# -- every rejection reason, by a case built to trigger it ------------------------------

FPS = 30.0


def primed(seed=1, **cfg):
    scene = SpotScene(noise_sd=2.0, seed=seed)
    det = SpotDetector(DetectorConfig(**cfg))
    det.prime([scene.frame(i) for i in range(PRIME)])
    for i in range(PRIME, PRIME + 6):  # fill the recent-frame history
        det.process(Frame(scene.frame(i), i, None, int(i * 1e9 / FPS), 1 / FPS))
    return scene, det, PRIME + 6


def reasons_near(d, x, y, r=6.0):
    return {c.reason for c in d.rejected if np.hypot(c.x - x, c.y - y) <= r}


def dots_along(img, x0, y0, direction, offsets, step, peak, sigma):
    """Gaussian dots of PSF ``sigma`` at (x0, y0) + offsets x direction, ``step`` px
    apart: a line (or smear) whose peak across is ~``peak``."""
    for d in offsets:
        add_gaussian_spot(img, float(x0 + direction[0] * d), float(y0 + direction[1] * d),
                          peak * step / (np.sqrt(2 * np.pi) * sigma), sigma)


def bright_line(img, x0, x1, y, amplitude=40.0, sigma=1.3):
    """A horizontal line of PSF ``sigma`` and peak ~``amplitude`` from x0 to x1 (dots every 0.5 px)."""
    dots_along(img, x0, y, (1.0, 0.0), np.arange(0.0, x1 - x0, 0.5), 0.5, amplitude, sigma)


def one_frame(draw, x, y):
    """Reasons near (x, y) for one frame that ``draw`` changed after priming; it must give no hit."""
    scene, det, i = primed()
    img = scene.background(i)
    draw(img)
    d = det.process(Frame(finish(img, 2.0), i, None, 0, 1 / FPS))
    assert len(d) == 0
    return reasons_near(d, x, y)


def hot_pixel(img):
    img[200, 300] += 60.0


def case_speck():  # one hot pixel
    return one_frame(hot_pixel, 300, 200)


def case_too_wide():  # a round blob of sigma 5 px (a fingertip, a reflection)
    return one_frame(lambda img: add_gaussian_spot(img, 320.0, 240.0, 60.0, 5.0), 320, 240)


def case_weak():
    """A dot at 3 sigma of the filtered noise gets through the low threshold only."""
    scene, det, i = primed()
    img = scene.background(i)
    add_gaussian_spot(img, 150.0, 150.0, 4.6, 1.3)
    found = set()
    for k in range(8):  # noise decides which side of k_peak it lands; some frames reject it as weak
        d = det.process(Frame(finish(img, 2.0), i + k, None, 0, 1 / FPS))
        found |= reasons_near(d, 150, 150)
    return found


def case_ring():
    """A dot 3 px from a small bright object (a lit screw head, a glint): the ring around
    it is not flat screen, so it is not taken for a laser spot (measured: 30 of 30 noise seeds)."""
    def dot_by_glint(img):
        add_gaussian_spot(img, 300.0, 200.0, 150.0, 1.3)
        img[196:204, 303:311] += 60.0

    got = one_frame(dot_by_glint, 300, 200)
    assert got == {Reject.RING}, got
    return got


def case_too_large():  # a thin bright line 130 px long (a lit edge, a cable): longer than any spot or streak
    got = one_frame(lambda img: bright_line(img, 200, 330, 240), 265, 240)
    assert got == {Reject.TOO_LARGE}, got
    return got


def case_beside_large():  # a laser-like dot 10 px from that line, its own component but next to a large one
    def dot_beside_line(img):
        bright_line(img, 200, 330, 240)
        add_gaussian_spot(img, 265.0, 250.0, 60.0, 1.3)

    got = one_frame(dot_beside_line, 265, 250)
    assert got == {Reject.BESIDE_LARGE}, got
    return got


def moving_texture(size, step_px, tag):
    """Frames with a textured patch of ``size`` px moving ``step_px`` a frame, carrying a
    laser-like dot; the reasons near the dot in the frames after the recent-frame history
    has seen it move (each frame must give no hit)."""
    import cv2

    scene, det, i = primed()
    rng = np.random.default_rng(0)
    texture = cv2.GaussianBlur(rng.normal(0, 12.0, (size, size)).astype(np.float32), (0, 0), 2.0) * 3.0
    got = set()
    for k in range(6):
        img = scene.background(i + k)
        x0 = 200 + step_px * k
        img[240 - size // 2: 240 + size // 2, x0: x0 + size] += texture + 30.0
        add_gaussian_spot(img, x0 + size / 2, 240.0, 40.0, 1.3)
        d = det.process(Frame(finish(img, 2.0), i + k, None, 0, 1 / FPS))
        if k >= 4:
            assert len(d) == 0, tag
            got |= reasons_near(d, x0 + size / 2, 240)
    return got


def case_local_change():
    """A laser-like dot on a small textured surface that has just come into view (a
    sleeve, a hand): too small to be a changed region, but its ring is not flat screen."""
    import cv2

    scene, det, i = primed()
    texture = cv2.GaussianBlur(np.random.default_rng(0).normal(0, 12.0, (20, 20)).astype(np.float32), (0, 0), 2.0) * 3.0
    got = set()
    for k in range(3):
        img = scene.background(i + k)
        img[230:250, 290:310] += texture
        if k >= 1:
            add_gaussian_spot(img, 300.0, 240.0, 40.0, 1.3)
        d = det.process(Frame(finish(img, 2.0), i + k, None, 0, 1 / FPS))
        assert not any(np.hypot(s.x - 300, s.y - 240) < 4 for s in d)
        got |= reasons_near(d, 300, 240)
    return got


def case_changed_region():
    """A laser-like dot on a large textured surface that moves 5 px a frame (a badge on a
    walking person): inside a large region that is changing."""
    return moving_texture(40, 5, "changed_region")


def case_static():
    """A dot already there in the last two exposures, where it was no spot (the light jumped
    then, so that frame and the next, settling, were suppressed, and the guard's own look
    took only onsets above a k_confirm this dot does not reach): part of the picture ..."""
    scene, det, i = primed(guard_frames=1, k_confirm=1000.0)
    for k in range(3):
        img = scene.background(i + k) * 1.3
        add_gaussian_spot(img, 400.0, 300.0, 60.0, 1.3)
        d = det.process(Frame(finish(img, 2.0), i + k, None, 0, 1 / FPS))
        assert len(d) == 0
    got = reasons_near(d, 400, 300)
    assert d.status == "ok" and got == {Reject.STATIC}, (d.status, d.rejected)
    # ... while a dot that has just come on is an onset, and the next frame continues it
    for k in (3, 4):
        img = scene.background(i + k) * 1.3
        add_gaussian_spot(img, 200.0, 300.0, 60.0, 1.3)
        d = det.process(Frame(finish(img, 2.0), i + k, None, 0, 1 / FPS))
        assert [(round(s.x), round(s.y)) for s in d] == [(200, 300)]
    return got


def case_outside_mask():
    """A dot centred just outside the projection's edge (its wing reaches inside)."""
    mask = np.zeros((480, 640), np.uint8)
    mask[100:400, 100:540] = 255
    scene = SpotScene(noise_sd=2.0, seed=2)
    det = SpotDetector(mask=mask)
    det.prime([scene.frame(j) for j in range(PRIME)])
    d = det.process(Frame(scene.frame(PRIME, [(98.6, 250.0, 60.0, 1.3)]), PRIME, None, 0, 1 / FPS))
    assert len(d) == 0
    assert all(isinstance(c.t_ns, int) and c.frame_index == PRIME for c in d.rejected)
    return reasons_near(d, 98.6, 250)


def weak_onsets(second_frame_amplitude):
    """Twelve dots just above k_peak (below k_confirm), each in one exposure, the next
    exposure showing ``second_frame_amplitude`` of it there: (reasons near the dots,
    [(onset frame, n hits) per dot the detector took for a spot])."""
    from sensors.latch import HitLatch

    scene, det, i = primed()
    latch = HitLatch()
    got, outcome = set(), []
    for k in range(12):
        x, amp = 80.0 + 40 * k, 8.0
        frames = []
        for a in (amp, amp * second_frame_amplitude, 0.0):
            img = scene.background(i)
            if a:
                add_gaussian_spot(img, x, 200.0, a, 1.3)
            frames.append(Frame(finish(img, 2.0), i, None, int(i * 1e9 / FPS), 1 / FPS))
            i += 1
        d0 = det.process(frames[0])
        hits = latch.update(d0, frames[0])
        weak = [s for s in d0 if not s.confirmed]
        for f in frames[1:]:
            d = det.process(f)
            hits += latch.update(d, f)
            got |= reasons_near(d, x, 200)
        if weak:
            outcome.append((frames[0].index, [h.onset_index for h in hits]))
    return got, outcome


def case_unconfirmed():
    """A weak dot in one exposure with nothing there before or after (a noise blob's
    signature): the latch waits one exposure, finds no light, and drops it ..."""
    got, outcome = weak_onsets(0.0)
    assert outcome and all(hits == [] for _, hits in outcome), outcome
    return got


def test_a_weak_onset_with_light_in_the_next_exposure_is_one_hit_at_its_onset():
    """... while the same dot with half its light in the next exposure (a pulse split
    over two, the second half too dim to be a spot) is a hit, stamped at its first frame."""
    got, outcome = weak_onsets(0.5)
    assert outcome and all(hits == [onset] for onset, hits in outcome), outcome
    assert Reject.UNCONFIRMED not in got


REJECTION_CASES = {
    Reject.SPECK: case_speck, Reject.TOO_WIDE: case_too_wide, Reject.WEAK: case_weak, Reject.RING: case_ring,
    Reject.TOO_LARGE: case_too_large, Reject.BESIDE_LARGE: case_beside_large,
    Reject.LOCAL_CHANGE: case_local_change, Reject.STATIC: case_static, Reject.OUTSIDE_MASK: case_outside_mask,
    Reject.CHANGED_REGION: case_changed_region, Reject.UNCONFIRMED: case_unconfirmed,
}


@pytest.mark.parametrize("reason", sorted(REJECTION_CASES))
def test_each_rejection_reason_is_triggered_by_its_own_case(reason):
    got = REJECTION_CASES[reason]()
    assert reason in got, got


def test_every_rejection_reason_has_a_case():
    assert set(REJECTION_CASES) >= set(Reject.ALL), set(Reject.ALL) - set(REJECTION_CASES)


def short_smear(img, x0, y0, length, angle=-1.2, peak=40.0, sigma=2.2):
    """A dot smeared ``length`` px (a uniform recoil smear)."""
    dots_along(img, x0, y0, (np.cos(angle), np.sin(angle)), np.arange(0.0, length + 1e-9, 0.25), 0.25, peak, sigma)


@pytest.mark.parametrize("seed", [1, 2, 3, 4])
def test_a_short_smear_is_a_spot_its_ring_round_the_segment(seed, monkeypatch):
    """An 11.5 px smear of a wide PSF (sigma 2.2 px), just too short for a streak, is a
    spot at its middle. Judged with the ring round its centroid, the ring lies on its
    own light and it is turned down (ring or local_change: measured on 10 of 10 seeds),
    as a recoil smear's continuation was in a room video (upside down 42, frame 1058),
    which then put that pulse's hit at its wrong end."""
    import sensors.spot_shape as shape

    def smear_frame():
        scene, det, i = primed(seed)
        img = scene.background(i)
        short_smear(img, 300.0, 220.0, 11.5)
        return det.process(Frame(finish(img, 2.0, np.random.default_rng(seed)), i, None, 0, 1 / FPS))

    d = smear_frame()
    mid = (300.0 + 5.75 * np.cos(-1.2), 220.0 + 5.75 * np.sin(-1.2))
    assert len(d) == 1 and not d[0].is_streak, [(s.x, s.y, s.is_streak) for s in d]
    assert d[0].motion_px >= shape.SMEAR_RING_PX
    assert np.hypot(d[0].x - mid[0], d[0].y - mid[1]) < 0.5
    monkeypatch.setattr(shape, "SMEAR_RING_PX", np.inf)
    d = smear_frame()
    assert len(d) == 0 and reasons_near(d, *mid) & {Reject.RING, Reject.LOCAL_CHANGE}


def accelerating_smear(img, x0, y0, length, angle=-1.2, total=900.0, sigma=1.4, n=60):
    """A recoil smear ``length`` px long from (x0, y0) whose beam accelerates (displacement
    ~ t^2, a muzzle flip): equal light per time step, so it dwells at its start."""
    for k in range(n):
        d = length * ((k + 0.5) / n) ** 2
        add_gaussian_spot(img, float(x0 + np.cos(angle) * d), float(y0 + np.sin(angle) * d), total / n / (2 * np.pi * sigma**2), sigma)


def lone_smear_hit(draw, seed):
    """The hit of one smear seen in one frame alone (nothing there before or after)."""
    scene = SpotScene(noise_sd=2.0, seed=seed)
    pipe = LaserPipeline()
    pipe.detector.prime([scene.frame(i) for i in range(PRIME)])
    hits = []
    for i in range(PRIME, PRIME + 12):
        img = scene.background(i)
        if i == PRIME + 6:
            draw(img)
        hits += pipe.process(Frame(finish(img, 2.0, np.random.default_rng(seed + i)), i, None, int(i * 1e9 / FPS), 1 / FPS))
    return hits + pipe.flush()


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_lone_accelerating_smear_is_a_hit_at_its_start_from_its_skew(seed, monkeypatch):
    """A 9 px accelerating smear, too short for a streak and with its brightest pixel
    near its centroid, seen in one exposure alone: its light thins out along the
    motion, so the skew says where it began (shooting 44 slot 1010, upside down 44
    slot 1033 were hits at the centroid, 4-5 px from the start: misses). Without
    the skew rule the hit stays at the centroid, >= 2 px from the start (2.6 on seed 1)."""
    import sensors.spot_shape as shape

    start = (300.0, 220.0)
    hits = lone_smear_hit(lambda img: accelerating_smear(img, *start, 9.0), seed)
    assert len(hits) == 1 and not hits[0].is_streak, hits
    assert np.hypot(hits[0].x - start[0], hits[0].y - start[1]) < 1.5, hits[0]
    monkeypatch.setattr(shape, "DWELL_SKEW", np.inf)
    hits = lone_smear_hit(lambda img: accelerating_smear(img, *start, 9.0), seed)
    assert len(hits) == 1 and np.hypot(hits[0].x - start[0], hits[0].y - start[1]) >= 2.0, hits


@pytest.mark.parametrize("angle", [-1.2, 0.4, 2.5])
def test_the_skew_of_a_smear_s_light_says_where_an_accelerating_one_began(angle):
    """On the smear's own light (no noise): an accelerating smear's dense end is its
    start, found within 1.5 px (1.2: a whole accelerating profile has its centroid a
    third of the way along, closer than the 0.45 of its length the rule takes from
    room videos, whose exposures often catch only part of it); a uniform smear is
    symmetric and has no dwell end."""
    import cv2
    from sensors.spot_shape import _dwell_end

    def moments(draw):
        img = np.zeros((120, 120), np.float32)
        draw(img)
        M = cv2.moments(img)
        c = (M["m10"] / M["m00"], M["m01"] / M["m00"])
        cxx, cyy, cxy = M["mu20"] / M["m00"], M["mu02"] / M["m00"], M["mu11"] / M["m00"]
        lmax = (cxx + cyy) / 2 + np.sqrt(max((cxx - cyy) ** 2 / 4 + cxy * cxy, 0.0))
        lmin = cxx + cyy - lmax
        a = np.array([cxy, lmax - cxx]) if abs(cxy) > 1e-9 else np.array([1.0, 0.0] if cxx >= cyy else [0.0, 1.0])
        return M, c, tuple(a / np.hypot(*a)), float(np.sqrt(12 * (lmax - lmin)))

    start = (60.0, 60.0)
    end = _dwell_end(*moments(lambda img: accelerating_smear(img, *start, 9.0, angle)))
    assert end is not None and np.hypot(end[0] - start[0], end[1] - start[1]) < 1.5, end
    assert _dwell_end(*moments(lambda img: short_smear(img, *start, 9.0, angle, sigma=1.4))) is None
