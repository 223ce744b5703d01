"""The shooter model's parameters fitted from the shots in a set of session logs.

What is fitted, by maximum likelihood under the model's own rules
(plugins/sensors/simrig/shooter.py; the shots reconstructed by :mod:`.shots`):

* timing: the lognormal reaction time (``reaction_median_s``) from each
  trial's first shot, ``t1 = display_lag + reaction + swing + trigger`` (from
  the activator's hit instead of ``display_lag`` where the rig showed the held
  star in the activator delay, shots in the delay included), and
  the lognormal decision time between shots (``decision_median_s``) from the
  intervals between consecutive shots, ``dt = pulse + decision + swing +
  trigger``, with their one shared spread (``reaction_sigma``). The swing
  takes Fitts' law with the logged ``fitts_a_s``/``fitts_b_s`` and the
  ``trigger_s``: the constant parts cannot be told apart from the decision
  time by shot times alone, so they are kept. An interval at the cadence
  limit (``min_shot_interval_s``) only bounds the decision time (censored);
  an interval in which the shooter had to wait for a miss to show
  (every plate up was just shot at) is left out;
* aiming: the endpoint scatter around the model's lead point, SD per axis =
  ``noise_floor_px + noise_gain x swing amplitude``, with gross errors
  (``lapse_rate``: a flinch 2-5 plate radii off) as a mixture.

The miss rate is the model's outcome, not a parameter: it is reported as
observed (misses / shots), beside the scatter around the plate centres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from motorlab.errors import BadInput
from sensors.simrig.shooter import ShooterConfig

from .engagement import _fitts
from .shots import ShotModel, TrialShots, model_shots, read_logs

TIMING = ("reaction_median_s", "decision_median_s", "reaction_sigma")
AIMING = ("noise_floor_px", "noise_gain", "lapse_rate")
MIN_SAMPLES = 5  # fewer and a parameter keeps its setting
CADENCE_EPS_S = 1e-4


@dataclass
class ShooterFit:
    config: ShooterConfig  # the base shooter with the fitted values
    fitted: dict[str, float]
    counts: dict[str, int]
    observed: dict[str, float]
    kept: list[str] = field(default_factory=list)  # asked for but too few samples

    def describe(self) -> str:
        c = self.counts
        head = (f"shooter fitted from {c['shots']} shots in {c['trials']} trials of {c['logs']} log(s): "
                + ", ".join(f"{k} {v:.4g}" for k, v in self.fitted.items()))
        basis = (f"(reaction from {c['first_shots']} first shots; decision from {c['intervals']} intervals, "
                 f"{c['censored']} at the cadence limit, {c['waits']} waits left out; aim from {c['aim_shots']} shots)")
        obs = (f"observed: {self.observed['miss_per_shot']:.3f} misses per shot, scatter around the plate centres "
               f"{self.observed['centre_rms_px']:.1f} px RMS per axis")
        kept = f"; too few samples, kept from the settings: {', '.join(self.kept)}" if self.kept else ""
        return f"{head}\n  {basis}{kept}\n  {obs}"

    def as_dict(self) -> dict:
        return {"fitted": self.fitted, "counts": self.counts, "observed": self.observed, "kept": self.kept,
                "shooter": {k: getattr(self.config, k) for k in ShooterConfig.__dataclass_fields__}}


# -- timing ------------------------------------------------------------------


def _move(m: ShotModel) -> np.ndarray:
    """Decision to shot: the Fitts swing plus the trigger time."""
    return _fitts(m.trial.sc, m.amp) + m.trial.sc.shooter.trigger_s


def _waited(tr: TrialShots, k: int) -> bool:
    """Whether at shot k-1's next decision every plate still up had just been shot at (a wait for a miss)."""
    cfg = tr.sc.shooter
    t_ready = tr.t[k - 1] + cfg.pulse_s + cfg.decision_median_s
    down = {int(p) for p, h in zip(tr.plate[:k], tr.hit[:k]) if h}
    if tr.sc.plate4_at_zero:
        down.add(3)
    last = {int(p): t for p, t in zip(tr.plate[:k], tr.t[:k])}
    up = [p for p in range(5) if p not in down]
    return bool(up) and all(p in last and t_ready < last[p] + cfg.confirm_s for p in up)


def timing_samples(models: list[ShotModel]) -> dict[str, np.ndarray | int]:
    """Reaction times, decision times and upper bounds of censored decision times (s)."""
    reaction, decision, upper, waits = [], [], [], 0
    for m in models:
        tr, cfg = m.trial, m.trial.sc.shooter
        move = _move(m)
        if len(tr.t) and np.isfinite(move[0]):
            seen_from = tr.sc.display_lag_s if tr.t_visible is None else tr.t_visible
            reaction.append(tr.t[0] - seen_from - move[0])
        for k in range(1, len(tr.t)):
            if not np.isfinite(move[k]):
                continue
            if _waited(tr, k):
                waits += 1
                continue
            gap = tr.t[k] - tr.t[k - 1]
            d = gap - cfg.pulse_s - move[k]
            (upper if gap <= cfg.min_shot_interval_s + CADENCE_EPS_S else decision).append(d)
    return {"reaction": np.array(reaction), "decision": np.array(decision), "upper": np.array(upper), "waits": waits}


def fit_timing(s: dict) -> dict[str, float]:
    """ML lognormal medians of the reaction and decision times with one shared sigma (censoring included)."""
    from scipy.optimize import minimize
    from scipy.stats import norm

    r = np.log(s["reaction"][s["reaction"] > 0])
    d = np.log(s["decision"][s["decision"] > 0])
    u = np.log(s["upper"][s["upper"] > 0])
    have_r, have_d = r.size >= MIN_SAMPLES, d.size + u.size >= MIN_SAMPLES
    if not (have_r or have_d):
        return {}
    mu_r = r.mean() if r.size else 0.0
    mu_d = d.mean() if d.size else (u.mean() if u.size else 0.0)
    pooled = np.concatenate([r - mu_r, d - mu_d]) if r.size + d.size > 1 else np.array([0.2, -0.2])
    x0 = np.array([mu_r, mu_d, math.log(max(pooled.std(), 1e-3))])

    def nll(x):
        m_r, m_d, log_s = x
        sd = math.exp(log_s)
        out = -norm.logpdf(r, m_r, sd).sum() if have_r else 0.0
        if have_d:
            out -= norm.logpdf(d, m_d, sd).sum() + norm.logcdf(u, m_d, sd).sum()
        return out

    x = minimize(nll, x0, method="Nelder-Mead", options={"xatol": 1e-7, "fatol": 1e-9, "maxiter": 4000}).x
    out = {}
    if have_r:
        out["reaction_median_s"] = float(math.exp(x[0]))
    if have_d:
        out["decision_median_s"] = float(math.exp(x[1]))
    if r.size + d.size >= MIN_SAMPLES:
        out["reaction_sigma"] = float(math.exp(x[2]))
    return out


# -- aiming ------------------------------------------------------------------


def aim_samples(models: list[ShotModel]) -> dict[str, np.ndarray]:
    """Per shot: its offset from the model's lead point (px), swing amplitude (px), plate radius (px)."""
    res, amp, radius = [], [], []
    for m in models:
        ok = np.isfinite(m.lead).all(axis=1) & np.isfinite(m.amp)
        res.append(m.trial.xy[ok] - m.lead[ok])
        amp.append(m.amp[ok])
        radius.append(np.full(int(ok.sum()), m.trial.sc.plate_radius_px))
    cat = (lambda a, w: np.concatenate(a) if a else np.empty((0,) * w))  # noqa: E731
    return {"res": cat(res, 2).reshape(-1, 2), "amp": cat(amp, 1), "radius": cat(radius, 1)}


def _aim_nll(x, rho2, amp, radius):
    f, g, p = x
    sd = f + g * amp
    gauss = np.exp(-0.5 * rho2 / sd**2) / (2 * math.pi * sd**2)
    # A lapse: uniform in distance over 2-5 radii (blurred by the noise), uniform in direction.
    rho = np.sqrt(rho2)
    lo, hi = 2.0 * radius - 2.0 * sd, 5.0 * radius + 2.0 * sd
    lapse = np.where((rho >= lo) & (rho <= hi), 1.0 / (2 * math.pi * np.maximum(rho, 1e-9) * (hi - lo)), 0.0)
    return -np.sum(np.log((1 - p) * gauss + p * lapse + 1e-300))


def fit_aim(s: dict) -> dict[str, float]:
    from scipy.optimize import minimize

    if len(s["amp"]) < MIN_SAMPLES:
        return {}
    rho2 = (s["res"] ** 2).sum(axis=1)
    core = rho2 <= np.percentile(rho2, 90)
    sd0 = math.sqrt(max(rho2[core].mean() / 2.0, 1e-4))
    best = None
    for g0 in (0.0, 0.02):  # two starts: the likelihood can be flat along floor vs gain
        x0 = np.array([max(sd0 - g0 * s["amp"].mean(), 0.05), g0, 0.02])
        r = minimize(_aim_nll, x0, args=(rho2, s["amp"], s["radius"]), method="L-BFGS-B",
                     bounds=[(0.01, 500.0), (0.0, 2.0), (0.0, 0.5)])
        if best is None or r.fun < best.fun:
            best = r
    f, g, p = best.x
    return {"noise_floor_px": float(f), "noise_gain": float(g), "lapse_rate": float(p)}


# -- together ----------------------------------------------------------------


def observed(models: list[ShotModel]) -> dict[str, float]:
    shots = sum(len(m.trial.t) for m in models)
    hits = sum(int(m.trial.hit.sum()) for m in models)
    off = np.concatenate([m.trial.xy - m.centre for m in models]) if models else np.empty((0, 2))
    off = off[np.isfinite(off).all(axis=1)]
    return {"miss_per_shot": 1.0 - hits / shots if shots else float("nan"),
            "centre_rms_px": float(np.sqrt(np.mean(off**2))) if off.size else float("nan")}


def fit_shooter(paths: list, base: ShooterConfig | None = None) -> ShooterFit:
    """Fit the shooter to the shots of the logs at ``paths``; ``base`` supplies the parameters not fitted."""
    trials = read_logs(paths)
    models = model_shots(trials)
    if not models:
        raise BadInput(f"{', '.join(map(str, paths))}: no motion shot in these logs; nothing to fit the shooter to")
    timing = timing_samples(models)
    aim = aim_samples(models)
    fitted = {**fit_timing(timing), **fit_aim(aim)}
    fitted = {k: fitted[k] for k in (*TIMING, *AIMING) if k in fitted}
    counts = {"logs": len({t.log for t in trials}), "trials": len(models), "shots": sum(len(m.trial.t) for m in models),
              "first_shots": int((timing["reaction"] > 0).sum()), "intervals": int(len(timing["decision"]) + len(timing["upper"])),
              "censored": int(len(timing["upper"])), "waits": int(timing["waits"]), "aim_shots": int(len(aim["amp"]))}
    cfg = replace(base or models[0].trial.sc.shooter, **fitted)
    kept = [k for k in (*TIMING, *AIMING) if k not in fitted]
    return ShooterFit(cfg, fitted, counts, observed(models), kept)
