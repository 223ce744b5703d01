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

    def n_timed_events(self, trial: int) -> int:
        """Events whose heard time can be wrong: all but the first, which defines the trial clock."""
        return max(len(self.shots[trial]) - 1, 0)

    def shifted_events(self, trial: int, offsets: np.ndarray | None) -> list[tuple[float, Any]]:
        ev = self.shots[trial]
        if offsets is None or len(offsets) == 0:
            return ev
        return [ev[0]] + [(t + float(o), lab) for (t, lab), o in zip(ev[1:], offsets)]

    def residuals(self, trial: int, prediction_on_grid: np.ndarray) -> np.ndarray:
        """(M, K) wrapped residual data - model for one trial; NaN where the sample is unusable.

        Where the model diverged (non-finite prediction) on a usable sample the
        residual is pi, as wrong as an angle can be: the fit and every RMS
        score a divergence the same way, so a candidate cannot improve its
        RMS by blowing up on the samples it fails on."""
        pred = prediction_on_grid[self.index[trial]]
        r = self.values[trial] - pred
        for k, period in enumerate(self.periods):
            r[:, k] = wrap(r[:, k], period)
        r[~np.isfinite(r)] = np.pi
        r[~self.masks[trial]] = np.nan
        return r


class Simulator:
    """Runs batches of (trial, model parameters) rows through the target model in one call."""

    def __init__(self, model: Any, data: TrialData, method: str, dt: float | None, on_batch: Callable[[int], None] | None = None):
        self.model, self.data, self.method, self.dt = model, data, method, dt
        self.on_batch = on_batch
        self.n_calls = 0
        self.n_rows = 0

    def run(self, rows: Sequence[tuple]) -> np.ndarray:
        """rows of (trial index, target params[, event-time offsets]) -> predictions (R, G, K) on the shared grid."""
        if not rows:
            return np.zeros((0, self.data.t_grid.size, len(self.data.periods)))
        shots = [self.data.shifted_events(row[0], row[2] if len(row) > 2 else None) for row in rows]
        params = [row[1] for row in rows]
        out = self.model.simulate(shots, params, self.data.t_grid, method=self.method, dt=self.dt)
        self.n_calls += 1
        self.n_rows += len(rows)
        if self.on_batch:
            self.on_batch(len(rows))
        return out


@dataclass
class Problem:
    """Fit one extension's parameters, shared by the trials in ``train``.

    With ``timing_prior_s > 0`` the heard time of every event (but each
    trial's first, which defines its clock) gets its own nuisance offset with
    a Gaussian prior of that width: heard shot times jitter by a few ms, and
    in a chaotic system that error, not the camera noise, is what limits how
    well shared parameters are determined. The offsets of a training trial
    are fitted with the shared parameters. A held-out trial never informs
    the shared parameters; its own offsets are calibrated afterwards with
    the shared parameters fixed (``evaluation``), and its RMS is reported
    both that way and with the heard times as recorded.
    """

    extension: Any
    train: np.ndarray
    base: Any
    f_scale: float
    data: TrialData = None
    timing_prior_s: float = 0.0
    sigma: float = 0.01  # rad, noise level: weights the timing prior against the angle residuals
    x: np.ndarray = None  # accepted values: shared parameters, then per-event offsets of each training trial
    cost: float = np.inf
    r: np.ndarray | None = None
    J: np.ndarray | None = None
    lam: float = 1e-2
    n_eval: int = 0
    done: bool = False
    tag: Any = None

    def __post_init__(self):
        k = len(self.extension.parameters)
        counts = [self.data.n_timed_events(int(i)) if self.timing_prior_s > 0 else 0 for i in self.train]
        self.slices = []
        pos = k
        for c in counts:
            self.slices.append(slice(pos, pos + c))
            pos += c
        self.n_shared, self.n_total = k, pos
        t = self.timing_prior_s
        self.lo = np.concatenate([[p.low for p in self.extension.parameters], np.full(pos - k, -6 * t)]).astype(float)
        self.hi = np.concatenate([[p.high for p in self.extension.parameters], np.full(pos - k, 6 * t)]).astype(float)
        self.fd = np.concatenate([FD_REL_STEP * (self.hi[:k] - self.lo[:k]), np.full(pos - k, 1e-4)])

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.extension.parameters]

    def shared(self, z: np.ndarray) -> dict[str, float]:
        return dict(zip(self.names, map(float, z[: self.n_shared])))

    def params_for(self, z: np.ndarray) -> Any:
        return self.extension.apply(self.base, self.shared(z))

    def start(self, x_shared: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(x_shared, float), np.zeros(self.n_total - self.n_shared)])

    def rows_for(self, z: np.ndarray) -> list[tuple]:
        """Simulation rows for the residuals at z and every finite-difference column:
        a shared parameter moves every training trial, an event offset only its own."""
        h = np.where(z + self.fd <= self.hi, self.fd, -self.fd)
        self._h = h
        sp = self.params_for(z)
        rows = [(int(i), sp, z[s]) for i, s in zip(self.train, self.slices)]
        for j in range(self.n_shared):
            zc = z.copy()
            zc[j] += h[j]
            spc = self.params_for(zc)
            rows += [(int(i), spc, z[s]) for i, s in zip(self.train, self.slices)]
        for ti, (i, s) in enumerate(zip(self.train, self.slices)):
            for j in range(s.start, s.stop):
                off = z[s].copy()
                off[j - s.start] += h[j]
                rows.append((int(i), sp, off))
        return rows

    def residuals_and_jacobian(self, data: TrialData, preds: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nt, k = len(self.train), self.n_shared
        h = self._h
        per_trial = [_trial_residuals(data, int(i), preds[a]) for a, i in enumerate(self.train)]
        sizes = [v.size for v in per_trial]
        offs = np.concatenate([[0], np.cumsum(sizes)])
        r_data = np.concatenate(per_trial)
        J = np.zeros((r_data.size, self.n_total))
        for j in range(k):
            col = np.concatenate([_trial_residuals(data, int(i), preds[(j + 1) * nt + a]) for a, i in enumerate(self.train)])
            J[:, j] = (col - r_data) / h[j]
        row = (k + 1) * nt
        for a, s in enumerate(self.slices):
            for j in range(s.start, s.stop):
                v = _trial_residuals(data, int(self.train[a]), preds[row])
                J[offs[a] : offs[a + 1], j] = (v - per_trial[a]) / h[j]
                row += 1
        n_nuis = self.n_total - k
        if n_nuis:
            c = self.sigma / self.timing_prior_s  # prior residual sigma * offset / prior width, in rad
            r = np.concatenate([r_data, c * z[k:]])
            Jp = np.zeros((n_nuis, self.n_total))
            Jp[:, k:] = c * np.eye(n_nuis)
            J = np.vstack([J, Jp])
            return r, J
        return r_data, J


def _trial_residuals(data: TrialData, trial: int, pred: np.ndarray) -> np.ndarray:
    """Residuals of a trial's usable samples, flattened (a divergence counts as pi, see TrialData.residuals)."""
    return data.residuals(trial, pred)[data.masks[trial]]


def grid_values(extension: Any, n_per_dim: int) -> np.ndarray:
    """Coarse start points: the declared default plus points spread towards the bounds."""
    # denser near the lower bound, where the "no effect" value of most extensions sits
    q = {
        15: [0.0, 0.005, 0.01, 0.02, 0.035, 0.05, 0.075, 0.1, 0.13, 0.17, 0.22, 0.3, 0.4, 0.5, 0.6],
        6: [0.0, 0.02, 0.05, 0.1, 0.2, 0.4],
    }[n_per_dim]
    axes = []
    for p in extension.parameters:
        if p.low < 0 < p.high:  # a signed parameter (an offset): "no effect" is 0, in the middle
            reach = max(-p.low, p.high)
            vals = sorted({float(p.default)} | {float(np.clip(s * reach * f, p.low, p.high)) for f in q for s in (-1, 1)})
        else:
            vals = sorted(set([float(p.default)] + [p.low + (p.high - p.low) * f for f in q]))
        axes.append(vals)
    mesh = np.meshgrid(*axes, indexing="ij")
    return np.stack([m.ravel() for m in mesh], axis=1)


def coarse_costs(sim: Simulator, data: TrialData, extensions: Sequence[Any], base: Any, f_scale: float, n_per_dim: int | None = None):
    """Robust cost of every grid point of every extension, per trial: {name: (points (P,k), costs (P, T))}."""
    rows, spans = [], []
    for ext in extensions:
        pts = grid_values(ext, n_per_dim or (15 if len(ext.parameters) == 1 else 6))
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
                r = _trial_residuals(data, i, preds[start + a * data.n_trials + i])
                costs[a, i] = soft_l1(r, f_scale).sum()
        out[ext.name] = (pts, costs)
    return out


def _lm_step(p: Problem) -> np.ndarray:
    """Projected Levenberg-Marquardt step on the IRLS-weighted soft-L1 problem."""
    w = 1.0 / np.sqrt(1.0 + (p.r / p.f_scale) ** 2)  # soft-L1 IRLS weights
    JW = p.J * w[:, None]
    # einsum, not BLAS matmul: on a shared, oversubscribed machine a threaded BLAS spent ~50x
    # longer on these tall-thin products (0.56 s vs 0.011 s for 3000 x 20) than a plain loop
    A = np.einsum("ij,ik->jk", p.J, JW)
    g = np.einsum("ij,i->j", JW, p.r)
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
    pending: dict[int, np.ndarray] = {k: problems[k].start(s) for k, s in enumerate(starts)}
    it = 0
    while pending:
        it += 1
        rows, plan = [], []
        for k, z in pending.items():
            rk = problems[k].rows_for(z)
            plan.append((k, z, len(rows), len(rk)))
            rows.extend(rk)
        preds = sim.run(rows)
        nxt: dict[int, np.ndarray] = {}
        for k, z, start, n in plan:
            p = problems[k]
            r, J = p.residuals_and_jacobian(data, preds[start : start + n], z)
            cost = float(soft_l1(r, p.f_scale).sum())
            p.n_eval += 1
            if cost < p.cost:
                improved = p.cost - cost
                first = not np.isfinite(p.cost)
                p.x, p.cost, p.r, p.J = z, cost, r, J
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
                zn = _lm_step(p)
                if np.all(np.abs(zn - p.x) <= 1e-6 * (p.hi - p.lo)):
                    p.done = True
                else:
                    nxt[k] = zn
        pending = nxt
        if on_iteration:
            on_iteration(it, len(pending))
