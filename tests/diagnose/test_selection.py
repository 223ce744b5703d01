"""Selection rules that need no simulation: folds, and when an extension earns its parameters."""

import numpy as np
import pytest

from motorlab.errors import BadInput
from motorlab_analysis.diagnose.fitting import soft_l1, wrap
from motorlab_analysis.diagnose.pipeline import REL_MARGIN, Candidate, earns_parameters, make_folds


def _cand(name, per_trial, n_params=1):
    per = np.asarray(per_trial, float)
    return Candidate(name, n_params, {}, float(np.sqrt(np.mean(per**2))), {}, [], heldout_rms_by_trial=list(per))


def test_folds_cover_every_trial_once():
    for n in (2, 3, 10, 11, 23):
        folds, kind = make_folds(n)
        assert sorted(np.concatenate(folds).tolist()) == list(range(n))
        assert kind == ("leave-one-trial-out" if n <= 10 else "5-fold")
    with pytest.raises(BadInput):
        make_folds(1)


def test_one_lucky_chaotic_trial_does_not_earn_parameters():
    base = _cand("none", [0.010, 0.010, 0.010, 0.040], 0)
    lucky = _cand("x", [0.0101, 0.0100, 0.0102, 0.020])  # pooled RMS much better, but only on one trial
    assert lucky.heldout_rms < (1 - REL_MARGIN) * base.heldout_rms
    assert not earns_parameters(lucky, base)
    real = _cand("y", [0.008, 0.0085, 0.008, 0.030])
    assert earns_parameters(real, base)
    tiny = _cand("z", [0.0099, 0.0099, 0.0099, 0.0396])  # 1 % better everywhere: inside the margin
    assert not earns_parameters(tiny, base)


def test_residual_wrap_and_loss():
    r = np.array([0.1, 2 * np.pi + 0.1, -2 * np.pi - 0.1, np.pi - 0.01])
    assert np.allclose(wrap(r, 2 * np.pi), [0.1, 0.1, -0.1, np.pi - 0.01])
    s = 0.03
    small, big = soft_l1(np.array([1e-3]), s)[0], soft_l1(np.array([10.0]), s)[0]
    assert small == pytest.approx(1e-6, rel=1e-3)  # quadratic near zero
    assert big == pytest.approx(2 * s * 10.0, rel=0.01)  # linear far out
