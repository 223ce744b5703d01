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
   ``MAX_TERMS`` are selected. Then each member (every selected term, and
   the named model the search started from, if any) must still earn
   against the model without it (a later term can make an earlier one, or
   the named proxy, redundant); one that does not is dropped.

The search starts from the best named model when one earned its
parameters (else from the baseline), so a named cause the library cannot
express (a departure ramp, an arm) is found together with a term.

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


def is_term(m: Any) -> bool:
    return hasattr(m, "form")


def members_of(c: Candidate) -> list[Any]:
    """The models a candidate is made of: a joint's members, one named extension, or none (the baseline)."""
    return list(getattr(c.model, "members", [c.model]))


def _key(models: Sequence[Any]) -> tuple[str, ...]:
    return tuple(sorted(m.name for m in models))


def discover(ctx: Context, library: Sequence[Any], start: Candidate, noise: dict[str, float],
             on_round: Callable[[int], None] | None = None) -> Discovery:
    """Terms added to ``start`` (the baseline, or the best named model that earned), then pruned.

    Starting from a named model lets a named cause the library cannot express (a departure ramp,
    an arm) be found together with a term; the backward pass may drop that named model again
    when it was only a proxy for the terms."""
    fixed = members_of(start)
    current, chosen, rounds = start, [], []
    evaluated: dict[tuple[str, ...], Candidate] = {_key(fixed): start}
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
            models.append(Joint(fixed + chosen + [t]))
            starts.append(_start(models[-1], current.parameters, float(pts[int(np.argmin(costs.sum(axis=1))), 0])))
        probs = [fitting.Problem(m, np.arange(ctx.data.n_trials), ctx.base, ctx.f_scale, ctx.data, ctx.timing_prior_s, ctx.sigma) for m in models]
        fitting.fit_batched(ctx.sim, ctx.data, probs, starts, on_iteration=ctx.tick(f"discovery round {len(chosen) + 1}: screening {len(models)} terms"))
        order = np.argsort([p.cost for p in probs])[:SCREEN]
        cands = cross_validate(ctx, [models[j] for j in order], [probs[j].x[: probs[j].n_shared] for j in order],
                               stage=f"discovery round {len(chosen) + 1}: cross-validating")
        for c in cands:
            evaluated[_key(c.model.members)] = c
        best = min(cands, key=lambda c: c.heldout.pooled)
        earned = selection.beats(best, current)
        rounds.append({"start": start.name, "tried": [t.name for t in remaining], "screened": [c.name for c in cands],
                       "best": best.name, "heldout_rms_rad": best.heldout.pooled, "earned": earned})
        if not earned:
            break
        current, chosen = best, [m for m in best.model.members if is_term(m)]
    current = _prune(ctx, current, evaluated)
    return Discovery(current, [m for m in members_of(current) if is_term(m)], rounds)


def _prune(ctx: Context, current: Candidate, evaluated: dict) -> Candidate:
    """Drop a member (a term, or the named model discovery started from) that the model does not
    beat the model without (backward check, repeated until every member earns).

    Each model without one member is refitted from the current model's values (one batched fit) and
    the better of that and any earlier fit is the reference: a reference stuck in a poor minimum (a
    triple's friction-damping trade-off) would let a tiny term earn by merely moving the fit out of it."""
    members = members_of(current)
    if not any(is_term(m) for m in members) or len(members) < 2:
        return current
    rests = [[x for x in members if x is not m] for m in members]
    models = [Joint(rest) for rest in rests]
    refits = cross_validate(ctx, models, [_start(m, current.parameters) for m in models], stage="discovery: checking each member still earns")
    for rest, refit in zip(rests, refits):
        old = evaluated.get(_key(rest))
        sub = refit if old is None or refit.heldout.pooled < old.heldout.pooled else old
        evaluated[_key(rest)] = sub
        if not selection.beats(current, sub):
            return _prune(ctx, sub, evaluated)
    return current
