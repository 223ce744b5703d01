"""Strategy figures and the terminal table: no NaN warnings from censored trials; the table fits 80 columns."""

from __future__ import annotations

import io
import warnings

import numpy as np

from motorlab_analysis.strategy.figures import last_splits, plot_completion, plot_outcome_map
from motorlab_analysis.strategy.scenario import scenario
from motorlab_analysis.strategy.study import run_study


def test_last_splits_of_unfinished_trials_are_nan_without_a_warning():
    inf = np.inf
    hits = np.array([[0.0, 0.5, 0.9, 1.4, 2.0], [0.0, 0.5, inf, inf, inf], [0.0, inf, inf, inf, inf]])
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        s4, s5 = last_splits(hits)
    np.testing.assert_allclose(s4, [0.5, np.nan, np.nan])
    np.testing.assert_allclose(s5, [0.6, np.nan, np.nan])


def test_figures_of_a_study_with_time_outs_raise_no_runtime_warning(tmp_path):
    # A 2.4 s time-out leaves many trials unfinished (their hit times inf, completion NaN).
    res = run_study(scenario(timeout_s=2.4), 60, seed=2, policy_names=["4,3,2,1,5", "4,5,3,2,1"])
    assert 0 < res.table["timeout_rate"].max() and res.table["timeout_rate"].min() < 1
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        plot_completion(res, str(tmp_path / "c.png"))
        plot_outcome_map(res, str(tmp_path / "m.png"))
    assert (tmp_path / "m.png").stat().st_size > 10_000


def test_the_terminal_table_fits_80_columns_with_every_policy_name_whole():
    from rich.console import Console

    from motorlab_analysis.commands.strategy import _terminal_table
    from motorlab_analysis.strategy import policies

    names = policies.all_policies()
    import pandas as pd

    rows = [{"rank": i + 1, "policy": n, "completion_mean_s": 12.345, "completion_ci95_s": 0.123, "completion_p90_s": 14.567,
             "miss_per_shot": 0.456, "spin_over_rate": 0.123, "timeout_rate": 1.0, "spread_theta1_rad": 3.141}
            for i, n in enumerate(names)]
    buf = io.StringIO()
    Console(file=buf, width=80, force_terminal=False).print(_terminal_table(pd.DataFrame(rows), "10000 shooters per policy, seed 0"))
    lines = buf.getvalue().splitlines()
    assert max(len(ln) for ln in lines) <= 80, "\n".join(lines)
    text = buf.getvalue()
    assert "…" not in text
    for n in names:
        assert n in text  # no policy name truncated or wrapped
    assert text.count("12.345") == len(names) and text.count("3.141") == len(names)
