"""The spread the thresholds use (``sensors.spread``): a pixel's running estimate,
floored at its 5 x 5 neighbourhood's mean. Checked against Gaussian noise, whose
tail is known: with the raw per-pixel estimate the residual passes -4.5 of it
far more often than a Gaussian does (the estimate scatters, and low pixels
dominate the tail); with the pooled floor the rate is back near the Gaussian's."""

from math import erfc, sqrt

import cv2
import numpy as np

from sensors.detection import SpotDetector
from sensors.frames import Frame
from sensors.spread import POOL, PooledSpread, pooled_floor


def test_a_band_a_frame_gives_what_the_whole_frame_gives():
    var = np.random.default_rng(0).random((37, 50)).astype(np.float32)
    full = pooled_floor(var)
    ps = PooledSpread(bands=4)
    ps.refresh(np.zeros_like(var))  # learned earlier: every band must be replaced
    for _ in range(4):
        ps.refresh(var)
    for phase in range(4):
        assert np.allclose(ps.floor(var, slice(phase, None, 4)), full[phase::4], atol=1e-6)


def test_a_pixel_learned_low_takes_its_neighbourhoods_mean_and_a_high_one_keeps_its_own():
    var = np.ones((20, 20), np.float32)
    var[5, 5] = 0.2
    var[12, 12] = 4.0
    out = pooled_floor(var)
    assert out[5, 5] == np.float32((POOL * POOL - 1 + 0.2) / (POOL * POOL))
    assert out[12, 12] == 4.0
    assert out[0, 0] == 1.0


def test_pooled_spread_brings_the_noise_tail_back_to_the_gaussians():
    rng = np.random.default_rng(3)
    det = SpotDetector()
    shape = (240, 320)

    def noise():
        return np.clip(np.rint(80 + rng.normal(0, 2.0, shape)), 0, 255).astype(np.uint8)

    for i in range(160):  # the running estimate settles (every pixel ~40 updates)
        det.process(Frame(noise(), i, None, int(i * 33e6), 0.02))
    bg = det._bg
    raw, pooled, n = 0, 0, 0
    z2 = np.float32(4.5**2)
    for _ in range(60):
        r = cv2.boxFilter(noise(), cv2.CV_32F, (3, 3)) - bg.mean
        neg = r < 0
        raw += int(np.count_nonzero(neg & (r * r > z2 * bg.var)))
        pooled += int(np.count_nonzero(neg & (r * r > z2 * bg.var_eff)))
        n += r.size
    gauss = 0.5 * erfc(4.5 / sqrt(2))  # 3.4e-6
    # (counts are correlated over the 3x3 filter's span: a loose factor on the Gaussian)
    assert pooled / n < 4 * gauss, (pooled / n, gauss)
    assert raw / n > 3 * (pooled / n), (raw / n, pooled / n)
