"""sensors.order_stats gives numpy's median and percentile to the bit (the detector's decisions rest on them)."""

import numpy as np
import pytest

from sensors.order_stats import median, percentile


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_median_and_percentile_equal_numpy_bit_for_bit(dtype):
    rng = np.random.default_rng(5)
    for n in list(range(1, 40)) + [97, 150, 151, 400]:
        for _ in range(20):
            x = (rng.normal(0, 3, n) * rng.choice([1e-3, 1.0, 1e3])).astype(dtype)
            if rng.random() < 0.3:
                x = np.round(x)  # ties
            assert median(x) == np.median(x), (n, x)
            assert np.asarray(median(x)).dtype == np.median(x).dtype
            for q in (90, 10, 50, 99, 0, 100, 37.5):
                assert percentile(x, q) == np.percentile(x, q), (n, q, x)
                assert np.asarray(percentile(x, q)).dtype == np.asarray(np.percentile(x, q)).dtype


def test_does_not_reorder_its_input():
    x = np.array([3.0, 1.0, 2.0, 5.0], np.float32)
    median(x), percentile(x, 90)
    assert x.tolist() == [3.0, 1.0, 2.0, 5.0]
