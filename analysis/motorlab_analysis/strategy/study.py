"""A strategy study: every policy x N shooters, in chunks, serially or on Dask.

Trials are split into chunks of at most ``CHUNK_TRIALS``; chunk ``k`` of
policy ``p`` draws its shooters from ``SeedSequence([seed, p, k])``, so a
chunk's result depends only on the seed, the policy's position and the
chunk's, never on where or in which order it ran: serial and Dask runs of the
same seed give identical tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import pandas as pd

from deathstar import compiled

from . import policies
from .engagement import DONE, SPIN_OVER, TIMEOUT, ChunkResult, engage
from .scenario import Scenario

CHUNK_TRIALS = 2500
TABLE_COLUMNS = (
    "rank", "policy", "trials", "completion_mean_s", "completion_ci95_s", "completion_p50_s", "completion_p90_s",
    "miss_per_shot", "spin_over_rate", "timeout_rate", "shots_mean", "spread_theta1_rad", "spread_theta2_rad",
)


@dataclass(frozen=True)
class Task:
    policy_index: int
    policy: str
    chunk: int
    n: int
    seed: int


def tasks(policy_names: Sequence[str], shooters: int, seed: int, chunk: int = CHUNK_TRIALS) -> list[Task]:
    out = []
    for p, name in enumerate(policy_names):
        for k in range(math.ceil(shooters / chunk)):
            out.append(Task(p, name, k, min(chunk, shooters - k * chunk), int(seed)))
    return out


def run_task(sc: Scenario, task: Task, numba_threads: int | None = None) -> ChunkResult:
    """One chunk; the unit of work a Dask worker runs (``numba_threads``: its share of the cores)."""
    compiled.use_threads(numba_threads)
    rng = np.random.default_rng(np.random.SeedSequence([task.seed, task.policy_index, task.chunk]))
    return engage(sc, policies.parse(task.policy), task.n, rng)


def run_serial(sc: Scenario, todo: list[Task], on_done: Callable[[Task], None] | None = None) -> list[ChunkResult]:
    out = []
    for t in todo:
        out.append(run_task(sc, t))
        if on_done:
            on_done(t)
    return out


def collect(todo: list[Task], results: list[ChunkResult]) -> dict[str, ChunkResult]:
    """Per policy, its chunks concatenated in chunk order."""
    by: dict[str, list[tuple[int, ChunkResult]]] = {}
    for t, r in zip(todo, results):
        by.setdefault(t.policy, []).append((t.chunk, r))
    return {p: ChunkResult.concat([r for _, r in sorted(parts, key=lambda x: x[0])]) for p, parts in by.items()}


def _circular_sd(a: np.ndarray) -> float:
    a = a[np.isfinite(a)]
    if a.size < 2:
        return float("nan")
    R = np.hypot(np.mean(np.cos(a)), np.mean(np.sin(a)))
    return float(np.sqrt(-2.0 * np.log(max(R, 1e-300))))


def summarise(policy: str, r: ChunkResult) -> dict:
    done = r.status == DONE
    c = r.completion_s[done]
    n = len(r.status)
    return {
        "policy": policy,
        "trials": n,
        "completion_mean_s": float(c.mean()) if c.size else float("nan"),
        "completion_ci95_s": float(1.96 * c.std(ddof=1) / math.sqrt(c.size)) if c.size > 1 else float("nan"),
        "completion_p50_s": float(np.percentile(c, 50)) if c.size else float("nan"),
        "completion_p90_s": float(np.percentile(c, 90)) if c.size else float("nan"),
        "miss_per_shot": float(r.misses.sum() / max(r.shots.sum(), 1)),
        "spin_over_rate": float(np.mean(r.status == SPIN_OVER)),
        "timeout_rate": float(np.mean(r.status == TIMEOUT)),
        "shots_mean": float(r.shots.mean()),
        # Sensitivity to the shooter's jitter: spread of the star's state 1 s after the last shot.
        "spread_theta1_rad": _circular_sd(r.after_state[:, 0]),
        "spread_theta2_rad": float(np.nanstd(r.after_state[:, 2])) if np.isfinite(r.after_state[:, 2]).sum() > 1 else float("nan"),
    }


def table(per_policy: dict[str, ChunkResult], order: Sequence[str]) -> pd.DataFrame:
    """The ranked table: by mean completion time of the completed trials; a policy with none ranks last.

    Censored trials (time-outs, spin-overs) have no completion time; they
    are reported as rates beside it.
    """
    rows = [summarise(p, per_policy[p]) for p in order]
    df = pd.DataFrame(rows)
    df["_none"] = df["completion_mean_s"].isna()
    df = df.sort_values(["_none", "completion_mean_s", "policy"], kind="stable").drop(columns="_none").reset_index(drop=True)
    df.insert(0, "rank", np.arange(1, len(df) + 1))
    return df[list(TABLE_COLUMNS)]


@dataclass
class StudyResult:
    table: pd.DataFrame
    per_policy: dict[str, ChunkResult]
    scenario: Scenario
    shooters: int
    seed: int


def run_study(sc: Scenario, shooters: int, seed: int, policy_names: Sequence[str] | None = None,
              runner: Callable[[Scenario, list[Task], Callable[[Task], None] | None], list[ChunkResult]] = run_serial,
              on_done: Callable[[Task], None] | None = None, chunk: int = CHUNK_TRIALS) -> StudyResult:
    names = list(policy_names or policies.all_policies())
    for name in names:
        policies.parse(name)
    todo = tasks(names, shooters, seed, chunk)
    per = collect(todo, runner(sc, todo, on_done))
    return StudyResult(table(per, names), per, sc, shooters, seed)
