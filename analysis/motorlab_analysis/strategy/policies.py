"""Engagement policies: the fixed orders the rules allow and three adaptive ones.

A fixed order is plate 4 first (the 3-Gun rule), then one of the 24 orders
of plates 1, 2, 3, 5; it is named like ``4,1,5,2,3``. An adaptive policy
decides at each shot from what the shooter sees:

* ``highest_first``: the plate highest on the screen (largest potential
  energy; the paper reports top competitors do this), as the simulated
  rig's shooter does;
* ``slowest_first``: the plate moving slowest (speed from the shooter's two
  looks 50 ms apart);
* ``nearest_next``: the plate nearest to where the gun points.

Whatever the policy, plate 4 comes first while it can be engaged, and a
plate just shot at is left alone for the shooter's ``confirm_s`` (then, if
still up, it is engaged again), exactly as in plugins/sensors/simrig/shooter.py.
"""

from __future__ import annotations

from itertools import permutations

import numpy as np

ADAPTIVE = ("highest_first", "slowest_first", "nearest_next")
FIRST_PLATE = 4


def fixed_orders() -> list[tuple[int, ...]]:
    return [(FIRST_PLATE, *rest) for rest in permutations((1, 2, 3, 5))]


def all_policies() -> list[str]:
    return [",".join(map(str, o)) for o in fixed_orders()] + list(ADAPTIVE)


def parse(policy: str) -> tuple[int, ...] | str:
    """A fixed order (tuple of plates) or an adaptive policy's name; ValueError naming the valid forms."""
    if policy in ADAPTIVE:
        return policy
    try:
        order = tuple(int(p) for p in policy.split(","))
    except ValueError:
        order = ()
    if sorted(order) != [1, 2, 3, 4, 5] or order[0] != FIRST_PLATE:
        raise ValueError(f"policy {policy!r}: give an order of the five plates starting with 4 (e.g. 4,1,5,2,3) "
                         f"or one of {', '.join(ADAPTIVE)}")
    return order


def choose(policy: tuple[int, ...] | str, ok: np.ndarray, y: np.ndarray, speed: np.ndarray, dist: np.ndarray) -> np.ndarray:
    """The plate index (0..4) each trial engages.

    ``ok`` (n, 5) plates that may be engaged now (up, not just shot at; each
    row has one); ``y`` (n, 5) screen heights (px, down), ``speed`` (n, 5)
    seen speeds (px/s), ``dist`` (n, 5) distances from the gun (px).
    """
    if isinstance(policy, tuple):
        rank = np.empty(5)
        rank[[p - 1 for p in policy]] = np.arange(5)
        key = np.broadcast_to(rank, ok.shape)
    else:
        key = {"highest_first": y, "slowest_first": speed, "nearest_next": dist}[policy]
    pick = np.argmin(np.where(ok, key, np.inf), axis=1)
    four = ok[:, FIRST_PLATE - 1]
    return np.where(four, FIRST_PLATE - 1, pick)
