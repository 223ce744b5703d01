"""Scoring detections against a synthetic video's ground truth (the issue's rule).

A hit (frame, x, y) matches a true pulse one-to-one when its onset frame is
within +-1 frame of the pulse's first visible slot and its centre within 4 px;
later frames of the same pulse are not new hits. Kept apart from the
generator (``synthetic_room``) because it scores any detector's output
against any truth list with ``slot``, ``x``, ``y`` and ``kind``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from .synthetic_room import TruePulse


@dataclass
class Score:
    n_true: int
    n_found: int
    matched: int
    recall: float
    precision: float
    median_error_px: float
    misses: list = field(default_factory=list)  # TruePulse not found
    false_hits: list = field(default_factory=list)  # (frame, x, y) with no pulse
    by_kind: dict = field(default_factory=dict)  # kind -> (found, total)

    def line(self) -> str:
        kinds = ", ".join(f"{k} {f}/{n}" for k, (f, n) in sorted(self.by_kind.items()))
        return (f"recall {self.recall:.3f} ({self.matched}/{self.n_true}), precision {self.precision:.3f} "
                f"({self.matched}/{self.n_found}), median centre error {self.median_error_px:.2f} px [{kinds}]")


def score(truth: list[TruePulse], hits, max_frames: int = 1, max_px: float = 4.0) -> Score:
    """One-to-one matching: a hit (frame, x, y) matches a pulse whose onset slot
    is within ``max_frames`` and whose position is within ``max_px``; pairs are
    taken closest first, so one hit never counts for two pulses."""
    hits = [tuple(h) for h in hits]
    cand = []
    for i, t in enumerate(truth):
        for j, (f, x, y) in enumerate(hits):
            if abs(f - t.slot) <= max_frames:
                d = math.hypot(x - t.x, y - t.y)
                if d <= max_px:
                    cand.append((d + 0.01 * abs(f - t.slot), d, i, j))
    cand.sort()
    ti, hj, errs = set(), set(), []
    for _, d, i, j in cand:
        if i in ti or j in hj:
            continue
        ti.add(i)
        hj.add(j)
        errs.append(d)
    by_kind: dict = {}
    for i, t in enumerate(truth):
        f, n = by_kind.get(t.kind, (0, 0))
        by_kind[t.kind] = (f + (i in ti), n + 1)
    n_true, n_found = len(truth), len(hits)
    return Score(
        n_true, n_found, len(errs), len(errs) / n_true if n_true else 1.0, len(errs) / n_found if n_found else 1.0,
        float(np.median(errs)) if errs else float("nan"),
        [t for i, t in enumerate(truth) if i not in ti], [h for j, h in enumerate(hits) if j not in hj], by_kind,
    )
