"""`diagnose`: compare the baseline with measured trials, name the cause, fit it, measure the gain.

Steps (docs/diagnose.md explains the choices):

1. Read the dataset; estimate the noise level and flag gross outliers from
   the data alone (noise.py), so every model is scored on the same samples.
2. Baseline: simulate every trial from its heard shots with the nominal
   parameters.
3. For every installed extension and every cross-validation fold (and the
   full data), fit the extension's parameters shared by the training trials:
   a coarse grid (one batched simulation for all), then batched robust
   Levenberg-Marquardt from each problem's best grid point (fitting.py).
4. Held-out RMS of each extension = RMS on the trials its fold did not see;
   the baseline has no parameters, so its RMS on all trials is held-out.
5. Selection: an extension earns its parameters when it beats the
   baseline's held-out RMS by more than ``REL_MARGIN`` both pooled over all
   trials AND on the median trial (per-trial RMS ratio). The second test
   stops one chaotic trial, whose late divergence a small parameter change
   happens to reduce, from carrying a whole dataset. Among the extensions
   that earn it the best pooled held-out RMS wins, an extension with fewer
   parameters within ``TIE_MARGIN`` of it being preferred; else ``none``.
6. The chosen extension is refitted on all trials with
   ``scipy.optimize.least_squares`` (soft-L1 loss) at the accurate step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from motorlab.errors import BadInput

from ..measured_data import MeasuredDataset, read_dataset
from . import fitting, noise, targets

REL_MARGIN = 0.03  # an extension must cut the held-out RMS by 3 % of the baseline's to earn its parameters
TIE_MARGIN = 0.01  # candidates within 1 % of the best count as tied; fewer parameters wins
F_SCALE_SIGMAS = 3.0  # soft-L1 is quadratic out to ~3 noise sigmas, linear beyond
SEARCH_DT = 1.0 / 120.0  # rk4 step while searching (~1e-5 rad from the accurate one, << noise)
TIMING_PRIOR_S = 0.003  # s, prior width of heard-event time errors ("a few ms" of jitter)
MAX_LOTO_TRIALS = 10  # more trials than this: 5-fold cross-validation instead of leave-one-out


@dataclass
class Candidate:
    name: str
    n_params: int
    parameters: dict[str, float]  # fitted on all trials
    heldout_rms: float  # pooled over angles
    heldout_rms_by_output: dict[str, float]
    heldout_predictions: list[np.ndarray]  # per trial (G, K) on the shared grid, from the fold that held it out
    heldout_rms_by_trial: list[float] = field(default_factory=list)
    fold_parameters: list[dict[str, float]] = field(default_factory=list)


@dataclass
class Diagnosis:
    report: dict
    dataset: MeasuredDataset
    noise: noise.NoiseEstimate
    data: fitting.TrialData
    outputs: tuple[str, ...]
    candidates: list[Candidate]  # best held-out first
    chosen: Candidate
    baseline: Candidate
    runner_up: Candidate | None
    folds: list[np.ndarray]
    seconds: float
    n_simulated_rows: int
    final_fit_message: str
    baseline_as_heard: tuple[float, dict[str, float]]  # baseline RMS with the heard event times uncalibrated


def _rms(residuals: Sequence[np.ndarray]) -> tuple[float, list[float]]:
    """Pooled and per-output RMS of (M, K) residual arrays, ignoring NaN (unusable samples)."""
    r = np.concatenate([x for x in residuals], axis=0)
    per = [float(np.sqrt(np.nanmean(r[:, k] ** 2))) for k in range(r.shape[1])]
    return float(np.sqrt(np.nanmean(r**2))), per


def make_folds(n_trials: int) -> tuple[list[np.ndarray], str]:
    if n_trials < 2:
        raise BadInput(f"the dataset has {n_trials} trial; held-out validation needs at least 2 trials listed under 'trials'")
    if n_trials <= MAX_LOTO_TRIALS:
        return [np.array([i]) for i in range(n_trials)], "leave-one-trial-out"
    return [np.asarray(f) for f in np.array_split(np.arange(n_trials), 5)], "5-fold"


class _Fixed:
    """An extension with its parameter values fixed: only event times remain free."""

    parameters = ()

    def __init__(self, extension: Any, values: dict[str, float]):
        self.extension, self.values, self.name = extension, dict(values), getattr(extension, "name", "?")

    def apply(self, base, _values):
        return self.extension.apply(base, self.values)


class _Identity:
    name = "none"
    parameters = ()

    @staticmethod
    def apply(base, _values):
        return base


_IDENTITY = _Identity()


def calibrated_predictions(sim, data, base, items, f_scale, sigma, timing_prior_s, on_iteration=None) -> list[np.ndarray]:
    """Predictions for (trial, extension, values) items, each with that trial's heard event
    times calibrated within the timing prior (shared parameters fixed); as heard when the prior is 0."""
    if timing_prior_s <= 0:
        return list(sim.run([(i, ext.apply(base, v)) for i, ext, v in items]))
    probs = [fitting.Problem(_Fixed(ext, v), np.array([i]), base, f_scale, data, timing_prior_s, sigma) for i, ext, v in items]
    fitting.fit_batched(sim, data, probs, [np.zeros(0)] * len(probs), max_evals=8, on_iteration=on_iteration)
    return list(sim.run([(int(p.train[0]), p.params_for(p.x), p.x) for p in probs]))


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


def earns_parameters(c: Candidate, baseline: Candidate) -> bool:
    """Held-out improvement beyond the margin, pooled and on the median trial."""
    pooled = c.heldout_rms < (1 - REL_MARGIN) * baseline.heldout_rms
    ratios = np.array(c.heldout_rms_by_trial) / np.maximum(np.array(baseline.heldout_rms_by_trial), 1e-300)
    return bool(pooled and np.median(ratios) < 1 - REL_MARGIN)


def _round(x: float, sig: int = 4) -> float:
    return float(f"{x:.{sig}g}") if math.isfinite(x) else x


def diagnose(
    dataset: str | Path | MeasuredDataset,
    extension_names: list[str] | None = None,
    method: str = "rk4",
    search_dt: float = SEARCH_DT,
    final_dt: float | None = None,
    timing_prior_s: float = TIMING_PRIOR_S,
    on_progress: Callable[[str, float, float], None] | None = None,
) -> Diagnosis:
    """Diagnose a measured dataset (folder or already read). ``final_dt=None``: the integrator's default step."""
    t_start = time.perf_counter()
    extensions = targets.load_extensions(extension_names)
    target_names = sorted({e.target for e in extensions})
    if len(target_names) != 1:
        raise BadInput(f"installed model extensions belong to several targets {target_names}; choose extensions of one target")
    model = targets.measured_model(target_names[0])
    if not isinstance(dataset, MeasuredDataset):
        dataset = read_dataset(dataset, known_parameters=model.parameter_names)
    base = model.base_params(dataset.parameters, dataset.shot_to_departure_s, where=str(Path(dataset.path) / "dataset.yaml"))
    outputs = tuple(model.outputs)

    progress_total = 4 + 14 + 8

    def tick(label: str, done: float) -> None:
        if on_progress:
            on_progress(label, done, progress_total)

    trials = dataset.trials
    est = noise.estimate([tr.t for tr in trials], [tr.angles for tr in trials], model.periods)
    sigma = est.sigma if math.isfinite(est.sigma) and est.sigma > 0 else 1e-4
    f_scale = F_SCALE_SIGMAS * max(sigma, 1e-4)
    data = fitting.TrialData.build([tr.shots for tr in trials], [tr.t for tr in trials], [tr.angles for tr in trials], est.masks, model.periods)
    folds, validation = make_folds(data.n_trials)
    sim = fitting.Simulator(model, data, method, search_dt)
    tick("noise and outliers", 1)

    # Baseline (no parameters: its RMS on every trial is already held-out).
    base_pred = sim.run([(i, base) for i in range(data.n_trials)])
    base_res = [data.residuals(i, base_pred[i]) for i in range(data.n_trials)]
    b_raw_all, b_raw_per = _rms(base_res)  # as heard; the held-out score below calibrates event times
    none_ext = next((e for e in extensions if not e.parameters), None)
    fitted = [e for e in extensions if e.parameters]
    baseline = Candidate(none_ext.name if none_ext else "none", 0, {}, b_raw_all, dict(zip(outputs, b_raw_per)), list(base_pred))

    # Coarse grid: per trial costs, so every fold picks its own start from its training trials only.
    grid = fitting.coarse_costs(sim, data, fitted, base, f_scale)
    tick("coarse grid", 2)

    problems, starts = [], []
    all_trials = np.arange(data.n_trials)
    for ext in fitted:
        pts, costs = grid[ext.name]
        for f_idx, held in enumerate([None] + folds):
            train = all_trials if held is None else np.setdiff1d(all_trials, held)
            problems.append(fitting.Problem(ext, train, base, f_scale, data, timing_prior_s, sigma, tag=(ext.name, f_idx)))
            starts.append(pts[int(np.argmin(costs[:, train].sum(axis=1)))])

    def lm_tick(it: int, n_pending: int) -> None:
        tick(f"fitting ({n_pending} of {len(problems)} fits running)", 2 + min(it, 14))

    fitting.fit_batched(sim, data, problems, starts, on_iteration=lm_tick)
    tick("held-out predictions", 16)

    # Held-out predictions: each fold's fit predicts the trials it did not see,
    # after calibrating only those trials' heard event times (shared parameters fixed).
    items = [(i, none_ext or _IDENTITY, {}) for i in range(data.n_trials)]
    for p in problems:
        ext_name, f_idx = p.tag
        if f_idx:
            items += [(int(i), p.extension, p.shared(p.x)) for i in folds[f_idx - 1]]
    preds = calibrated_predictions(
        sim, data, base, items, f_scale, sigma, timing_prior_s, on_iteration=lambda it, n: tick(f"held-out trials: calibrating heard times ({n} left)", 16 + min(it, 8) / 8)
    )
    held_pred: dict[str, list] = {e.name: [None] * data.n_trials for e in fitted}
    base_pred = preds[: data.n_trials]
    for (i, ext, _), pr in zip(items[data.n_trials :], preds[data.n_trials :]):
        held_pred[ext.name][i] = pr
    b_all, b_per = _rms([data.residuals(i, base_pred[i]) for i in range(data.n_trials)])
    baseline = Candidate(baseline.name, 0, {}, b_all, dict(zip(outputs, b_per)), list(base_pred))
    baseline_as_heard = (b_raw_all, dict(zip(outputs, b_raw_per)))

    candidates = [baseline]
    for ext in fitted:
        res = [data.residuals(i, held_pred[ext.name][i]) for i in range(data.n_trials)]
        h_all, h_per = _rms(res)
        mine = [p for p in problems if p.tag[0] == ext.name]
        full = mine[0]
        candidates.append(
            Candidate(
                ext.name,
                len(ext.parameters),
                full.shared(full.x),
                h_all,
                dict(zip(outputs, h_per)),
                held_pred[ext.name],
                fold_parameters=[p.shared(p.x) for p in mine[1:]],
            )
        )
    for c in candidates:
        c.heldout_rms_by_trial = [_rms([data.residuals(i, c.heldout_predictions[i])])[0] for i in range(data.n_trials)]
    ranked = sorted(candidates, key=lambda c: c.heldout_rms)
    earning = [c for c in ranked if c is not baseline and earns_parameters(c, baseline)]
    chosen = baseline
    if earning:
        tied = [c for c in earning if c.heldout_rms <= earning[0].heldout_rms * (1 + TIE_MARGIN)]
        chosen = min(tied, key=lambda c: (c.n_params, c.heldout_rms))
    others = [c for c in ranked if c is not chosen]
    runner_up = others[0] if others else None

    message = "no refit (baseline)"
    if chosen is not baseline:
        ext = next(e for e in fitted if e.name == chosen.name)
        full = next(p for p in problems if p.tag == (ext.name, 0))
        chosen.parameters, message = _final_fit(model, data, full, method, final_dt, lambda k: tick("final fit (accurate step)", 17 + min(k, 8)))
    tick("done", progress_total)

    ranked = sorted(candidates, key=lambda c: c.heldout_rms)
    ext_per = chosen.heldout_rms_by_output
    report = {
        "cause": chosen.name,
        "parameters": {k: _round(v) for k, v in chosen.parameters.items()},
        "baseline_rms_rad": {k: _round(v) for k, v in baseline.heldout_rms_by_output.items()},
        "extended_rms_rad": {k: _round(v) for k, v in ext_per.items()},
        "gain": _round(baseline.heldout_rms / chosen.heldout_rms if chosen.heldout_rms > 0 else float("inf")),
        "validation": validation,
        "candidates": [
            {"cause": c.name, "heldout_rms_rad": _round(c.heldout_rms), "parameters": {k: _round(v) for k, v in c.parameters.items()}}
            for c in ranked
        ],
    }
    return Diagnosis(
        report=report,
        dataset=dataset,
        noise=est,
        data=data,
        outputs=outputs,
        candidates=ranked,
        chosen=chosen,
        baseline=baseline,
        runner_up=runner_up,
        folds=folds,
        seconds=time.perf_counter() - t_start,
        n_simulated_rows=sim.n_rows,
        final_fit_message=message,
        baseline_as_heard=baseline_as_heard,
    )


def _final_fit(model, data, searched: fitting.Problem, method, dt, on_eval) -> tuple[dict[str, float], str]:
    """Refit on all trials with scipy least_squares (soft-L1) at the accurate step, from the search result."""
    prob = fitting.Problem(searched.extension, searched.train, searched.base, searched.f_scale, data, searched.timing_prior_s, searched.sigma)
    sim = fitting.Simulator(model, data, method, dt)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    n = [0]

    def evaluate(z):
        key = np.asarray(z, float).tobytes()
        if key not in cache:
            rows = prob.rows_for(z)
            r, J = prob.residuals_and_jacobian(data, sim.run(rows), z)
            cache.clear()
            cache[key] = (r, J)
            n[0] += 1
            on_eval(n[0])
        return cache[key]

    z0 = np.clip(np.asarray(searched.x, float), prob.lo, prob.hi)
    sol = least_squares(
        lambda z: evaluate(z)[0],
        z0,
        jac=lambda z: evaluate(z)[1],
        bounds=(prob.lo, prob.hi),
        loss="soft_l1",
        f_scale=prob.f_scale,
        x_scale=prob.hi - prob.lo,
        max_nfev=8,
        xtol=1e-5,
        ftol=1e-6,
    )
    return prob.shared(sol.x), f"scipy least_squares: {sol.message} ({sol.nfev} evaluations)"


def score(diagnosis: Diagnosis, extension_name: str, values: dict[str, float], dt: float | None = SEARCH_DT, method: str = "rk4", timing_prior_s: float = TIMING_PRIOR_S) -> tuple[float, dict[str, float]]:
    """RMS of a given extension with given parameter values on every trial, scored exactly like the
    candidates' held-out RMS (same usable samples, same event-time calibration).

    No shared parameter is fitted, so every trial is held-out: this is how an
    oracle (the true model with the true parameters) is scored.
    """
    ext = next(e for e in targets.load_extensions([extension_name]))
    model = targets.measured_model(ext.target)
    ds = diagnosis.dataset
    base = model.base_params(ds.parameters, ds.shot_to_departure_s)
    sim = fitting.Simulator(model, diagnosis.data, method, dt)
    sigma = diagnosis.noise.sigma if diagnosis.noise.sigma > 0 else 1e-4
    items = [(i, ext, values) for i in range(diagnosis.data.n_trials)]
    pred = calibrated_predictions(sim, diagnosis.data, base, items, F_SCALE_SIGMAS * max(sigma, 1e-4), sigma, timing_prior_s)
    allr, per = _rms([diagnosis.data.residuals(i, pred[i]) for i in range(diagnosis.data.n_trials)])
    return allr, dict(zip(diagnosis.outputs, per))
