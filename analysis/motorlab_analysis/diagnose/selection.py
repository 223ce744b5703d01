"""Which candidate earns its parameters, and the search over combinations of named causes.

"Earns its parameters" is one held-out test throughout: a model beats a
reference (the baseline, or the same model without one of its members) when
it cuts the calibrated held-out RMS by more than ``REL_MARGIN`` of the
reference's, both pooled over all trials AND on the median trial (per-trial
RMS ratio): on both outputs together, or on one output while no output gets
worse by more than the margin. The second part stops one chaotic trial, whose late divergence a
small parameter change happens to reduce, from carrying a whole dataset.

A combination is named only when every member earns its place: the joint
model beats, by that test, each model it contains with one member left out.
"""

from __future__ import annotations

from itertools import combinations
from typing import Sequence

import numpy as np

from .evaluation import Candidate

REL_MARGIN = 0.03  # a model must cut the held-out RMS by 3 % of the reference's to earn its parameters
TIE_MARGIN = 0.01  # candidates within 1 % of the best count as tied; fewer parameters wins


def _cuts(c: float, ref: float, c_trials, ref_trials, margin: float) -> bool:
    ratios = np.array(c_trials) / np.maximum(np.array(ref_trials), 1e-300)
    return bool(c < (1 - margin) * ref and np.median(ratios) < 1 - margin)


def beats(c: Candidate, ref: Candidate, margin: float = REL_MARGIN) -> bool:
    """Held-out improvement beyond the margin, pooled and on the median trial: over all outputs, or on
    one output while no other gets worse by more than the margin (a hinge parameter acts on theta2
    alone, and pooling both angles would halve its effect)."""
    a, b = c.heldout, ref.heldout
    if _cuts(a.pooled, b.pooled, a.by_trial, b.by_trial, margin):
        return True
    if not (a.by_trial_output and b.by_trial_output) or a.pooled >= b.pooled:
        return False
    if any(a.by_output[k] > (1 + margin) * b.by_output[k] for k in b.by_output):
        return False
    return any(_cuts(a.by_output[k], b.by_output[k], [t[k] for t in a.by_trial_output], [t[k] for t in b.by_trial_output], margin)
               for k in b.by_output)


def members(c: Candidate) -> tuple[str, ...]:
    return tuple(sorted(c.name.split("+"))) if c.name != "none" else ()


def every_member_earns(c: Candidate, by_members: dict[tuple[str, ...], Candidate]) -> bool:
    """c beats each evaluated model that lacks one of its members (a missing one counts as not beaten)."""
    mine = members(c)
    for leave in mine:
        rest = tuple(m for m in mine if m != leave)
        sub = by_members.get(rest)
        if sub is None or not beats(c, sub):
            return False
    return True


def pick(valid: Sequence[Candidate]) -> Candidate:
    """Best pooled held-out RMS; among those within TIE_MARGIN of it, the fewest parameters."""
    best = min(valid, key=lambda c: c.heldout.pooled)
    tied = [c for c in valid if c.heldout.pooled <= best.heldout.pooled * (1 + TIE_MARGIN)]
    return min(tied, key=lambda c: (c.n_params, c.heldout.pooled))


def pair_plan(singles: Sequence[Candidate], baseline: Candidate) -> list[tuple[str, str]]:
    """Pairs worth a joint fit, pruned by the single fits: those with at least one member that
    earns its parameters alone. The other member need not: a second cause can be masked by the
    first (a 0.1 s departure ramp, or a changed shot delay, under strong Coulomb friction does
    not earn alone), and the best single can be a proxy for two others."""
    earners = {c.name for c in singles if beats(c, baseline)}
    return sorted({tuple(sorted((a.name, b.name))) for a, b in combinations(singles, 2) if {a.name, b.name} & earners})


def triple_plan(pairs: Sequence[Candidate], by_members: dict[tuple[str, ...], Candidate]) -> list[tuple[str, str, str]]:
    """Triples worth a joint fit: the best pair whose members all earned, with each other cause added
    (a pair's fit can miss while the triple is right: with Coulomb friction, a ramp and viscous damping
    hidden, the friction+ramp pair fell into a poor minimum), and the triples all of whose pairs earned."""
    good = [c for c in pairs if every_member_earns(c, by_members)]
    if not good:
        return []
    names = sorted({k[0] for k in by_members if len(k) == 1})
    best = members(min(good, key=lambda c: c.heldout.pooled))
    plan = {tuple(sorted(best + (n,))) for n in names if n not in best}
    sets = {members(c) for c in good}
    plan |= {t for t in combinations(sorted({n for m in sets for n in m}), 3) if all(p in sets for p in combinations(t, 2))}
    return sorted(plan)
