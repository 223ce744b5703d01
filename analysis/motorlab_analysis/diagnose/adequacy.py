"""Does a model reach the noise floor, and if not, where is the rest?

The floor is the measurement noise estimated without any model (noise.py,
per output). A model reaches it when its calibrated held-out RMS is at most
``FLOOR_FACTOR`` times the noise on every output (the report's
``at_noise_floor``). The search for a better model (pairs, triples,
discovery) stops earlier, only once the best model is so close to the noise
that no model could earn against it: at most ``noise / (1 - REL_MARGIN)``
on every output (``beyond_reach``). Between the two, a named proxy can sit
at the floor's tolerance while a better model exists (star drag fitted by
viscous damping at 1.07 x), and only the search can show it. What remains above it is
``gap``: per output sqrt(RMS^2 - noise^2), and the trial phase (between two
events, e.g. "after event 3 of 5") and output where the excess is largest.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from .evaluation import Candidate, Context
from .selection import REL_MARGIN

FLOOR_FACTOR = 1.1
SEARCH_FACTOR = 1.0 / (1.0 - REL_MARGIN)  # ~1.031: below this no model can cut the RMS by the earning margin


def at_floor(c: Candidate, noise_by_output: dict[str, float]) -> bool:
    return all(c.heldout.by_output[k] <= FLOOR_FACTOR * noise_by_output[k] for k in noise_by_output)


def beyond_reach(c: Candidate, noise_by_output: dict[str, float]) -> bool:
    """No model could earn against c: its held-out RMS is within the earning margin of the noise on every output."""
    return all(c.heldout.by_output[k] <= SEARCH_FACTOR * noise_by_output[k] for k in noise_by_output)


def excess(rms: float, noise: float) -> float:
    """The RMS not accounted for by the noise (0 when below it)."""
    return math.sqrt(max(rms * rms - noise * noise, 0.0))


def gap(ctx: Context, c: Candidate, noise_by_output: dict[str, float], event_times: Sequence[Sequence[float]]) -> dict:
    """Remaining RMS above the floor per output, and the phase/output where the excess is largest.

    Phase j of a trial runs from its j-th event (0 = the first, t = 0) to the next."""
    data = ctx.data
    n_phases = max(len(e) for e in event_times)
    sq = np.zeros((n_phases, len(ctx.outputs)))
    cnt = np.zeros_like(sq)
    for i in range(data.n_trials):
        r = data.residuals(i, c.heldout_predictions[i])
        t = data.t_grid[data.index[i]]
        edges = np.asarray(sorted(event_times[i])[1:], float)
        phase = np.searchsorted(edges, t, side="right")
        for k in range(len(ctx.outputs)):
            ok = np.isfinite(r[:, k])
            np.add.at(sq[:, k], phase[ok], r[ok, k] ** 2)
            np.add.at(cnt[:, k], phase[ok], 1)
    with np.errstate(invalid="ignore", divide="ignore"):
        phase_rms = np.sqrt(sq / cnt)
    noise = np.array([noise_by_output[k] for k in ctx.outputs])
    ex = np.where(cnt > 0, np.sqrt(np.maximum(phase_rms**2 - noise**2, 0.0)), -1.0)
    j, k = np.unravel_index(int(np.argmax(ex)), ex.shape)
    return {
        "rms_rad": {name: _r(excess(c.heldout.by_output[name], noise_by_output[name])) for name in ctx.outputs},
        "largest": {
            "output": ctx.outputs[k],
            "phase": f"phase {j + 1} of {n_phases}: from event {j + 1} to " + (f"event {j + 2}" if j + 1 < n_phases else "the end"),
            "phase_index": int(j),
            "rms_rad": _r(float(ex[j, k])),
        },
    }


def _r(x: float) -> float:
    return float(f"{x:.4g}")
