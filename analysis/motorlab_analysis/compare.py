"""Condition differences as estimates with confidence intervals and effect sizes.

For each pair of conditions, the within-participant difference of a measure
(e.g. ``motion_time_s``):

- with at least ``MIN_PARTICIPANTS`` participants who did both: the mean of
  the participants' mean differences, its 95 % t interval over
  participants, and Cohen's d_z (mean / SD of the differences). This is the
  inference about people.
- with fewer: too few participants to say anything about people (a paired
  test on n = 2 has 1 degree of freedom); the trial-level estimate is given
  instead: the difference of condition means within each participant,
  averaged, with a 95 % interval from resampling trials within participants
  (stratified bootstrap, seeded). It describes these participants only, and
  ``basis`` says so.
"""

from __future__ import annotations

from itertools import combinations

import numpy as np
import pandas as pd
from scipy import stats

MIN_PARTICIPANTS = 3
BOOTSTRAP = 2000


def _trial_level(t: pd.DataFrame, a: str, b: str, value: str, rng: np.random.Generator) -> tuple[float, float, float]:
    """Mean over participants of (mean of a - mean of b), and its stratified-bootstrap 95 % interval."""
    groups = [(g[g["condition"] == a][value].to_numpy(), g[g["condition"] == b][value].to_numpy())
              for _, g in t.groupby("participant")]
    groups = [(x, y) for x, y in groups if len(x) and len(y)]
    est = float(np.mean([x.mean() - y.mean() for x, y in groups]))
    boots = np.empty(BOOTSTRAP)
    for k in range(BOOTSTRAP):
        boots[k] = np.mean([rng.choice(x, len(x)).mean() - rng.choice(y, len(y)).mean() for x, y in groups])
    lo, hi = np.percentile(boots, [2.5, 97.5])
    return est, float(lo), float(hi)


def condition_differences(trials: pd.DataFrame, value: str, seed: int = 0) -> pd.DataFrame:
    """One row per condition pair: n participants, estimate, 95 % CI, d_z (when n allows), basis."""
    t = trials.dropna(subset=[value])
    wide = t.pivot_table(index="participant", columns="condition", values=value, aggfunc="mean")
    rng = np.random.default_rng(seed)
    rows = []
    for a, b in combinations(sorted(wide.columns), 2):
        both = wide[[a, b]].dropna()
        n = len(both)
        if n == 0:
            continue
        if n >= MIN_PARTICIPANTS:
            d = (both[a] - both[b]).to_numpy()
            est, sd = float(d.mean()), float(d.std(ddof=1))
            half = float(stats.t.ppf(0.975, n - 1) * sd / np.sqrt(n))
            rows.append({"a": a, "b": b, "n_participants": n, "estimate": est, "ci_low": est - half,
                         "ci_high": est + half, "d_z": est / sd if sd > 0 else np.nan,
                         "basis": f"participants (t interval, {n - 1} df)"})
        else:
            est, lo, hi = _trial_level(t[t["participant"].isin(both.index)], a, b, value, rng)
            rows.append({"a": a, "b": b, "n_participants": n, "estimate": est, "ci_low": lo, "ci_high": hi,
                         "d_z": np.nan,
                         "basis": f"trials of these {n} participant(s) only (bootstrap); too few participants "
                                  f"(< {MIN_PARTICIPANTS}) for an inference about people"})
    return pd.DataFrame(rows, columns=["a", "b", "n_participants", "estimate", "ci_low", "ci_high", "d_z", "basis"])
