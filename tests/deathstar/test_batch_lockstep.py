"""The vectorised lockstep batch path (polynomial sin/cos, blocks of trials) against
the one-trial-per-iteration libm path and libm itself: same results to round-off."""

import math

import numpy as np
import pytest

from deathstar import compiled
from deathstar import dynamics as D

pytestmark = pytest.mark.skipif(not D.HAVE_NUMBA, reason="numba not installed")

SHOTS = [(-0.1, 4), (0.38, 1), (0.8, 5), (1.27, 2), (1.71, 3)]


def _ulps(a, b):
    return np.abs(a - b) / np.spacing(np.maximum(np.abs(a), np.abs(b)))


def test_polynomial_sincos_matches_libm_to_two_ulp():
    rng = np.random.default_rng(1)
    xs = np.concatenate([np.linspace(-20.0, 20.0, 40001), rng.uniform(-1e5, 1e5, 20000), [0.0, -0.0, 1e-300, math.pi, -math.pi / 2]])
    got = np.array([compiled.sincos_c(float(x)) for x in xs])
    want = np.stack([np.sin(xs), np.cos(xs)], axis=1)
    big = np.abs(want) > 1e-3  # near a zero, compare absolutely (relative ulps blow up)
    assert _ulps(got[big], want[big]).max() <= 2.0
    assert np.abs(got - want).max() <= 4e-16
    s, c = compiled.sincos_c(float("nan"))
    assert math.isnan(s) and math.isnan(c)


def _compare(n, ramp, **params):
    rng = np.random.default_rng(n)
    dep = np.tile(D.departure_times(SHOTS, 0.1), (n, 1))
    dep[:, [0, 1, 2, 4]] += rng.uniform(-0.05, 0.05, (n, 4))
    dep[::7, 2] = np.inf  # some plates never shot
    sched = D.PlateSchedule(dep, np.full(n, ramp))
    p = D.StarParams(**params).broadcast(n)
    x = np.tile(D.REST_STATE, (n, 1))
    x[:, 1] = rng.uniform(-3, 3, n)  # spin the star: angles leave [-pi, pi]
    t_out = np.sort(np.concatenate([np.linspace(0, 3, 181), rng.uniform(0, 3, 50), dep[1, :3]]))
    fast, _ = compiled.simulate_compiled(t_out, sched, p, x, 0, 1 / 240, lockstep=True)
    slow, _ = compiled.simulate_compiled(t_out, sched, p, x, 0, 1 / 240, lockstep=False)
    return fast, slow


@pytest.mark.parametrize(
    "n, ramp, params",
    [(70, 0.0, {}), (9, 0.05, {"arm_mass": 3.0}), (67, 0.0, {"tau_c1": 0.3, "tau_c2": 0.2})],
)
def test_lockstep_batch_equals_per_trial_path(n, ramp, params):
    fast, slow = _compare(n, ramp, **params)
    assert np.isfinite(fast).all()
    assert np.abs(fast - slow).max() < 1e-12


def test_lockstep_batch_marks_only_the_diverging_trial():
    n = 8
    sched = D.PlateSchedule(np.tile(D.departure_times(SHOTS, 0.1), (n, 1)), np.zeros(n))
    x0 = np.tile(D.REST_STATE, (n, 1))
    x0[3, 3] = 1e200  # its squared rate overflows: that trial's state becomes non-finite
    t_out = np.linspace(0, 2, 21)
    out = D.simulate(t_out, sched, D.StarParams(), x0=x0, backend="compiled", on_diverge="nan")
    ref = D.simulate(t_out, sched, D.StarParams(), backend="numpy")
    assert np.isnan(out[3, 1:]).all()
    keep = np.arange(n) != 3
    assert np.abs(out[keep] - ref[keep]).max() < 1e-12
    with pytest.raises(D.Diverged):
        D.simulate(t_out, sched, D.StarParams(), x0=x0, backend="compiled")
