"""sensors.components (and change_mask's upsampling) answer as the computations they replaced (the
detector's decisions must not move with its speed-ups): checked against those
computations, written out here, on random masks and windows."""

import cv2
import numpy as np
import pytest

from sensors.components import beside_large, label_window, maybe_beside, peak_ratios, search_windows


def _window(rng, h, w, fill):
    """A residual window with blobs and noise, its threshold, and the candidates (loc > exc)."""
    loc = rng.normal(0, 1.5, (h, w)).astype(np.float32)
    for _ in range(int(fill * h * w / 40)):
        y, x = rng.integers(0, h), rng.integers(0, w)
        loc[max(0, y - 2): y + 3, max(0, x - 2): x + 3] += rng.uniform(2, 12)
    if rng.random() < 0.5:  # a large structure: a bright band
        y = rng.integers(0, h)
        loc[y: y + 3, :] += 9.0
    exc = rng.uniform(3.0, 4.5, (h, w)).astype(np.float32)
    return loc, exc, cv2.compare(loc, exc, cv2.CMP_GT)


@pytest.mark.parametrize("seed", range(6))
def test_labels_and_peaks_as_computed_per_component(seed):
    rng = np.random.default_rng(seed)
    for _ in range(15):
        h, w = int(rng.integers(20, 200)), int(rng.integers(20, 260))
        loc, exc, cand = _window(rng, h, w, rng.choice([0.05, 0.3, 1.0]))
        found = label_window(loc, exc, cand, 3.0 / 4.5)
        n_ref, lab_ref, st_ref, _ = cv2.connectedComponentsWithStats(cv2.compare(loc, exc * (3.0 / 4.5), cv2.CMP_GT), connectivity=8)
        if found is None:
            assert n_ref <= 1 or not cand.any()
            continue
        n, labels, stats, seeds, pts = found
        assert n == n_ref and np.array_equal(labels, lab_ref) and np.array_equal(stats, st_ref)
        ref_seeds = np.bincount(labels[cand > 0], minlength=n)
        ref_seeds[0] = 0
        assert np.array_equal(seeds, ref_seeds)
        peaks = peak_ratios(loc, exc, labels, n, pts)
        for i in np.nonzero(seeds)[0]:
            x, y, bw, bh, _ = stats[i]
            own = labels[y: y + bh, x: x + bw] == i
            ref = float(np.max(np.where(own, loc[y: y + bh, x: x + bw] / exc[y: y + bh, x: x + bw], 0.0)))
            assert float(peaks[i]) == ref


@pytest.mark.parametrize("seed", range(6))
def test_beside_large_as_one_dilation_of_the_window(seed):
    rng = np.random.default_rng(100 + seed)
    g = 12
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1, 2 * g + 1))
    for _ in range(10):
        h, w = int(rng.integers(40, 300)), int(rng.integers(40, 300))
        loc, exc, cand = _window(rng, h, w, 0.5)
        n, labels, stats, _, _ = label_window(loc, exc, cand, 3.0 / 4.5) or (0, None, None, None, None)
        if n <= 2:
            continue
        big = np.nonzero((stats[:, 4] > 40) | (stats[:, 2] > 30))[0]
        big = big[big > 0]
        if not big.size:
            continue
        lut = np.zeros(n, np.uint8)
        lut[big] = 255
        near_ref = cv2.dilate(lut[labels], disc)
        maybe = maybe_beside(lut, labels, n, n, g)  # (n components: enough for the window pass)
        assert maybe is not None
        for i in range(1, n):
            x, y, bw, bh, _ = stats[i]
            ref = bool(near_ref[y: y + bh, x: x + bw][labels[y: y + bh, x: x + bw] == i].any())
            got = beside_large(lut, labels, i, (x, y, bw, bh), g)
            assert got == ref
            assert maybe[i] or not ref  # False from the square is sure


def test_search_windows_hold_every_candidate_with_its_margin_and_are_disjoint():
    rng = np.random.default_rng(7)
    for _ in range(200):
        cand = np.zeros((480, 640), np.uint8)
        for _ in range(int(rng.integers(1, 40))):
            cand[rng.integers(0, 480), rng.integers(0, 640)] = 255
        rects = search_windows(cand, cv2.countNonZero(cand), 20)
        covered = np.zeros_like(cand)
        for i, (x0, y0, x1, y1) in enumerate(rects):
            covered[y0:y1, x0:x1] += 1
            for a in rects[i + 1:]:
                assert not (x0 < a[2] and a[0] < x1 and y0 < a[3] and a[1] < y1)
        ys, xs = np.nonzero(cand)
        for x, y in zip(xs, ys):
            assert covered[max(0, y - 20): y + 21, max(0, x - 20): x + 21].all()


def test_change_mask_upsampling_is_nearest_neighbour_resize():
    from sensors.change_mask import _upsample

    rng = np.random.default_rng(11)
    for _ in range(100):
        h, w = int(rng.integers(1, 130)), int(rng.integers(1, 170))
        a = rng.integers(0, 256, (h, w)).astype(np.uint8)
        for st in (2, 4):
            assert np.array_equal(_upsample(a, st), cv2.resize(a, (w * st, h * st), interpolation=cv2.INTER_NEAREST))
