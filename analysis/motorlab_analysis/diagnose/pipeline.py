"""`diagnose`: compare the baseline with measured trials, name the cause, fit it, check it reaches the noise floor.

Steps (docs/diagnose.md explains the choices and states the margins):

1. Read the dataset; estimate the noise per output and flag gross outliers
   from the data alone (noise.py), so every model is scored on the same samples.
2. Baseline: every trial simulated with the nominal parameters; held-out by
   construction (nothing is fitted but each trial's own heard-time offsets).
3. Named causes, one at a time: a coarse grid (one batched simulation for
   all) gives every fit its start, chosen on that fit's training trials;
   then one batched robust Levenberg-Marquardt fits every cause on all
   trials and on every cross-validation fold (evaluation.py).
4. Combinations (selection.py): when the best single cause is not within
   the earning margin of the noise, pairs (then triples) of the causes that earned their parameters
   alone are fitted jointly, starting from the single fits; a combination
   is named only when every member earns its place on held-out trials.
5. Discovery (discovery.py): when the best named cause or combination is not
   within the earning margin of the noise (adequacy.beyond_reach), forward
   stepwise selection of library terms added to the baseline. The terms are
   the verdict when they reach the floor and the named model does not, or
   beat it by more than the tie margin (pipeline._final_model).
6. The final model is refitted at the accurate step on all trials and on
   every fold, and scored again on held-out trials, with the heard shot
   times as recorded and after calibrating the held-out trials' own heard
   times: the reported parameters, RMS, gain and noise-floor verdict all
   come from these accurate-step fits.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from motorlab.errors import BadInput

from ..measured_data import MeasuredDataset, read_dataset
from . import adequacy, discovery, fitting, noise, selection, targets
from .evaluation import Candidate, Context, Joint, baseline as score_baseline, calibrated_predictions, cross_validate, score as score_predictions
from .selection import REL_MARGIN, TIE_MARGIN  # noqa: F401  (re-exported: the report and docs quote them)

F_SCALE_SIGMAS = 3.0  # soft-L1 is quadratic out to ~3 noise sigmas, linear beyond
SEARCH_DT = 1.0 / 120.0  # rk4 step while searching (~1e-5 rad from the accurate one, << noise)
TIMING_PRIOR_S = 0.003  # s, prior width of heard-event time errors ("a few ms" of jitter)
MAX_LOTO_TRIALS = 10  # more trials than this: 5-fold cross-validation instead of leave-one-out
FINAL_MAX_EVALS = 6  # LM evaluations of the accurate-step refit (it starts from the converged search fits)
STAGES = ("noise and outliers", "baseline", "coarse grid", "single causes", "pairs", "triples",
          "discovery round 1", "discovery round 2", "discovery round 3", "final refit (accurate step)")


def write_extension(diagnosis: "Diagnosis", path: str | Path) -> Path:
    """The final model as the target's model-extension file (named, compound or discovered; ``none``: the baseline).

    For ``unexplained`` the closest model tried is written (the report's ``closest``), so the
    file always simulates what ``extended_rms_rad`` scored."""
    rep, model = diagnosis.report, targets.measured_model(diagnosis.target)
    cause, params, terms = diagnosis.model_verdict
    if cause == "discovered" and params:  # terms beside named causes: the file names the causes it applies
        cause = "+".join(sorted(m.name for m in discovery.members_of(diagnosis.chosen) if not discovery.is_term(m)))
    terms = [(t.form, t.coordinate, float(v)) for t, v in terms]
    fitted_on = {
        "dataset": str(diagnosis.dataset.path),
        "verdict": rep["cause"],
        "at_noise_floor": rep["at_noise_floor"],
        "extended_rms_rad": rep["extended_rms_rad"],
        "noise_rms_rad": rep["noise_rms_rad"],
        "nominal_parameters": dict(diagnosis.dataset.parameters),
        "shot_to_departure_s": diagnosis.dataset.shot_to_departure_s,
    }
    return model.write_extension(path, cause, params, terms, fitted_on)


@dataclass
class Diagnosis:
    report: dict
    dataset: MeasuredDataset
    noise: noise.NoiseEstimate
    noise_by_output: dict[str, float]
    data: fitting.TrialData
    outputs: tuple[str, ...]
    candidates: list[Candidate]  # every model evaluated at the search step, best held-out first
    chosen: Candidate  # the final model, refitted and scored at the accurate step
    baseline: Candidate  # scored at the accurate step
    runner_up: Candidate | None
    folds: list[np.ndarray]
    seconds: float
    n_simulated_rows: int
    final_fit_message: str
    at_noise_floor: bool
    terms: list[tuple[Any, float]] = field(default_factory=list)  # (library term, coefficient) when discovered
    discovery: discovery.Discovery | None = None
    target: str = ""
    model_verdict: tuple = ("none", {}, [])  # (cause, parameters unrounded, [(term, coefficient)]) of the final model
    stage_seconds: dict[str, float] = field(default_factory=dict)

    @property
    def baseline_as_heard(self) -> tuple[float, dict[str, float]]:
        return self.baseline.as_heard.pooled, self.baseline.as_heard.by_output


def make_folds(n_trials: int) -> tuple[list[np.ndarray], str]:
    if n_trials < 2:
        raise BadInput(f"the dataset has {n_trials} trial; held-out validation needs at least 2 trials listed under 'trials'")
    if n_trials <= MAX_LOTO_TRIALS:
        return [np.array([i]) for i in range(n_trials)], "leave-one-trial-out"
    return [np.asarray(f) for f in np.array_split(np.arange(n_trials), 5)], "5-fold"


def _round(x: float, sig: int = 4) -> float:
    return float(f"{x:.{sig}g}") if math.isfinite(x) else x


def _rounded(d: dict[str, float]) -> dict[str, float]:
    return {k: _round(v) for k, v in d.items()}


class _Progress:
    """Stage-by-stage progress for the terminal: (label, done, total) with total = len(STAGES)."""

    def __init__(self, on_progress):
        self.on_progress, self.stage = on_progress, 0
        self.seconds: dict[str, float] = {}  # wall time per stage, for the benchmark
        self._t, self._name = time.perf_counter(), None

    def enter(self, stage: str | None) -> None:
        now = time.perf_counter()
        if self._name is not None:
            self.seconds[self._name] = self.seconds.get(self._name, 0.0) + now - self._t
        self._t, self._name = now, stage
        if stage is None:
            return
        self.stage = STAGES.index(stage)
        self.show(stage, 0)

    def show(self, label: str, it: int) -> None:
        if self.on_progress:
            self.on_progress(label, self.stage + min(it, 14) / 15.0, float(len(STAGES)))

    def iteration(self, label: str, it: int, n_running: int) -> None:
        self.show(f"{label} ({n_running} fits running)", it)


def _single_starts(grid, ext, folds, n_trials) -> list[np.ndarray]:
    """Start of each fit (all trials, then each fold): the grid point best on that fit's own training trials."""
    pts, costs = grid[ext.name]
    all_trials = np.arange(n_trials)
    trains = [all_trials] + [np.setdiff1d(all_trials, f) for f in folds]
    return [pts[int(np.argmin(costs[:, tr].sum(axis=1)))] for tr in trains]


def _joint_starts(model: Joint, parts: list[Candidate]) -> list[np.ndarray]:
    """Each fit of a joint model starts from its members' fits on the same trials."""
    n_fits = 1 + len(parts[0].fold_parameters)
    out = []
    for f in range(n_fits):
        values = {}
        for c in parts:
            values.update(c.parameters if f == 0 else c.fold_parameters[f - 1])
        out.append(np.array([values[p.name] for p in model.parameters], float))
    return out


def _combinations(ctx, plan, by_members, by_name, stage) -> list[Candidate]:
    models, starts = [], []
    for names in plan:
        model = Joint([by_name[n].model for n in names])
        # start from the best fit of all members but one (pair_plan fits every pair a triple needs), and the one alone
        subs = [(tuple(n for n in names if n != left), left) for left in names]
        sub, left = min(((k, x) for k, x in subs if k in by_members), key=lambda kx: by_members[kx[0]].heldout.pooled)
        parts = [by_members[sub], by_name[left]]
        models.append(model)
        starts.append(_joint_starts(model, parts))
    cands = cross_validate(ctx, models, starts, stage=stage) if models else []
    for c in cands:
        by_members[selection.members(c)] = c
    return cands


@dataclass
class _Run:
    """What every stage reads: the target model, the data, the folds, the noise floor, the search context."""

    model: Any
    dataset: MeasuredDataset
    base: Any
    outputs: tuple[str, ...]
    est: noise.NoiseEstimate
    sigma: float
    floor: dict[str, float]
    data: fitting.TrialData
    folds: list[np.ndarray]
    validation: str
    ctx: Context


@dataclass
class _Search:
    """The named-cause search: every model evaluated, the valid ones, the best valid one."""

    base_c: Candidate
    evaluated: list[Candidate]
    best: Candidate
    found: discovery.Discovery | None = None


def _target(extension_names):
    extensions = targets.load_extensions(extension_names)
    target_names = sorted({e.target for e in extensions})
    if len(target_names) != 1:
        raise BadInput(f"installed model extensions belong to several targets {target_names}; choose extensions of one target")
    return extensions, target_names[0]


def _prepare(dataset, model, method, search_dt, timing_prior_s, progress) -> _Run:
    """Read the dataset, estimate noise and outliers from the data alone, and build the search context."""
    if not isinstance(dataset, MeasuredDataset):
        dataset = read_dataset(dataset, known_parameters=model.parameter_names)
    base = model.base_params(dataset.parameters, dataset.shot_to_departure_s, where=str(Path(dataset.path) / "dataset.yaml"))
    outputs = tuple(model.outputs)
    progress.enter("noise and outliers")
    trials = dataset.trials
    est = noise.estimate([tr.t for tr in trials], [tr.angles for tr in trials], model.periods)
    sigma = est.sigma if math.isfinite(est.sigma) and est.sigma > 0 else 1e-4
    floor = {k: (s if math.isfinite(s) and s > 0 else 1e-4) for k, s in zip(outputs, est.sigma_by_output)}
    data = fitting.TrialData.build([tr.shots for tr in trials], [tr.t for tr in trials], [tr.angles for tr in trials], est.masks, model.periods)
    folds, validation = make_folds(data.n_trials)
    ctx = Context(fitting.Simulator(model, data, method, search_dt), data, base, folds, F_SCALE_SIGMAS * max(sigma, 1e-4), sigma,
                  timing_prior_s, outputs, on_iteration=progress.iteration)
    return _Run(model, dataset, base, outputs, est, sigma, floor, data, folds, validation, ctx)


def _named_search(run: _Run, extensions, progress) -> _Search:
    """Baseline, single causes from a coarse grid, then pairs and triples while the best valid model misses the floor."""
    ctx, data = run.ctx, run.data
    progress.enter("baseline")
    base_c = score_baseline(ctx)
    fitted = [e for e in extensions if e.parameters]
    progress.enter("coarse grid")
    grid = fitting.coarse_costs(ctx.sim, data, fitted, run.base, ctx.f_scale)
    progress.enter("single causes")
    singles = cross_validate(ctx, fitted, [_single_starts(grid, e, run.folds, data.n_trials) for e in fitted], stage="single causes")
    by_name = {c.name: c for c in singles}
    by_members: dict[tuple[str, ...], Candidate] = {(): base_c, **{(c.name,): c for c in singles}}
    evaluated = [base_c, *singles]
    valid = [base_c] + [c for c in singles if selection.beats(c, base_c)]
    best = selection.pick(valid)
    combos: list[Candidate] = []
    for stage in ("pairs", "triples"):  # each only while a combination could still earn against the best valid model
        if adequacy.beyond_reach(best, run.floor):
            break
        progress.enter(stage)
        plan = selection.pair_plan(singles, base_c) if stage == "pairs" else selection.triple_plan(combos, by_members)
        combos = _combinations(ctx, plan, by_members, by_name, stage)
        evaluated += combos
        valid += [c for c in combos if selection.every_member_earns(c, by_members)]
        best = selection.pick(valid)
    return _Search(base_c, evaluated, best)


def _discover(run: _Run, search: _Search, progress) -> None:
    """Library terms, while the best named model is not beyond reach of a better one: first added to
    the baseline; when that does not get beyond reach and a named model earned, added to that model
    too (a named cause the library cannot express, beside a term). Of the two, ``selection.pick``'s."""
    library = tuple(getattr(run.model, "terms", ()))
    if not library or adequacy.beyond_reach(search.best, run.floor):
        return
    starts = [search.base_c] + ([search.best] if search.best is not search.base_c else [])
    results: list[discovery.Discovery] = []
    for start in starts:
        results.append(discovery.discover(run.ctx, library, start, run.floor, on_round=lambda k: progress.enter(f"discovery round {k + 1}")))
        if results[-1].terms and adequacy.beyond_reach(results[-1].best, run.floor):
            break
    for r in results:  # the backward pass refitted the named model better than its search fit (out of a poor minimum)
        if not r.terms and r.best is not search.base_c and r.best.heldout.pooled < search.best.heldout.pooled:
            search.best = r.best
            search.evaluated.append(r.best)
    with_terms = [r for r in results if r.terms]
    found = next(r for r in with_terms if r.best is selection.pick([w.best for w in with_terms])) if with_terms else results[0]
    found.rounds = [row for r in results for row in r.rounds]
    search.found = found
    search.evaluated += [r.best for r in with_terms]


def _final_model(search: _Search, floor: dict[str, float]) -> tuple[Candidate, str]:
    """The verdict at the search step: (model to refit, "named" | "discovered" | "unexplained").

    Discovered terms (which earned against the baseline step by step) replace the best named model
    when they reach the floor and the named one does not, or when both do and the terms' held-out RMS
    is lower by more than TIE_MARGIN: the same rule ``selection.pick`` applies among named models,
    with a tie going to the named cause. Otherwise a named model at the floor is the verdict."""
    best, found = search.best, search.found
    disc = found.best if found is not None and found.terms else None
    if disc is not None and adequacy.at_floor(disc, floor):
        if not adequacy.at_floor(best, floor) or disc.heldout.pooled * (1 + TIE_MARGIN) < best.heldout.pooled:
            return disc, "discovered"
    if adequacy.at_floor(best, floor):
        return best, "named"
    return min([best] + ([disc] if disc is not None else []), key=lambda c: c.heldout.pooled), "unexplained"


def _refit(run: _Run, final: Candidate, method, final_dt, progress) -> tuple[Context, Candidate, Candidate, str]:
    """The final model refitted at the accurate step on all trials and every fold, from the search fits."""
    progress.enter("final refit (accurate step)")
    fctx = Context(fitting.Simulator(run.model, run.data, method, final_dt), run.data, run.base, run.folds, run.ctx.f_scale, run.sigma,
                   run.ctx.timing_prior_s, run.outputs, on_iteration=progress.iteration)
    base_f = score_baseline(fctx)
    if not final.n_params:
        return fctx, base_f, base_f, "no refit (baseline)"
    starts = [np.array([final.parameters[p.name] for p in final.model.parameters])] + [
        np.array([fp[p.name] for p in final.model.parameters]) for fp in final.fold_parameters]
    chosen = cross_validate(fctx, [final.model], [starts], stage="final refit (accurate step)", max_evals=FINAL_MAX_EVALS)[0]
    return fctx, base_f, chosen, f"final fit at the accurate step ({method}, dt = {final_dt or 'default'}) on all trials and every fold, from the search fits"


def _terms(term_values) -> list[dict]:
    return [t.as_dict(_round(c)) for t, c in term_values]


def _report(run: _Run, search: _Search, kind: str, fctx, base_f: Candidate, chosen: Candidate, verdict, at_floor: bool) -> dict:
    cause, parameters, term_values = ("unexplained", {}, []) if kind == "unexplained" else verdict
    ctx = run.ctx
    report = {
        "cause": cause,
        "parameters": _rounded(parameters),
        "terms": _terms(term_values),
        "baseline_rms_rad": _rounded(base_f.heldout.by_output),
        "baseline_rms_as_heard_rad": _rounded(base_f.as_heard.by_output),
        "extended_rms_rad": _rounded(chosen.heldout.by_output),
        "extended_rms_as_heard_rad": _rounded(chosen.as_heard.by_output),
        "noise_rms_rad": _rounded(run.floor),
        "at_noise_floor": bool(at_floor),
        "gain": _round(base_f.heldout.pooled / chosen.heldout.pooled if chosen.heldout.pooled > 0 else float("inf")),
        "validation": run.validation,
        "selection": {"rel_margin": REL_MARGIN, "tie_margin": TIE_MARGIN, "floor_factor": adequacy.FLOOR_FACTOR,
                      "timing_prior_s": ctx.timing_prior_s, "search_dt_s": ctx.sim.dt},
        "candidates": [
            {"cause": c.name, "heldout_rms_rad": _round(c.heldout.pooled), "heldout_rms_as_heard_rad": _round(c.as_heard.pooled),
             "parameters": _rounded(c.parameters)}
            for c in sorted(search.evaluated, key=lambda c: c.heldout.pooled)
        ],
    }
    if kind == "unexplained":
        report["gap"] = adequacy.gap(fctx, chosen, run.floor, [[t for t, _ in s] for s in run.data.shots])
        report["closest"] = {"cause": verdict[0], "parameters": _rounded(verdict[1]), "terms": _terms(verdict[2]), "model": chosen.name}
    if search.found is not None:
        report["discovery"] = [{**r, "heldout_rms_rad": _round(r["heldout_rms_rad"])} for r in search.found.rounds]
    return report


def diagnose(
    dataset: str | Path | MeasuredDataset,
    extension_names: list[str] | None = None,
    method: str = "rk4",
    search_dt: float = SEARCH_DT,
    final_dt: float | None = None,
    timing_prior_s: float = TIMING_PRIOR_S,
    discover_terms: bool = True,
    on_progress: Callable[[str, float, float], None] | None = None,
) -> Diagnosis:
    """Diagnose a measured dataset (folder or already read). ``final_dt=None``: the integrator's default step."""
    t_start = time.perf_counter()
    progress = _Progress(on_progress)
    extensions, target = _target(extension_names)
    model = targets.measured_model(target)
    run = _prepare(dataset, model, method, search_dt, timing_prior_s, progress)
    search = _named_search(run, extensions, progress)
    if discover_terms:
        _discover(run, search, progress)
    final, kind = _final_model(search, run.floor)
    fctx, base_f, chosen, message = _refit(run, final, method, final_dt, progress)
    at_floor = adequacy.at_floor(chosen, run.floor)
    verdict = _verdict(chosen, model, run.base)  # what the final model is, in the spec's terms
    report = _report(run, search, kind, fctx, base_f, chosen, verdict, at_floor)
    progress.show("done", 15)
    progress.enter(None)
    ranked = sorted(search.evaluated, key=lambda c: c.heldout.pooled)
    others = [c for c in ranked if c.name != chosen.name]
    return Diagnosis(
        report=report, dataset=run.dataset, noise=run.est, noise_by_output=run.floor, data=run.data, outputs=run.outputs,
        candidates=ranked, chosen=chosen, baseline=base_f, runner_up=others[0] if others else None, folds=run.folds,
        seconds=time.perf_counter() - t_start, n_simulated_rows=run.ctx.sim.n_rows + fctx.sim.n_rows, final_fit_message=message,
        at_noise_floor=at_floor, terms=[] if kind == "unexplained" else verdict[2], discovery=search.found, target=target,
        model_verdict=verdict, stage_seconds=progress.seconds,
    )


def _verdict(chosen: Candidate, model: Any, base: Any) -> tuple[str, dict[str, float], list]:
    """(cause, named parameters, [(term, coefficient)]) of a model, in the spec's terms.

    Terms with named causes beside them (discovery started from a named model): ``discovered``, with
    the named causes' parameters in ``parameters`` and the rest in ``terms``, unless the terms
    re-express other named causes, when the whole is that compound cause."""
    members = discovery.members_of(chosen)
    terms = [m for m in members if discovery.is_term(m)]
    if not terms:  # the baseline or named causes
        return chosen.name, dict(chosen.parameters), []
    named = [m for m in members if not discovery.is_term(m)]
    named_params = {p.name: chosen.parameters[p.name] for m in named for p in m.parameters}
    coefficients = {t.name: chosen.parameters[t.name] for t in terms}
    equivalent = model.named_equivalent(coefficients, base) if hasattr(model, "named_equivalent") else None
    if equivalent is not None and not set(equivalent[0].split("+")) & {m.name for m in named}:
        # a term set that re-expresses a named cause is reported as that cause
        names = sorted(equivalent[0].split("+") + [m.name for m in named])
        return "+".join(names), {**named_params, **equivalent[1]}, []
    return "discovered", named_params, [(t, chosen.parameters[t.name]) for t in terms]


def score(diagnosis: Diagnosis, extension: Any, values: dict[str, float], dt: float | None = SEARCH_DT, method: str = "rk4",
          timing_prior_s: float = TIMING_PRIOR_S) -> tuple[float, dict[str, float]]:
    """RMS of a given model (an extension name or object: anything with ``apply``) with given values on
    every trial, scored exactly like the candidates' held-out RMS (same usable samples, same
    event-time calibration). Nothing shared is fitted, so every trial is held-out: this is how an
    oracle (the true model with the true parameters) is scored."""
    ext = next(iter(targets.load_extensions([extension]))) if isinstance(extension, str) else extension
    model = targets.measured_model(ext.target)
    ds = diagnosis.dataset
    base = model.base_params(ds.parameters, ds.shot_to_departure_s)
    sigma = diagnosis.noise.sigma if diagnosis.noise.sigma > 0 else 1e-4
    ctx = Context(fitting.Simulator(model, diagnosis.data, method, dt), diagnosis.data, base, diagnosis.folds, F_SCALE_SIGMAS * max(sigma, 1e-4),
                  sigma, timing_prior_s, diagnosis.outputs)
    pred = calibrated_predictions(ctx, [(i, ext, values) for i in range(diagnosis.data.n_trials)])
    s = score_predictions(ctx, pred)
    return s.pooled, s.by_output
