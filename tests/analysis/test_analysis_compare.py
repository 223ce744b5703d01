"""Condition differences against synthetic data with a known effect."""

import numpy as np
import pandas as pd
import pytest

from motorlab_analysis.compare import MIN_MIXED, MIN_PARTICIPANTS, condition_differences


def synthetic(n_participants: int, effect: float, trials: int = 8, seed: int = 1) -> pd.DataFrame:
    """slow = fast + effect, each participant with their own baseline; trial noise SD 0.2 s."""
    rng = np.random.default_rng(seed)
    rows = []
    for p in range(n_participants):
        base = 2.0 + rng.normal(0, 0.5)
        for c, shift in (("fast", 0.0), ("slow", effect)):
            for _ in range(trials):
                rows.append({"participant": f"P{p:02d}", "condition": c, "motion_time_s": base + shift + rng.normal(0, 0.2)})
    return pd.DataFrame(rows)


def test_many_participants_get_a_mixed_model_whose_interval_covers_the_true_effect_at_its_rate():
    covered, ds = 0, []
    for seed in range(60):
        d = condition_differences(synthetic(12, 0.3, seed=seed), "motion_time_s").iloc[0]
        assert (d["a"], d["b"], d["n_participants"], d["n_trials"]) == ("fast", "slow", 12, 192)
        assert "mixed model" in d["basis"]
        covered += d["ci_low"] <= -0.3 <= d["ci_high"]
        ds.append(d["d"])
    # ~95 % of 60 intervals: 57 expected; below 51 (binomial p < 0.005) the interval is too narrow
    assert 51 <= covered <= 60
    # d = effect / SD of one trial: -0.3 / sqrt(0.5^2 + 0.2^2) = -0.557
    assert np.mean(ds) == pytest.approx(-0.3 / np.hypot(0.5, 0.2), abs=0.12)


def test_three_to_four_participants_give_a_t_interval_over_participants():
    covered = 0
    for seed in range(40):
        d = condition_differences(synthetic(MIN_MIXED - 1, 0.3, seed=seed), "motion_time_s").iloc[0]
        assert "t interval, 3 df" in d["basis"] and np.isnan(d["d"])
        covered += d["ci_low"] <= -0.3 <= d["ci_high"]
    assert 34 <= covered <= 40  # ~95 % of 40 intervals


def test_effect_size_is_the_mean_over_the_sd_of_the_participant_differences():
    t = synthetic(6, 0.5, seed=3)
    d = condition_differences(t, "motion_time_s").iloc[0]
    means = t.groupby(["participant", "condition"])["motion_time_s"].mean().unstack()
    diff = means["fast"] - means["slow"]
    assert d["estimate"] == pytest.approx(diff.mean()) and d["d_z"] == pytest.approx(diff.mean() / diff.std(ddof=1))


def test_two_participants_get_a_trial_level_estimate_and_are_told_why():
    t = synthetic(MIN_PARTICIPANTS - 1, 0.4, trials=30, seed=5)
    d = condition_differences(t, "motion_time_s").iloc[0]
    assert d["n_participants"] == 2 and np.isnan(d["d_z"]) and "too few participants" in d["basis"]
    assert d["ci_low"] < d["estimate"] < d["ci_high"] and d["ci_low"] <= -0.4 <= d["ci_high"]
