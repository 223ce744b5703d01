"""Batched robust least squares of model extensions on measured trials.

The expensive part of a fit is simulating trials. Here every simulation a
whole diagnosis needs at one moment (all candidate extensions x all
cross-validation folds x all trials x all finite-difference columns) goes
into ONE call of the target's measured-trial model, which is vectorised over
rows. Each fitting problem then takes its own Levenberg-Marquardt step on a
soft-L1 (robust) cost, so problems converge independently while sharing the
integration loop. The final reported fit is re-done with
``scipy.optimize.least_squares`` at the accurate step (see pipeline.py).

Knows no target by name: a target is reached through its measured-trial
model object (``outputs``, ``periods``, ``simulate(shots, params, t_out,
method, dt)``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Sequence

import numpy as np

FD_REL_STEP = 2e-4  # finite-difference step as a fraction of the parameter's bound span


def wrap(r: np.ndarray, period: float) -> np.ndarray:
    """Residual of an angle taken to (-period/2, period/2]: a full turn is no error."""
    if not period:
        return r
    return r - period * np.round(r / period)


def soft_l1(r: np.ndarray, s: float) -> np.ndarray:
    """scipy's soft_l1 loss rho(r) = 2 s^2 (sqrt(1 + (r/s)^2) - 1): quadratic near 0, linear far out."""
    return 2.0 * s * s * (np.sqrt(1.0 + (r / s) ** 2) - 1.0)


@dataclass
class TrialData:
    """What the fitter needs from the measured trials, on one shared time grid."""

    shots: list[list[tuple[float, int]]]
    t_grid: np.ndarray  # (G,) union of all sample times
    index: list[np.ndarray]  # per trial: positions of its samples in t_grid
    values: list[np.ndarray]  # per trial (M, K) measured outputs
    masks: list[np.ndarray]  # per trial (M, K) usable samples
    periods: tuple[float, ...]

    @classmethod
    def build(cls, shots, ts, ys, masks, periods) -> "TrialData":
        t_round = [np.round(np.asarray(t, float), 9) for t in ts]
        grid = np.unique(np.concatenate(t_round))
        index = [np.searchsorted(grid, t) for t in t_round]
        return cls([list(s) for s in shots], grid, index, [np.asarray(y, float) for y in ys], [np.asarray(m, bool) for m in masks], tuple(periods))

    @property
    def n_trials(self) -> int:
        return len(self.shots)

    def residuals(self, trial: int, prediction_on_grid: np.ndarray) -> np.ndarray:
        """(M, K) wrapped residual data - model for one trial; NaN where unusable or the model diverged."""
        pred = prediction_on_grid[self.index[trial]]
        r = self.values[trial] - pred
        for k, period in enumerate(self.periods):
            r[:, k] = wrap(r[:, k], period)
        r[~self.masks[trial]] = np.nan
        return r


class Simulator:
    """Runs batches of (trial, model parameters) rows through the target model in one call."""

    def __init__(self, model: Any, data: TrialData, method: str, dt: float | None, on_batch: Callable[[int], None] | None = None):
        self.model, self.data, self.method, self.dt = model, data, method, dt
        self.on_batch = on_batch
        self.n_calls = 0
        self.n_rows = 0

    def run(self, rows: Sequence[tuple[int, Any]]) -> np.ndarray:
        """rows of (trial index, target params) -> predictions (R, G, K) on the shared grid."""
        if not rows:
            return np.zeros((0, self.data.t_grid.size, len(self.data.periods)))
        shots = [self.data.shots[i] for i, _ in rows]
        params = [p for _, p in rows]
        out = self.model.simulate(shots, params, self.data.t_grid, method=self.method, dt=self.dt)
        self.n_calls += 1
        self.n_rows += len(rows)
        if self.on_batch:
            self.on_batch(len(rows))
        return out


@dataclass
class Problem:
    """Fit one extension's parameters, shared by the trials in ``train``."""

    extension: Any
    train: np.ndarray
    base: Any
    f_scale: float
    x: np.ndarray = None  # accepted parameter values
    cost: float = np.inf
    r: np.ndarray | None = None  # residuals at x (usable samples only)
    J: np.ndarray | None = None
    lam: float = 1e-2
    n_eval: int = 0
    done: bool = False
    tag: Any = None

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.extension.parameters]

    @property
    def lo(self) -> np.ndarray:
        return np.array([p.low for p in self.extension.parameters], float)

    @property
    def hi(self) -> np.ndarray:
        return np.array([p.high for p in self.extension.parameters], float)

    def params_for(self, x: np.ndarray) -> Any:
        return self.extension.apply(self.base, dict(zip(self.names, map(float, x))))

    def fd_steps(self, x: np.ndarray) -> np.ndarray:
        h = FD_REL_STEP * (self.hi - self.lo)
        return np.where(x + h <= self.hi, h, -h)  # step inward at an upper bound


def _stacked_residuals(data: TrialData, trials: np.ndarray, preds: Sequence[np.ndarray]) -> np.ndarray:
    """Concatenated residuals of the usable samples (model divergence -> large finite residual)."""
    parts = []
    for trial, pred in zip(trials, preds):
        r = data.residuals(int(trial), pred)
        m = data.masks[int(trial)]
        v = r[m]
        parts.append(np.where(np.isfinite(v), v, np.pi))  # a diverged model is as wrong as an angle can be
    return np.concatenate(parts) if parts else np.zeros(0)


def grid_values(extension: Any, n_per_dim: int) -> np.ndarray:
    """Coarse start points: the declared default plus points spread towards the bounds."""
    q = {8: [0.0, 0.01, 0.025, 0.05, 0.1, 0.2, 0.35, 0.6], 5: [0.0, 0.02, 0.06, 0.15, 0.35]}[n_per_dim]
    axes = []
    for p in extension.parameters:
        vals = sorted(set([float(p.default)] + [p.low + (p.high - p.low) * f for f in q]))
        axes.append(vals)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def coarse_costs(sim: Simulator, data: TrialData, extensions: Sequence[Any], base: Any, f_scale: float):
    """Robust cost of every grid point of every extension, per trial: {name: (points (P,k), costs (P, T))}."""
    rows, spans = [], []
    for ext in extensions:
        pts = grid_values(ext, 8 if len(ext.parameters) == 1 else 5)
        start = len(rows)
        names = [p.name for p in ext.parameters]
        for x in pts:
            sp = ext.apply(base, dict(zip(names, map(float, x))))
            rows.extend((i, sp) for i in range(data.n_trials))
        spans.append((ext, pts, start))
    preds = sim.run(rows)
    out = {}
    for ext, pts, start in spans:
        costs = np.zeros((len(pts), data.n_trials))
        for a in range(len(pts)):
            for i in range(data.n_trials):
                r = _stacked_residuals(data, np.array([i]), [preds[start + a * data.n_trials + i]])
                costs[a, i] = soft_l1(r, f_scale).sum()
        out[ext.name] = (pts, costs)
    return out


def _lm_step(p: Problem) -> np.ndarray:
    """Projected Levenberg-Marquardt step on the IRLS-weighted soft-L1 problem."""
    w = 1.0 / np.sqrt(1.0 + (p.r / p.f_scale) ** 2)  # soft-L1 IRLS weights
    JW = p.J * w[:, None]
    A = p.J.T @ JW
    g = JW.T @ p.r
    D = np.diag(np.maximum(np.diag(A), 1e-12 * (np.trace(A) + 1e-30)))
    try:
        delta = -np.linalg.solve(A + p.lam * D, g)
    except np.linalg.LinAlgError:
        delta = -g / (np.diag(D) * (1 + p.lam))
    return np.clip(p.x + delta, p.lo, p.hi)


def fit_batched(
    sim: Simulator,
    data: TrialData,
    problems: Sequence[Problem],
    starts: Sequence[np.ndarray],
    max_evals: int = 14,
    rtol: float = 1e-4,
    on_iteration: Callable[[int, int], None] | None = None,
) -> None:
    """Fit every problem (in place) from its start; one target-model call per LM iteration for all."""
    pending: dict[int, np.ndarray] = {k: np.asarray(s, float) for k, s in enumerate(starts)}
    it = 0
    while pending:
        it += 1
        rows, plan = [], []
        for k, x in pending.items():
            p = problems[k]
            h = p.fd_steps(x)
            cols = [x] + [x + np.eye(len(x))[j] * h[j] for j in range(len(x))]
            start = len(rows)
            for xc in cols:
                sp = p.params_for(xc)
                rows.extend((int(i), sp) for i in p.train)
            plan.append((k, x, h, start))
        preds = sim.run(rows)
        nxt: dict[int, np.ndarray] = {}
        for k, x, h, start in plan:
            p = problems[k]
            nt = len(p.train)
            cols = [_stacked_residuals(data, p.train, preds[start + c * nt : start + (c + 1) * nt]) for c in range(len(x) + 1)]
            r = cols[0]
            J = np.stack([(cols[j + 1] - r) / h[j] for j in range(len(x))], axis=1)
            cost = float(soft_l1(r, p.f_scale).sum())
            p.n_eval += 1
            if cost < p.cost:
                improved = p.cost - cost
                first = not np.isfinite(p.cost)
                p.x, p.cost, p.r, p.J = x, cost, r, J
                p.lam = max(p.lam / 3.0, 1e-7)
                if not first and improved <= rtol * cost:
                    p.done = True
            else:
                p.lam *= 6.0
                if p.lam > 1e6:
                    p.done = True
            if p.n_eval >= max_evals:
                p.done = True
            if not p.done:
                xn = _lm_step(p)
                if np.all(np.abs(xn - p.x) <= 1e-6 * (p.hi - p.lo)):
                    p.done = True
                else:
                    nxt[k] = xn
        pending = nxt
        if on_iteration:
            on_iteration(it, len(pending))
