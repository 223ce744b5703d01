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
5. Selection: the best held-out RMS wins if it beats the baseline by more
   than ``REL_MARGIN``; otherwise ``none``. Among candidates within
   ``TIE_MARGIN`` of the best, the one with fewer parameters is preferred.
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
MAX_LOTO_TRIALS = 10  # more trials than this: 5-fold cross-validation instead of leave-one-out


@dataclass
class Candidate:
    name: str
    n_params: int
    parameters: dict[str, float]  # fitted on all trials
    heldout_rms: float  # pooled over angles
    heldout_rms_by_output: dict[str, float]
    heldout_predictions: list[np.ndarray]  # per trial (G, K) on the shared grid, from the fold that held it out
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


def _round(x: float, sig: int = 4) -> float:
    return float(f"{x:.{sig}g}") if math.isfinite(x) else x


def diagnose(
    dataset: str | Path | MeasuredDataset,
    extension_names: list[str] | None = None,
    method: str = "rk4",
    search_dt: float = SEARCH_DT,
    final_dt: float | None = None,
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
    b_all, b_per = _rms(base_res)
    none_ext = next((e for e in extensions if not e.parameters), None)
    fitted = [e for e in extensions if e.parameters]
    baseline = Candidate(none_ext.name if none_ext else "none", 0, {}, b_all, dict(zip(outputs, b_per)), list(base_pred))

    # Coarse grid: per trial costs, so every fold picks its own start from its training trials only.
    grid = fitting.coarse_costs(sim, data, fitted, base, f_scale)
    tick("coarse grid", 2)

    problems, starts = [], []
    all_trials = np.arange(data.n_trials)
    for ext in fitted:
        pts, costs = grid[ext.name]
        for f_idx, held in enumerate([None] + folds):
            train = all_trials if held is None else np.setdiff1d(all_trials, held)
            problems.append(fitting.Problem(ext, train, base, f_scale, tag=(ext.name, f_idx)))
            starts.append(pts[int(np.argmin(costs[:, train].sum(axis=1)))])

    def lm_tick(it: int, n_pending: int) -> None:
        tick(f"fitting ({n_pending} of {len(problems)} fits running)", 2 + min(it, 14))

    fitting.fit_batched(sim, data, problems, starts, on_iteration=lm_tick)
    tick("held-out predictions", 17)

    # Held-out predictions: each fold's fit predicts the trials it did not see.
    rows, where = [], []
    for p in problems:
        ext_name, f_idx = p.tag
        if f_idx == 0:
            continue
        for i in folds[f_idx - 1]:
            where.append((ext_name, int(i)))
            rows.append((int(i), p.params_for(p.x)))
    preds = sim.run(rows)
    held_pred: dict[str, list] = {e.name: [None] * data.n_trials for e in fitted}
    for (name, i), pr in zip(where, preds):
        held_pred[name][i] = pr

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
                dict(zip(full.names, map(float, full.x))),
                h_all,
                dict(zip(outputs, h_per)),
                held_pred[ext.name],
                [dict(zip(p.names, map(float, p.x))) for p in mine[1:]],
            )
        )
    ranked = sorted(candidates, key=lambda c: c.heldout_rms)
    best = ranked[0]
    tied = [c for c in ranked if c.heldout_rms <= best.heldout_rms * (1 + TIE_MARGIN)]
    best = min(tied, key=lambda c: (c.n_params, c.heldout_rms))
    chosen = best if (best is not baseline and best.heldout_rms < (1 - REL_MARGIN) * baseline.heldout_rms) else baseline
    others = [c for c in ranked if c is not chosen]
    runner_up = others[0] if others else None

    message = "no refit (baseline)"
    if chosen is not baseline:
        ext = next(e for e in fitted if e.name == chosen.name)
        full = next(p for p in problems if p.tag == (ext.name, 0))
        chosen.parameters, message = _final_fit(model, data, ext, base, full.x, f_scale, method, final_dt, lambda k: tick("final fit (accurate step)", 17 + min(k, 8)))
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
    )


def _final_fit(model, data, ext, base, x0, f_scale, method, dt, on_eval) -> tuple[dict[str, float], str]:
    """Refit on all trials with scipy least_squares (soft-L1) at the accurate step, from the search result."""
    names = [p.name for p in ext.parameters]
    lo = np.array([p.low for p in ext.parameters], float)
    hi = np.array([p.high for p in ext.parameters], float)
    prob = fitting.Problem(ext, np.arange(data.n_trials), base, f_scale)
    sim = fitting.Simulator(model, data, method, dt)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
    n = [0]

    def evaluate(x):
        key = np.asarray(x, float).tobytes()
        if key not in cache:
            h = prob.fd_steps(x)
            cols = [x] + [x + np.eye(len(x))[j] * h[j] for j in range(len(x))]
            rows = [(int(i), prob.params_for(xc)) for xc in cols for i in prob.train]
            preds = sim.run(rows)
            nt = len(prob.train)
            rs = [fitting._stacked_residuals(data, prob.train, preds[c * nt : (c + 1) * nt]) for c in range(len(cols))]
            J = np.stack([(rs[j + 1] - rs[0]) / h[j] for j in range(len(x))], axis=1)
            cache.clear()
            cache[key] = (rs[0], J)
            n[0] += 1
            on_eval(n[0])
        return cache[key]

    x0 = np.clip(np.asarray(x0, float), lo, hi)
    sol = least_squares(
        lambda x: evaluate(x)[0],
        x0,
        jac=lambda x: evaluate(x)[1],
        bounds=(lo, hi),
        loss="soft_l1",
        f_scale=f_scale,
        x_scale=hi - lo,
        max_nfev=8,
        xtol=1e-5,
        ftol=1e-6,
    )
    return dict(zip(names, map(float, sol.x))), f"scipy least_squares: {sol.message} ({sol.nfev} evaluations)"
