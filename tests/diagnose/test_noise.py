"""Model-free noise level and outlier flags against synthetic ground truth, at 23.976 to 240 fps."""

import numpy as np
import pytest

from motorlab_analysis.diagnose import noise
from motorlab_analysis.measured_data import read_dataset
from motorlab_analysis.synthetic_datasets import make_dataset


@pytest.mark.parametrize("fps", [24000 / 1001, 60.0, 240.0])
def test_flags_exactly_the_gross_outliers(tmp_path, fps):
    truth = make_dataset(tmp_path / "ds", cause="none", seed=5, n_trials=2, duration_s=4.0, fps=fps, noise_rad=0.008, outlier_fraction=0.02, gap_fraction=0.02)
    ds = read_dataset(tmp_path / "ds")
    est = noise.estimate([t.t for t in ds.trials], [t.angles for t in ds.trials], (2 * np.pi, 2 * np.pi))
    assert est.sigma == pytest.approx(0.008, rel=0.12)
    for tr, m in zip(ds.trials, est.masks):
        fin = np.isfinite(tr.angles)
        truly = np.zeros_like(fin)
        truly[truth["outlier_rows"][tr.name]] = True  # offsets of 0.15-0.8 rad on both angles
        truly &= fin
        flagged = fin & ~m
        assert truly.sum() > 0
        assert np.all(flagged[truly])  # every gross outlier found
        assert (flagged & ~truly).sum() <= 0.003 * fin.sum()  # and (almost) nothing else


def test_outliers_at_the_ends_of_a_record_are_found(tmp_path):
    make_dataset(tmp_path / "ds", cause="coulomb_friction", seed=6, n_trials=1, duration_s=3.0, fps=30.0, noise_rad=0.01)
    tr = read_dataset(tmp_path / "ds").trials[0]
    y = tr.angles.copy()
    y[0, 0] += 0.3
    y[-1, 1] -= 0.25
    y[-2, 0] += 0.2
    est = noise.estimate([tr.t], [y], (2 * np.pi, 2 * np.pi))
    m = est.masks[0]
    assert not m[0, 0] and not m[-1, 1] and not m[-2, 0]
    assert (~m).sum() == 3
