"""The JPEG block grid, read from a video's own noise, and the speck test that uses it.

OpenCV's MJPG writer compresses hard: a dim spot whose brightest pixel lies on
the first row of an 8x8 block can lose, quantised away, all it had in the block
above, and then stands above its 3x3 mean like a hot pixel. The grid is found
from the noise (edges jump more than block interiors) and the speck test also
asks the neighbours within the block. Checked on a spot profile as the writer
left it (upside-down room video, seed 48, frame 652) and on hot pixels through
the same writer, which must still be specks.
"""

import copy
import math

import cv2
import numpy as np
import pytest

from sensors.block_grid import block_phase, block_span
from sensors.detection import SpotDetector
from sensors.detection_types import DetectorConfig, Reject
from sensors.frames import Frame

H, W = 480, 640

# A dim pulse (12 grey levels, PSF sigma ~1.5 px) as OpenCV's writer left it: its
# brightest pixel on a block's first row, the block above quantised to nothing
WRITTEN_SPOT = np.array([
    [1, 5, 9, 11, 4, 3, 1],
    [1, 4, 8, 10, 3, 2, 1],
    [1, 3, 6, 8, 3, 2, 1],
    [0, 2, 4, 6, 2, 2, 0],
    [0, 1, 2, 3, 2, 1, 0],
], np.float32)


def _noise(n, seed=0, sd=2.0):
    rng = np.random.default_rng(seed)
    return [np.clip(60 + rng.normal(0, sd, (H, W)) + 0.5, 0, 255).astype(np.uint8) for _ in range(n)]


def _jpeg(img, q):
    return cv2.imdecode(cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, q])[1], cv2.IMREAD_GRAYSCALE)


def _through_writer(frames, path):
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30, (W, H), False)
    assert w.isOpened()
    for im in frames:
        w.write(im)
    w.release()
    cap, out = cv2.VideoCapture(str(path)), []
    while True:
        ok, im = cap.read()
        if not ok:
            return out
        out.append(cv2.cvtColor(im, cv2.COLOR_BGR2GRAY) if im.ndim == 3 else im)


def _diff(a, b):
    return a.astype(np.float32) - b.astype(np.float32)


def test_grid_is_found_in_jpeg_noise_where_it_lies_and_not_in_raw_noise(tmp_path):
    raw = _noise(2)
    assert block_phase(_diff(raw[1], raw[0])) is None  # white sensor noise: no blocks
    assert block_phase(_diff(raw[0], raw[0])) is None  # a repeated frame: nothing to read
    for q in (90, 75):
        a, b = (_jpeg(im, q) for im in raw)
        assert block_phase(_diff(b, a)) == (0, 0)
        # cropped after decoding by 3 columns and 2 rows: blocks begin at 5 and 6
        assert block_phase(_diff(b, a)[2:, 3:]) == (5, 6)
        # scaled after decoding (blocks 16 or 12 px apart): no 8 px grid
        up = [cv2.resize(im, None, fx=f, fy=f, interpolation=cv2.INTER_LINEAR)[:480, :640] for im, f in ((a, 2.0), (b, 2.0))]
        assert block_phase(_diff(up[1], up[0])) is None
        up = [cv2.resize(im, None, fx=1.5, fy=1.5, interpolation=cv2.INTER_LINEAR)[:480, :640] for im in (a, b)]
        assert block_phase(_diff(up[1], up[0])) is None
    a, b = _through_writer(raw, tmp_path / "noise.avi")
    assert block_phase(_diff(b, a)) == (0, 0)
    assert block_phase(_diff(b, a)[::-1, ::-1]) == (0, 0)  # upside down: 640 x 480 are whole blocks


def test_block_span():
    assert block_span(0, 0) == (0, 8)
    assert block_span(0, 15) == (8, 16)
    assert block_span(5, 4) == (-3, 5)
    assert block_span(5, 5) == (5, 13)


def _detect_pasted(dec, patches, blocks_known=True):
    """Paste ``patches`` (name -> 2-D array) at block-aligned places into the last
    decoded frames; what the detector says of each."""
    det0 = SpotDetector(DetectorConfig())
    det0.prime(dec[:15])
    assert det0._blocks == (0, 0)
    verdicts = []
    for t in range(15, len(dec)):
        img = dec[t].astype(np.float32)
        places = []
        for k in range(30):
            x0, y0 = 40 + 80 * (k % 7) + 3, 48 + 80 * (k // 7)  # y0: a block's first row
            img[y0:y0 + patches.shape[0], x0:x0 + patches.shape[1]] += patches
            places.append((x0 + patches.shape[1] // 2, y0 + 1.4))
        det = copy.deepcopy(det0)
        if not blocks_known:
            det._blocks = None
        d = det.process(Frame(np.clip(img, 0, 255).astype(np.uint8), t, None, 0))
        for x, y in places:
            if any(math.hypot(s.x - x, s.y - y) < 3 for s in d):
                verdicts.append("spot")
            else:
                verdicts.append(next((c.reason for c in d.rejected if math.hypot(c.x - x, c.y - y) < 3), "none"))
    return verdicts


@pytest.fixture(scope="module")
def written_noise(tmp_path_factory):
    return _through_writer(_noise(18), tmp_path_factory.mktemp("w") / "noise.avi")


def test_a_spot_cut_at_a_block_edge_by_the_writer_is_a_spot(written_noise):
    seen = _detect_pasted(written_noise, WRITTEN_SPOT)
    assert seen.count("spot") == len(seen) == 90, seen
    # without the grid most of them were turned down as specks (110 of 150 measured)
    blind = _detect_pasted(written_noise, WRITTEN_SPOT, blocks_known=False)
    assert blind.count(Reject.SPECK) > len(blind) / 2, blind


def test_hot_pixels_through_the_writer_are_still_specks(tmp_path):
    rng = np.random.default_rng(4)
    frames = _noise(18, seed=4)
    places = []
    for t in range(15, 18):
        ps = []
        for k in range(30):
            x, y = 40 + 80 * (k % 7) + int(rng.integers(0, 8)), 48 + 80 * (k // 7) + int(rng.integers(0, 8))
            frames[t][y, x] = min(255, int(frames[t][y, x]) + int(rng.uniform(40, 90)))
            ps.append((x, y))
        places.append(ps)
    dec = _through_writer(frames, tmp_path / "specks.avi")
    verdicts = {}
    for blocks_known in (True, False):
        det = SpotDetector(DetectorConfig())
        det.prime(dec[:15])
        assert det._blocks == (0, 0)
        if not blocks_known:
            det._blocks = None
        seen = []
        for t in range(15, 18):
            d = det.process(Frame(dec[t], t, None, 0))
            for x, y in places[t - 15]:
                if any(math.hypot(s.x - x, s.y - y) < 3 for s in d):
                    seen.append("spot")
                else:
                    seen.append(next((c.reason for c in d.rejected if math.hypot(c.x - x, c.y - y) < 3), "none"))
        verdicts[blocks_known] = seen
    # the grid lets no hot pixel through that the 3x3 test alone stopped (measured:
    # 75 specks and 14 in changed regions of 90 either way, none accepted)
    assert verdicts[True].count("spot") <= verdicts[False].count("spot") + 1, verdicts
    assert verdicts[True].count("spot") <= 2 and verdicts[True].count(Reject.SPECK) >= 60, verdicts[True]
