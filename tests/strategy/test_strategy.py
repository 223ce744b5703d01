"""`platform strategy`: the ranked table, checked against an independent per-trial engagement.

The independent truth is tests/strategy/bruteforce.py: the simulated rig's
own SyntheticShooter against the real-time DeathStarTarget, one trial at a
time with the per-trial integrator. Its smaller sample must reach the same
conclusion: the same order of the policies' mean completion times, and each
policy's mean and miss rate within the combined confidence interval.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pandas as pd
import pytest

from bruteforce import brute_trial
from motorlab import cli
from motorlab_analysis.strategy import policies
from motorlab_analysis.strategy.scenario import scenario
from motorlab_analysis.strategy.study import TABLE_COLUMNS, run_study

os.environ.setdefault("MPLBACKEND", "Agg")

# The best and the worst fixed order of a 300-shooter pilot run, and the rig's own adaptive rule between them.
POLICIES = ["4,3,2,1,5", "highest_first", "4,5,3,2,1"]
BATCH_SHOOTERS = 600
BRUTE_SHOOTERS = 25
Z99 = 2.576


@pytest.fixture(scope="module")
def study():
    return run_study(scenario(), BATCH_SHOOTERS, seed=7, policy_names=POLICIES)


def test_the_table_is_ranked_by_mean_completion(study):
    df = study.table
    assert list(df.columns) == list(TABLE_COLUMNS)
    assert {"policy", "trials", "completion_mean_s", "completion_p90_s", "miss_per_shot", "spin_over_rate"} <= set(df.columns)
    assert list(df["rank"]) == [1, 2, 3]
    assert df["completion_mean_s"].is_monotonic_increasing
    assert (df["trials"] == BATCH_SHOOTERS).all()
    for row in df.itertuples():
        r = study.per_policy[row.policy]
        done = r.status == 0
        assert row.completion_mean_s == pytest.approx(np.mean(r.completion_s[done]))
        assert row.miss_per_shot == pytest.approx(r.misses.sum() / r.shots.sum())
        assert (r.shots >= 5).all() and (r.shots[done] - r.misses[done] == 5).all()  # five hits, every miss counted


def test_a_brute_force_engagement_reaches_the_same_ranking(study):
    batch = study.table.set_index("policy")
    brute = {}
    for p in POLICIES:
        runs = [brute_trial(study.scenario, p, seed) for seed in range(BRUTE_SHOOTERS)]
        c = np.array([r[0] for r in runs])
        c = c[np.isfinite(c)]
        brute[p] = (c.mean(), c.std(ddof=1) / math.sqrt(c.size), sum(r[2] for r in runs), sum(r[1] for r in runs))
    assert sorted(POLICIES, key=lambda p: brute[p][0]) == list(batch.index)  # the same conclusion
    for p in POLICIES:
        mean, se, misses, shots = brute[p]
        b = batch.loc[p]
        se_b = b.completion_ci95_s / 1.96
        assert abs(mean - b.completion_mean_s) <= Z99 * math.hypot(se, se_b), (p, mean, b.completion_mean_s)
        q = b.miss_per_shot
        assert abs(misses / shots - q) <= Z99 * math.sqrt(max(q * (1 - q), 1e-4) / shots) + 1e-9, (p, misses / shots, q)


def test_the_rules_allow_plate_four_first_then_24_orders():
    names = policies.all_policies()
    fixed = [n for n in names if n not in policies.ADAPTIVE]
    assert len(fixed) == 24 and len(set(fixed)) == 24
    assert all(n.startswith("4,") and sorted(n.split(",")) == ["1", "2", "3", "4", "5"] for n in fixed)
    assert set(policies.ADAPTIVE) <= set(names)


def test_cli_writes_the_table_and_figures(tmp_path, capsys):
    out = tmp_path / "table.csv"
    rc = cli.main(["strategy", "--shooters", "20", "--seed", "3", "--policies", "4,3,2,1,5;slowest_first;nearest_next",
                   "-o", str(out), "--quiet"])
    assert rc == 0, capsys.readouterr().err
    df = pd.read_csv(out)
    assert list(df["policy"]) == sorted(df["policy"], key=dict(zip(df["policy"], df["completion_mean_s"])).get)
    assert set(df["policy"]) == {"4,3,2,1,5", "slowest_first", "nearest_next"} and (df["trials"] == 20).all()
    assert (tmp_path / "table_completion.png").stat().st_size > 10_000
    assert (tmp_path / "table_outcome_map.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, names", [
    (["--policies", "4,4,1,2,3"], "--policies"),
    (["--policies", "1,2,3,4,5"], "starting with 4"),
    (["--shooters", "0"], "--shooters"),
    (["-o", "/nonexistent-dir/t.csv"], "does not exist"),
    (["-o", "t.txt"], ".csv"),
])
def test_bad_input_exits_2_naming_the_problem(argv, names, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    base = {"-o": "t.csv"}
    args = ["strategy", "--quiet", "--no-figures", *argv] + ([] if "-o" in argv else ["-o", base["-o"]])
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert names in err and "Traceback" not in err


def test_an_extension_file_corrects_the_target(tmp_path):
    from deathstar.extension_file import save

    ext = save(tmp_path / "ext.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})
    sc = scenario(extension=str(ext))
    assert (sc.star.tau_c1, sc.star.tau_c2) == (0.4, 0.3) and sc.star.b1 == scenario().star.b1


def test_a_protocol_gives_the_target_shooter_and_timeout():
    from pathlib import Path

    from motorlab.errors import BadInput
    from motorlab_analysis.strategy.scenario import from_protocol

    pilot = Path(__file__).resolve().parents[2] / "protocols" / "pilot.yaml"
    sc = from_protocol(str(pilot), "high-damping")
    assert (sc.star.b1, sc.star.b2, sc.timeout_s) == (3.0, 3.0, 8.0)  # the condition's overrides, the trial timeout
    assert sc.shooter.reaction_median_s == 0.25 and sc.display_lag_s == 0.02  # the simulated rig's defaults
    with pytest.raises(BadInput, match="valid: default, high-damping, long-delay, short-delay"):
        from_protocol(str(pilot), "no-such-condition")
