"""A dim pulse under k_peak raised for a heavy noise tail, confirmed by its other exposure.

On a hard-compressed video (OpenCV's MJPG writer) the noise-tail meter raises
k_peak ~1.3x; a dim pulse scoring between k_peak and the raised k_peak was
turned down as weak (most of the misses on such videos). It is now a spot if
an adjacent exposure holds ``k_tail_support`` sigmas at its centre: a pulse
split over two exposures does, a noise blob of such video (one exposure) does
not. Here the meter is fixed at a 1.3x reading, so the case is exact.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from sensors.detection import DetectorConfig, Reject, SpotDetector
from sensors.frames import Frame
from sensors.latch import HitLatch
from sensors.noise_tail import NoiseTailMeter
from sensors.synthetic_views import SpotScene, add_gaussian_spot, finish

FPS = 30.0
ONSET = 18
PLACES = [(120.3 + 40 * k, 240.6) for k in range(10)]  # one dim pulse at each, in turn


class HeavyTail(NoiseTailMeter):
    """A meter that has read a tail reaching 1.3x further than the camera's (rate 1.5e-3)."""

    def __init__(self):
        super().__init__()
        self.factor, self.samples, self.below = 1.3, 1_000_000, 1_500

    def add(self, below):
        pass


def _mjpg(img):
    return cv2.imdecode(cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, 90])[1], cv2.IMREAD_GRAYSCALE)


def dim_run(exposures=2, heavy=True, config=None, amplitude=7.5, then=8.0, cell=1.0, light_step=1.0, lift=0.0):
    """Per place: a fresh detector, a dim dot from frame ONSET for ``exposures``
    frames (``amplitude``, then ``then``: a pulse that began late in its first
    exposure). ``cell``: the noise map's reading there (beyond the video's tail);
    ``light_step``: the room's light from the frame before ONSET on (a step trips
    the guard). Returns [(hits, scores at the onset, rejected reasons near it,
    support_k of the onset's spots)]."""
    scene = SpotScene(noise_sd=2.0, seed=1)
    rng = np.random.default_rng(5)
    out = []
    for x, y in PLACES:
        det = SpotDetector(config or DetectorConfig())
        det.prime([_mjpg(finish(scene.background(i), 2.0, rng)) for i in range(15)])
        if heavy:
            det.noise_tail = HeavyTail()
        if cell != 1.0:
            det.noise_map.factor_at = lambda x, y: cell
        latch, hits, scores, reasons, support = HitLatch(), [], [], set(), []
        for i in range(15, ONSET + 4):
            img = scene.background(i) * np.float32(light_step if i >= ONSET - 1 else 1.0)
            if ONSET <= i < ONSET + exposures:
                add_gaussian_spot(img, x, y, amplitude if i == ONSET else then, 1.3)
            if lift and i == ONSET + 1:  # the neighbourhood lifted, no spot (content shown, a lamp's glow)
                yi, xi = int(y), int(x)
                img[yi - 15: yi + 16, xi - 15: xi + 16] += np.float32(lift)
            frame = Frame(_mjpg(finish(img, 2.0, rng)), i, None, int(i * 1e9 / FPS), 1 / FPS)
            d = det.process(frame)
            if i == ONSET:
                scores += [s.sigma_score for s in d if math.hypot(s.x - x, s.y - y) < 3]
                support += [s.support_k for s in d if math.hypot(s.x - x, s.y - y) < 3]
                scores += [c.sigma_score for c in d.rejected if math.hypot(c.x - x, c.y - y) < 3]
            hits += latch.update(d, frame)
            reasons |= {c.reason for c in d.rejected if math.hypot(c.x - x, c.y - y) < 3}
        out.append((hits + latch.flush(), scores, reasons, support))
    return out


def _in_the_tail_zone(runs, lo=1.0, hi=1.3):
    """The runs whose onset scored between k_peak and the raised k_peak (what this file
    is about; noise scatters a dim dot's score by ~+-0.7 sigma): at least half of them."""
    k = DetectorConfig().k_peak
    zone = [(p, r) for p, r in zip(PLACES, runs) if len(r[1]) == 1 and lo * k <= r[1][0] < hi * k]
    assert len(zone) >= len(runs) // 2, [r[1] for r in runs]
    return zone


def test_a_dim_pulse_over_two_exposures_is_one_hit_at_its_onset():
    for (x, y), (hits, _, _, _) in _in_the_tail_zone(dim_run(exposures=2)):
        assert [h.onset_index for h in hits] == [ONSET], hits
        assert math.hypot(hits[0].x - x, hits[0].y - y) < 1.0  # (a 6-sigma dot: its centroid scatters ~0.2-0.5 px)


def test_a_blob_of_one_exposure_is_no_hit():
    for _, (hits, _, reasons, _) in _in_the_tail_zone(dim_run(exposures=1)):
        assert hits == [] and Reject.UNCONFIRMED in reasons, (hits, reasons)


def test_a_lifted_neighbourhood_in_the_next_exposure_is_no_support():
    """Support is light of its own: a whole neighbourhood lifted in the next exposure
    (content just shown, a light switched: the background lags) holds the dot's
    centre well above 4 sigmas but no spot; measured against its ring it confirms
    nothing (with the bare centre it did: a false hit after a switch, busy room 53)."""
    runs = dim_run(exposures=1, lift=6.0)
    for _, (hits, _, reasons, _) in _in_the_tail_zone(runs):
        assert ONSET not in [h.onset_index for h in hits], hits


def test_without_the_support_rule_the_raised_threshold_turns_it_down():
    for _, (hits, _, reasons, _) in _in_the_tail_zone(dim_run(exposures=2, config=DetectorConfig(k_tail_support=0.0))):
        # (its second exposure may clear the raised threshold on its own: a hit a frame late)
        assert ONSET not in [h.onset_index for h in hits] and Reject.WEAK in reasons, (hits, reasons)


def test_with_the_cameras_own_noise_one_exposure_is_a_hit():
    """Where the tail is the camera's (the meter at 1) nothing changes: a dot that
    clears k_confirm (6.0, under the 7.15 a heavy tail would raise k_peak to) is a
    hit from its one exposure, asked for no support."""
    runs = dim_run(exposures=1, heavy=False, amplitude=8.5)
    k = DetectorConfig()
    zone = [r for r in runs if len(r[1]) == 1 and k.k_confirm <= r[1][0] < 1.3 * k.k_peak]
    assert len(zone) >= 2, [r[1] for r in runs]
    for hits, scores, _, support in zone:
        assert support == [0.0]
        assert [h.onset_index for h in hits] == [ONSET], hits


def test_where_the_cell_reads_more_than_the_video_its_share_is_not_waived():
    """Changed content (the map's cell above the video's own tail: 1.2 here) keeps
    its rise: under k_peak x the cell's reading a dot is weak, support or not; above
    it and under the whole rise (x 1.3 more) it needs its other exposure."""
    k = DetectorConfig().k_peak
    runs = dim_run(exposures=2, cell=1.2, amplitude=8.0)
    weak = [r for r in runs if k <= r[1][0] < 1.2 * k]
    supported = [r for r in runs if 1.2 * k <= r[1][0] < 1.56 * k]
    assert weak and supported, [r[1] for r in runs]
    for hits, _, reasons, _ in weak:
        assert ONSET not in [h.onset_index for h in hits] and Reject.WEAK in reasons
    for hits, _, _, support in supported:
        assert support == [DetectorConfig().k_tail_support]
        assert [h.onset_index for h in hits] == [ONSET], hits


def test_while_the_light_guard_settles_such_a_dot_is_no_strong_onset():
    """The guard's look (a light switched on: the background distrusted) takes only
    onsets strong enough to need no other exposure; one under the raised k_peak
    needs its other exposure, so there it is no hit (it was, from one exposure)."""
    k = DetectorConfig()
    runs = dim_run(exposures=1, light_step=1.25, amplitude=8.0)
    zone = [r for r in runs if len(r[1]) == 1 and k.k_confirm <= r[1][0] < 1.3 * k.k_peak]
    assert len(zone) >= 2, [r[1] for r in runs]
    for hits, _, reasons, _ in zone:
        assert hits == [] and Reject.UNCONFIRMED in reasons, (hits, reasons)


@pytest.mark.parametrize("need", [2.0, 4.0])
def test_confirms_asks_for_the_light_it_is_told(need):
    det = SpotDetector(DetectorConfig())
    scene = SpotScene(noise_sd=2.0, seed=1)
    rng = np.random.default_rng(2)
    det.prime([_mjpg(finish(scene.background(i), 2.0, rng)) for i in range(15)])
    img = scene.background(15)
    add_gaussian_spot(img, 300.0, 200.0, 5.5, 1.3)  # a faint light: 2-4 sigmas at its centre
    d = det.process(Frame(_mjpg(finish(img, 2.0, rng)), 15, None, 0, 1 / FPS))
    _, g, filt = det._history[-1]
    seen = det._excess_sigmas(filt, g, 300.0, 200.0)
    assert 2.0 <= seen < 4.0, seen
    assert d.confirms(300.0, 200.0, need) == (need == 2.0)
    assert d.confirms(300.0, 200.0) is True  # k_support (2) unless told
