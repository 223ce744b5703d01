"""Condition differences as estimates with confidence intervals and effect sizes.

For each pair of conditions (a, b), the within-participant difference a - b
of a measure (e.g. ``motion_time_s``), by what the design allows:

- at least ``MIN_MIXED`` participants who did both: a linear mixed model
  over trials, ``value ~ condition + (1 | participant)`` (statsmodels
  MixedLM, REML), whose condition coefficient is the estimate, with its
  Wald 95 % interval; ``d`` is the estimate over the SD of a single trial
  (participant and residual variance together). Trials within a
  participant are not independent: the random intercept is what lets them
  all count without pretending they are. Below ``MIN_MIXED`` groups the
  participant variance is estimated from too few people to trust.
- ``MIN_PARTICIPANTS`` to ``MIN_MIXED - 1``: the participants' mean
  differences, their mean, its 95 % t interval over participants.
- fewer: too few participants to say anything about people (a paired test
  on n = 2 has 1 degree of freedom); the trial-level estimate is given
  instead: the difference of condition means within each participant,
  averaged, with a 95 % interval from resampling trials within participants
  (stratified bootstrap, seeded). It describes these participants only, and
  ``basis`` says so.

Whenever at least ``MIN_PARTICIPANTS`` did both, ``d_z`` (mean / SD of the
participants' mean differences) is given too.
"""

from __future__ import annotations

import warnings
from itertools import combinations

import numpy as np
import pandas as pd
from scipy import stats

MIN_PARTICIPANTS = 3
MIN_MIXED = 5
BOOTSTRAP = 2000
COLUMNS = ["a", "b", "n_participants", "n_trials", "estimate", "ci_low", "ci_high", "d_z", "d", "basis"]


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


def mixed_model(t: pd.DataFrame, a: str, b: str, value: str) -> dict:
    """Random-intercept model of ``value`` on condition (a against b) over the trials of both."""
    import statsmodels.formula.api as smf
    from statsmodels.tools.sm_exceptions import ConvergenceWarning

    rows = t[t["condition"].isin([a, b])].copy()
    rows["is_a"] = (rows["condition"] == a).astype(float)
    rows["y"] = rows[value].astype(float)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ConvergenceWarning)
        fit = smf.mixedlm("y ~ is_a", rows, groups=rows["participant"].astype(str)).fit(reml=True)
    est = float(fit.params["is_a"])
    lo, hi = (float(v) for v in fit.conf_int(alpha=0.05).loc["is_a"])
    var_p = float(fit.cov_re.iloc[0, 0]) if fit.cov_re.size else 0.0
    sd = float(np.sqrt(max(var_p, 0.0) + float(fit.scale)))
    note = "" if not any(issubclass(w.category, ConvergenceWarning) for w in caught) else "; did not fully converge"
    return {"estimate": est, "ci_low": lo, "ci_high": hi, "d": est / sd if sd > 0 else np.nan, "note": note}


def condition_differences(trials: pd.DataFrame, value: str, seed: int = 0) -> pd.DataFrame:
    """One row per condition pair: n participants and trials, estimate, 95 % CI, d_z and d (when n
    allows), and the basis of the interval."""
    t = trials.dropna(subset=[value])
    wide = t.pivot_table(index="participant", columns="condition", values=value, aggfunc="mean")
    rng = np.random.default_rng(seed)
    rows = []
    for a, b in combinations(sorted(wide.columns), 2):
        both = wide[[a, b]].dropna()
        n = len(both)
        if n == 0:
            continue
        mine = t[t["participant"].isin(both.index) & t["condition"].isin([a, b])]
        row = {"a": a, "b": b, "n_participants": n, "n_trials": len(mine), "d_z": np.nan, "d": np.nan}
        if n >= MIN_PARTICIPANTS:
            diff = (both[a] - both[b]).to_numpy()
            sd = float(diff.std(ddof=1))
            row["d_z"] = float(diff.mean()) / sd if sd > 0 else np.nan
        if n >= MIN_MIXED:
            m = mixed_model(mine, a, b, value)
            row.update({k: m[k] for k in ("estimate", "ci_low", "ci_high", "d")})
            row["basis"] = (f"mixed model over {len(mine)} trials of {n} participants ({value} ~ condition + "
                            f"(1 | participant), Wald interval){m['note']}")
        elif n >= MIN_PARTICIPANTS:
            diff = (both[a] - both[b]).to_numpy()
            est = float(diff.mean())
            half = float(stats.t.ppf(0.975, n - 1) * diff.std(ddof=1) / np.sqrt(n))
            row.update({"estimate": est, "ci_low": est - half, "ci_high": est + half,
                        "basis": f"participants' mean differences (t interval, {n - 1} df; "
                                 f"< {MIN_MIXED} participants for a mixed model)"})
        else:
            est, lo, hi = _trial_level(mine, a, b, value, rng)
            row.update({"estimate": est, "ci_low": lo, "ci_high": hi,
                        "basis": f"trials of these {n} participant(s) only (bootstrap); too few participants "
                                 f"(< {MIN_PARTICIPANTS}) for an inference about people"})
        rows.append(row)
    return pd.DataFrame(rows, columns=COLUMNS)
