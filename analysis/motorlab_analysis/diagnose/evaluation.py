"""Cross-validated fits of candidate models, scored on held-out trials two ways.

A candidate model is anything with ``name``, ``parameters`` and
``apply(base, values)``: a named extension, a joint of several
(:class:`Joint`), or a set of library terms. :func:`cross_validate` fits a
list of them on all trials and on every fold's training trials in one
batched Levenberg-Marquardt (fitting.py), then predicts each held-out trial
from its fold's parameters:

* as heard: from the trial's heard event times as recorded;
* calibrated: after fitting only that trial's event-time offsets (within
  the timing prior), the shared parameters fixed. A held-out trial never
  informs the shared parameters either way.

Knows no target by name.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import fitting


@dataclass
class Context:
    """What every fit of one diagnosis shares."""

    sim: fitting.Simulator
    data: fitting.TrialData
    base: Any  # the target's nominal model parameters
    folds: list[np.ndarray]
    f_scale: float
    sigma: float
    timing_prior_s: float
    outputs: tuple[str, ...]
    on_iteration: Callable[[str, int, int], None] | None = None  # (stage, iteration, fits still running)

    def tick(self, stage: str) -> Callable[[int, int], None] | None:
        if self.on_iteration is None:
            return None
        return lambda it, n: self.on_iteration(stage, it, n)


@dataclass
class Score:
    """RMS of predictions on every trial: pooled, per output, per trial."""

    pooled: float
    by_output: dict[str, float]
    by_trial: list[float]
    by_trial_output: list[dict[str, float]] = field(default_factory=list)  # per trial, per output


@dataclass
class Candidate:
    name: str
    model: Any
    n_params: int
    parameters: dict[str, float]  # fitted on all trials
    heldout: Score  # after the held-out trials' timing calibration
    as_heard: Score  # held-out trials from their heard times as recorded
    heldout_predictions: list[np.ndarray]  # per trial (G, K) on the shared grid, calibrated, from the fold that held it out
    fold_parameters: list[dict[str, float]] = field(default_factory=list)
    full_x: np.ndarray | None = None  # the all-trials fit's full solution (shared, then event offsets)

    @property
    def heldout_rms(self) -> float:
        return self.heldout.pooled

    @property
    def heldout_rms_by_output(self) -> dict[str, float]:
        return self.heldout.by_output

    @property
    def heldout_rms_by_trial(self) -> list[float]:
        return self.heldout.by_trial


class Joint:
    """Several models fitted together: the union of their parameters, applied in turn."""

    def __init__(self, members: Sequence[Any], name: str | None = None):
        self.members = sorted(members, key=lambda m: m.name)
        self.name = name or "+".join(m.name for m in self.members)
        self.parameters = tuple(p for m in self.members for p in m.parameters)
        self.target = self.members[0].target if self.members else None

    def apply(self, base, values):
        for m in self.members:
            base = m.apply(base, {p.name: values[p.name] for p in m.parameters})
        return base


class Fixed:
    """A model with its parameter values fixed: only event times remain free."""

    parameters = ()

    def __init__(self, model: Any, values: dict[str, float]):
        self.model, self.values, self.name = model, dict(values), getattr(model, "name", "?")

    def apply(self, base, _values):
        return self.model.apply(base, self.values)


IDENTITY = Joint([], name="none")


def rms(residuals: Sequence[np.ndarray]) -> tuple[float, list[float]]:
    """Pooled and per-output RMS of (M, K) residual arrays over usable samples (NaN = unusable)."""
    r = np.concatenate(list(residuals), axis=0)
    per = [float(np.sqrt(np.nanmean(r[:, k] ** 2))) for k in range(r.shape[1])]
    return float(np.sqrt(np.nanmean(r**2))), per


def score(ctx: Context, predictions: Sequence[np.ndarray]) -> Score:
    res = [ctx.data.residuals(i, predictions[i]) for i in range(ctx.data.n_trials)]
    pooled, per = rms(res)
    per_trial = [rms([r]) for r in res]
    return Score(pooled, dict(zip(ctx.outputs, per)), [t[0] for t in per_trial], [dict(zip(ctx.outputs, t[1])) for t in per_trial])


def calibrated_predictions(ctx: Context, items: Sequence[tuple[int, Any, dict]], stage: str = "calibrating heard times") -> list[np.ndarray]:
    """Predictions for (trial, model, values) items, each after calibrating that trial's own heard
    event times within the timing prior (values fixed); as heard when the prior is 0."""
    if ctx.timing_prior_s <= 0:
        return as_heard_predictions(ctx, items)
    probs = [fitting.Problem(Fixed(m, v), np.array([i]), ctx.base, ctx.f_scale, ctx.data, ctx.timing_prior_s, ctx.sigma) for i, m, v in items]
    fitting.fit_batched(ctx.sim, ctx.data, probs, [np.zeros(0)] * len(probs), max_evals=8, on_iteration=ctx.tick(stage))
    return list(ctx.sim.run([(int(p.train[0]), p.params_for(p.x), p.x) for p in probs]))


def as_heard_predictions(ctx: Context, items: Sequence[tuple[int, Any, dict]]) -> list[np.ndarray]:
    return list(ctx.sim.run([(i, m.apply(ctx.base, v)) for i, m, v in items]))


def baseline(ctx: Context) -> Candidate:
    items = [(i, IDENTITY, {}) for i in range(ctx.data.n_trials)]
    heard = as_heard_predictions(ctx, items)
    cal = calibrated_predictions(ctx, items, "baseline: calibrating heard times")
    return Candidate("none", IDENTITY, 0, {}, score(ctx, cal), score(ctx, heard), cal)


def cross_validate(ctx: Context, models: Sequence[Any], starts: Sequence[Any], stage: str = "fitting", max_evals: int = 14) -> list[Candidate]:
    """Fit every model on all trials and on each fold; score each on the trials its fold held out.

    ``starts[m]``: the shared-parameter start of model m, one array for every fit, or a list
    of arrays (all trials first, then each fold) to continue earlier fits."""
    data = ctx.data
    all_trials = np.arange(data.n_trials)
    problems, x0 = [], []
    for m, (model, start) in enumerate(zip(models, starts)):
        for f_idx, held in enumerate([None] + list(ctx.folds)):
            train = all_trials if held is None else np.setdiff1d(all_trials, held)
            problems.append(fitting.Problem(model, train, ctx.base, ctx.f_scale, data, ctx.timing_prior_s, ctx.sigma, tag=(m, f_idx)))
            x0.append(np.asarray(start[f_idx] if isinstance(start, list) else start, float))
    fitting.fit_batched(ctx.sim, data, problems, x0, max_evals=max_evals, on_iteration=ctx.tick(stage))
    items, where = [], []
    for p in problems:
        m, f_idx = p.tag
        if f_idx:
            for i in ctx.folds[f_idx - 1]:
                items.append((int(i), p.extension, p.shared(p.x)))
                where.append((m, int(i)))
    heard = as_heard_predictions(ctx, items)
    cal = calibrated_predictions(ctx, items, f"{stage}: held-out trials, calibrating heard times")
    out = []
    for m, model in enumerate(models):
        mine = [p for p in problems if p.tag[0] == m]
        pc, ph = [None] * data.n_trials, [None] * data.n_trials
        for (mm, i), c, h in zip(where, cal, heard):
            if mm == m:
                pc[i], ph[i] = c, h
        out.append(Candidate(model.name, model, len(model.parameters), mine[0].shared(mine[0].x), score(ctx, pc), score(ctx, ph), pc,
                             fold_parameters=[p.shared(p.x) for p in mine[1:]], full_x=np.asarray(mine[0].x, float)))
    return out


def jackknife_se(c: Candidate) -> dict[str, float]:
    """Spread of the parameters over the cross-validation folds, as a jackknife standard error
    (exact for leave-one-out; an approximation for k-fold): how well the data pin each one."""
    if len(c.fold_parameters) < 2:
        return {}
    n = len(c.fold_parameters)
    out = {}
    for k in c.fold_parameters[0]:
        v = np.array([f[k] for f in c.fold_parameters])
        out[k] = float(np.sqrt((n - 1) / n * np.sum((v - v.mean()) ** 2)))
    return out
