"""The dark-side noise-tail meter, and a re-encoded video through `platform detect`'s path.

A video written once more (decoded MJPG re-encoded by a recorder) has a
heavier noise tail than the camera's own stream; the meter reads it off the
residual's negative side and raises the acceptance threshold. Checked
against analytic tails (Gaussian, Laplacian) and on a rendered room video
that is written to an MJPG AVI (compressed a second time) and scored.
"""

import os
from math import erfc, sqrt

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np
import pytest
from scipy.special import ndtri

from sensors import noise_tail
from sensors.commands.detect import detect_video
from sensors.noise_tail import NoiseTailMeter, dark_exceedances, factor_for
from sensors.pulse_scoring import score
from sensors.synthetic_room import RoomVideo


def test_factor_is_one_up_to_the_reference_rate_then_rises_to_its_cap():
    ref = noise_tail.REFERENCE_RATE
    assert factor_for(0.0) == factor_for(ref) == factor_for(float("nan")) == 1.0
    rates = [2 * ref, 5 * ref, 20 * ref, 100 * ref]
    f = [factor_for(r) for r in rates]
    assert all(1.0 < a < b for a, b in zip(f, f[1:])), f
    # the ratio of the Gaussian levels with the two tail probabilities
    assert f[0] == pytest.approx(ndtri(1 - ref) / ndtri(1 - 2 * ref), rel=1e-12)
    assert factor_for(0.3) == noise_tail.MAX_FACTOR


def _feed(draw, frames=30, shape=(480, 640), sd=0.7, seed=0):
    rng = np.random.default_rng(seed)
    m = NoiseTailMeter()
    var = np.full(shape, sd * sd, np.float32)
    for _ in range(frames):
        m.add(dark_exceedances(draw(rng, shape, sd).astype(np.float32), var))
    return m


def test_gaussian_noise_reads_its_own_tail_and_keeps_the_thresholds():
    m = _feed(lambda rng, shape, sd: rng.normal(0.0, sd, shape))
    expected = 0.5 * erfc(noise_tail.Z / sqrt(2))  # 3.2e-5 below -4 sigma
    assert m.samples >= noise_tail.MIN_SAMPLES
    assert m.rate < 5 * expected  # (a count of ~2 in 576k samples)
    assert m.factor == 1.0


def test_laplacian_noise_of_the_same_spread_reads_its_analytic_tail_and_raises_them():
    # Laplace(b) has sd b*sqrt(2) and P(x < -z sd) = exp(-z sqrt(2)) / 2: 1.7e-3 at 4 sd
    m = _feed(lambda rng, shape, sd: rng.laplace(0.0, sd / np.sqrt(2), shape))
    expected = 0.5 * np.exp(-noise_tail.Z * np.sqrt(2))
    assert m.rate == pytest.approx(expected, rel=0.1)
    assert m.factor == pytest.approx(factor_for(expected), rel=0.02)
    assert 1.15 < m.factor <= noise_tail.MAX_FACTOR


def test_bright_side_alone_does_not_move_the_meter():
    # laser light (only positive) in every frame: the dark side stays Gaussian
    def draw(rng, shape, sd):
        x = rng.normal(0.0, sd, shape)
        x[::7, ::5] += 40.0
        return x

    assert _feed(draw).factor == 1.0


def test_a_re_encoded_plain_room_video_through_platform_detect(tmp_path):
    """The frames as an MJPG camera delivers them, written to an AVI by OpenCV (so
    compressed a second time), read back and detected as `platform detect` does.
    Measured (seed 2): factor 1.15, recall 0.995, precision 0.995; without the
    meter precision was 0.92 on such a video (seed 31: 18 noise blobs)."""
    video = RoomVideo("plain", 2)
    path = video.write_video(tmp_path / "plain_reencoded.avi")
    noise = {}
    rows = detect_video(path, noise=noise)
    sc = score(video.truth, [(r["frame"], r["x"], r["y"]) for r in rows])
    assert noise["rate"] > 3 * noise_tail.REFERENCE_RATE and noise["factor"] > 1.08, noise  # the meter saw it
    assert len(video.truth) >= 195
    assert sc.recall >= 0.975 and sc.precision >= 0.975, sc.line()
    assert sc.median_error_px <= 0.5, sc.line()


def test_a_video_written_by_opencvs_mjpg_writer_through_platform_detect(tmp_path):
    """What a lab gets from cv2.VideoWriter("MJPG"): frames rendered without the
    camera's own compression (recoil streaks, dim pulses, upside down) and written
    once by OpenCV, which compresses hard (decoded noise 0.8 grey levels where 2
    went in, quantised to +-1 level; JPEG rings round every dot). Measured (seed
    7): recall 0.974, precision 0.979; before the ring tests allowed for that
    (a spread floor of 0.5 level, ringing scaled with the compression)
    recall was 0.864 on such a video (seed 43: 27 misses, most 'local_change')."""
    video = RoomVideo("upside_down", 7, jpeg_quality=100)
    path = video.write_video(tmp_path / "written_once.avi")
    rows = detect_video(path)
    sc = score(video.truth, [(r["frame"], r["x"], r["y"]) for r in rows])
    assert len(video.truth) >= 195
    assert sc.recall >= 0.95 and sc.precision >= 0.95, sc.line()
    assert sc.median_error_px <= 0.5, sc.line()


def _map_after(frames, inflate_cells=(), factor_sd=1.6, seed=1, everywhere=1.0, meter=None):
    """A NoiseTailMap fed Gaussian residuals of a known spread, some cells noisier than learned
    (and all of them ``everywhere`` x; ``meter``, if given, reads the same frames)."""
    from sensors.noise_tail import NoiseTailMap

    rng = np.random.default_rng(seed)
    m = NoiseTailMap()
    sd = 0.7
    var = np.full((480, 640), sd * sd, np.float32)
    scale = np.full((480, 640), everywhere, np.float32)
    for i, j in inflate_cells:  # 60 x 80 px cells
        scale[i * 60:(i + 1) * 60, j * 80:(j + 1) * 80] = factor_sd * everywhere
    for _ in range(frames):
        below = dark_exceedances((rng.normal(0.0, sd, (480, 640)) * scale).astype(np.float32), var)
        m.add(below)
        if meter is not None:
            meter.add(below)
    return m


def test_map_stays_at_one_where_the_learned_spread_is_right():
    m = _map_after(120)
    assert m.factors.shape == (8, 8)
    assert np.all(m.factors == 1.0)  # the Poisson lower bound: chance counts raise nothing


def test_map_raises_only_the_cells_whose_noise_outgrew_the_learned_spread():
    # a 1.6x spread is what changed content did in a busy room (rate 3.4e-3 below -4.5 learned sigmas)
    m = _map_after(40, inflate_cells=[(2, 3), (5, 6)])
    hot = np.zeros((8, 8), bool)
    hot[2, 3] = hot[5, 6] = True
    assert np.all(m.factors[~hot] == 1.0)
    assert np.all(m.factors[hot] == noise_tail.MAX_FACTOR)
    assert m.factor_at(3 * 80 + 10, 2 * 60 + 10) == noise_tail.MAX_FACTOR
    assert m.factor_at(10, 10) == 1.0
    assert m.factor_at(-5, 10_000) == 1.0  # off the frame: the nearest cell


def test_map_forgets_once_the_spread_is_learned_again():
    from sensors.noise_tail import MAP_FRAMES

    m = _map_after(40, inflate_cells=[(0, 0)])
    assert m.factors[0, 0] > 1.0
    rng = np.random.default_rng(5)
    var = np.full((480, 640), 0.49, np.float32)
    for _ in range(int(6 * MAP_FRAMES)):
        m.add(dark_exceedances(rng.normal(0.0, 0.7, (480, 640)).astype(np.float32), var))
    assert m.factors[0, 0] == 1.0


def test_map_measures_a_cell_against_the_videos_own_tail():
    """A hard-compressed video's tail reaches further everywhere; the meter has
    raised the thresholds for that, so a cell rises beyond only where its own tail
    outgrows the video's (changed content), not once more everywhere."""
    meter = NoiseTailMeter()
    m = _map_after(40, inflate_cells=[(2, 3)], everywhere=1.25, meter=meter)
    assert meter.factor > 1.1  # the whole video's tail
    assert (m.factors > 1.0).mean() > 0.9  # against the camera's reference nearly every cell reads it again
    m.reference = meter.rate
    hot = np.zeros((8, 8), bool)
    hot[2, 3] = True
    assert np.all(m.factors[~hot] == 1.0)
    assert m.factors[2, 3] > 1.2
    m.reference = 0.0  # never below the camera's reference
    assert m.reference == noise_tail.REFERENCE_RATE
