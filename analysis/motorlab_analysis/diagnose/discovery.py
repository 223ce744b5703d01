"""Discovery: sparse selection of library terms when no named cause reaches the noise floor.

Forward stepwise selection validated on held-out trials (the stepwise
variant of sparse regression; PySINDy's sequential thresholding needs
derivatives, and here the data are noisy angles at 24-240 fps, so every fit
runs through the trajectory simulation instead):

1. Screen: every term not yet selected is added to the current model; a
   1-D coarse grid on all trials gives it a start, a joint fit of all the
   model's coefficients on all trials (no folds: cheap) its in-sample cost.
2. The ``SCREEN`` best by that cost are cross-validated; the best of them
   is kept when it earns its coefficient against the current model
   (selection.beats, the same held-out test as the named causes').
3. Repeat until no term could earn any more (adequacy.beyond_reach), no term earns, or
   ``MAX_TERMS`` are selected. Then each selected term must still earn
   against the model without it (a later term can make an earlier one
   redundant); one that does not is dropped.

Knows no target by name: the library is the target model's ``terms``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

from . import adequacy, fitting, selection
from .evaluation import Candidate, Context, Joint, cross_validate

MAX_TERMS = 3
SCREEN = 2  # candidates per round that are cross-validated


@dataclass
class Discovery:
    best: Candidate  # the selected terms' model (the baseline if none was selected)
    terms: list[Any]  # the selected library terms, in the order selected
    rounds: list[dict] = field(default_factory=list)  # what each round tried: for the report and the docs


def _start(model: Joint, values: dict[str, float], default: float = 0.0) -> np.ndarray:
    """Shared-parameter start of ``model``: known values, ``default`` for the new one."""
    return np.array([values.get(p.name, default) for p in model.parameters], float)


def discover(ctx: Context, library: Sequence[Any], baseline: Candidate, noise: dict[str, float],
             on_round: Callable[[int], None] | None = None) -> Discovery:
    current, chosen, rounds = baseline, [], []
    evaluated: dict[tuple[str, ...], Candidate] = {(): baseline}
    while len(chosen) < MAX_TERMS and not adequacy.beyond_reach(current, noise):
        if on_round:
            on_round(len(chosen))
        remaining = [t for t in library if t not in chosen]
        if not remaining:
            break
        here = current.model.apply(ctx.base, current.parameters)
        grid = fitting.coarse_costs(ctx.sim, ctx.data, remaining, here, ctx.f_scale)
        models, starts = [], []
        for t in remaining:
            pts, costs = grid[t.name]
            models.append(Joint(chosen + [t]))
            starts.append(_start(models[-1], current.parameters, float(pts[int(np.argmin(costs.sum(axis=1))), 0])))
        probs = [fitting.Problem(m, np.arange(ctx.data.n_trials), ctx.base, ctx.f_scale, ctx.data, ctx.timing_prior_s, ctx.sigma) for m in models]
        fitting.fit_batched(ctx.sim, ctx.data, probs, starts, on_iteration=ctx.tick(f"discovery round {len(chosen) + 1}: screening {len(models)} terms"))
        order = np.argsort([p.cost for p in probs])[:SCREEN]
        cands = cross_validate(ctx, [models[j] for j in order], [probs[j].x[: probs[j].n_shared] for j in order],
                               stage=f"discovery round {len(chosen) + 1}: cross-validating")
        for c in cands:
            evaluated[tuple(sorted(m.name for m in c.model.members))] = c
        best = min(cands, key=lambda c: c.heldout.pooled)
        earned = selection.beats(best, current)
        rounds.append({"tried": [t.name for t in remaining], "screened": [c.name for c in cands],
                       "best": best.name, "heldout_rms_rad": best.heldout.pooled, "earned": earned})
        if not earned:
            break
        current, chosen = best, list(best.model.members)
    current, chosen = _prune(ctx, current, chosen, evaluated)
    return Discovery(current, chosen, rounds)


def _prune(ctx: Context, current: Candidate, chosen: list, evaluated: dict) -> tuple[Candidate, list]:
    """Drop a selected term the model does not beat the model without (backward check, one pass)."""
    if len(chosen) < 2:
        return current, chosen
    for t in list(chosen):
        rest = [m for m in chosen if m is not t]
        key = tuple(sorted(m.name for m in rest))
        sub = evaluated.get(key)
        if sub is None:
            model = Joint(rest)
            sub = cross_validate(ctx, [model], [_start(model, current.parameters)], stage="discovery: checking each term still earns")[0]
            evaluated[key] = sub
        if not selection.beats(current, sub):
            return _prune(ctx, sub, rest, evaluated)
    return current, chosen
