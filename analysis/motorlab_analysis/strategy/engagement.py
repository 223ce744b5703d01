"""Monte-Carlo engagements of the Death Star, many trials at once, one shot at a time.

Each trial is one shooter (a fresh draw of the shooter's variability)
engaging the five plates under one policy. The shooter is the simulated
rig's (plugins/sensors/simrig/shooter.py), rewritten over arrays of trials
with the same rules: a lognormal reaction time once the plates are seen
(``display_lag_s`` after motion starts) and a lognormal decision time
after each shot; a target chosen by the policy among the plates that are up
and not shot at within ``confirm_s`` (with none, the shooter waits until the
first of those has been up ``confirm_s`` after its shot, concludes it missed
and reacts a reaction time later); its velocity from two looks 50 ms
apart; a minimum-jerk swing whose duration follows Fitts' law to the lead
point, the shot no sooner than ``min_shot_interval_s`` after the last; a
last look ``correction_s`` before the shot re-predicts the lead; endpoint
noise SD = floor + gain x swing amplitude, plus lapses. The shot hits the
plate under it at the shot time (the target plugin's hit test: nearest
active plate within the radius) and the plate leaves ``shot_to_departure_s``
later (the physical rule; a laser trainer's camera latency is not modelled).

The star is integrated by :func:`deathstar.dynamics.simulate` (the batch
integrator) in segments: each segment starts from an exact integrator state
on the step grid and is sampled on that grid, so states between samples are
cubic Hermite interpolations of the angles (the velocities are their
derivatives) and a restart is never an interpolated state. Departures are
given relative to each trial's segment start.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from deathstar import dynamics
from deathstar.sweeps import outcomes

from .policies import choose
from .scenario import Scenario, plate_px

VELOCITY_BASELINE_S = 0.05  # the shooter's two looks (shooter.VELOCITY_BASELINE_S)
TAIL_S = 1.5  # simulated after the last departure to see whether the star spins over (on the Fig. 11 sweep 1.5 s finds every spin-over 8 s finds)
TAIL_FPS = 100.0
SPREAD_AFTER_S = 1.0  # the sensitivity measure: the star's state this long after the last shot
MAX_SHOTS = 60

DONE, TIMEOUT, SPIN_OVER = 0, 1, 2


@dataclass
class ChunkResult:
    completion_s: np.ndarray  # (n,) last departure, NaN unless all plates went down in time
    status: np.ndarray  # (n,) DONE, TIMEOUT or SPIN_OVER
    shots: np.ndarray  # (n,)
    misses: np.ndarray  # (n,)
    hit_times: np.ndarray  # (n, 5) hit time of each plate (inf: never)
    after_state: np.ndarray  # (n, 4) state SPREAD_AFTER_S after the last shot (NaN unless all down)
    turns_over_top: np.ndarray  # (n,) passes over the top after the last departure (-1 unless all down)
    peak_theta1: np.ndarray  # (n,) largest |theta1| after the last departure (NaN unless all down)

    @staticmethod
    def concat(parts: list["ChunkResult"]) -> "ChunkResult":
        return ChunkResult(*[np.concatenate([getattr(p, f) for p in parts]) for f in ChunkResult.__dataclass_fields__])


def _lognormal(rng: np.random.Generator, median: float, sigma: float, n: int) -> np.ndarray:
    return median * np.exp(sigma * rng.standard_normal(n))


class _Samples:
    """States of some trials sampled every ``dt`` from per-trial start times: (n, M, 4)."""

    def __init__(self, start: np.ndarray, dt: float, x: np.ndarray):
        self.start, self.dt, self.x = start, dt, x
        self.rows = np.arange(len(start))

    def grid_at_or_before(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(time, state) of the last sample at or before t, per trial."""
        j = np.clip(np.floor((t - self.start) / self.dt + 1e-9).astype(int), 0, self.x.shape[1] - 1)
        return self.start + j * self.dt, self.x[self.rows, j]

    def at(self, t: np.ndarray) -> np.ndarray:
        """States (n, 4) at per-trial times t (n,): Hermite in the angles, linear in the velocities."""
        u = np.clip((t - self.start) / self.dt, 0.0, self.x.shape[1] - 1 - 1e-9)
        j = np.floor(u).astype(int)
        s = (u - j)[:, None]
        a, b = self.x[self.rows, j], self.x[self.rows, j + 1]
        h = self.dt
        h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
        out = a + s * (b - a)
        for ang, vel in ((0, 1), (2, 3)):
            out[:, ang] = (h00 * a[:, [ang]] + h10 * h * a[:, [vel]] + h01 * b[:, [ang]] + h11 * h * b[:, [vel]])[:, 0]
        return out


def _integrate(sc: Scenario, start: np.ndarray, x_start: np.ndarray, departures: np.ndarray, until: np.ndarray,
               sample_dt: float | None = None) -> _Samples:
    """Each trial from its exact state at ``start`` to at least ``until``, sampled every ``sample_dt``
    (default: on the integrator's own step grid, so a sample is an exact state to restart from)."""
    dt = sc.dt if sample_dt is None else sample_dt
    n_out = int(math.ceil(float(np.max(until - start)) / dt + 1e-9)) + 2
    sched = dynamics.PlateSchedule(departures - start[:, None], np.full(len(start), float(sc.star.departure_time)))
    x = dynamics.simulate(np.arange(n_out) * dt, sched, sc.star, x0=x_start, method=sc.integrator, dt=sc.dt, on_diverge="nan")
    return _Samples(start, dt, x)


def _plates(sc: Scenario, seg: _Samples, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = seg.at(t)
    return plate_px(sc, x[:, 0], x[:, 2])


def _seen(sc: Scenario, seg: _Samples, t: np.ndarray):
    """Plate positions (x, y) the shooter sees at t and their velocities from the look 50 ms before."""
    lag = sc.display_lag_s
    px, py = _plates(sc, seg, np.maximum(t - lag, 0.0))
    qx, qy = _plates(sc, seg, np.maximum(t - lag - VELOCITY_BASELINE_S, 0.0))
    # Before motion is on the screen there is nothing earlier to compare with: no velocity (as the rig's shooter).
    seen_before = (t - lag - VELOCITY_BASELINE_S >= 0.0)[:, None]
    vx = np.where(seen_before, (px - qx) / VELOCITY_BASELINE_S, 0.0)
    vy = np.where(seen_before, (py - qy) / VELOCITY_BASELINE_S, 0.0)
    return px, py, vx, vy


def _fitts(sc: Scenario, amp: np.ndarray) -> np.ndarray:
    cfg = sc.shooter
    width = max(2.0 * sc.plate_radius_px, 1.0)
    return cfg.fitts_a_s + cfg.fitts_b_s * np.log2(amp / width + 1.0)


def engage(sc: Scenario, policy: tuple[int, ...] | str, n: int, rng: np.random.Generator) -> ChunkResult:
    """``n`` independent shooters engaging the star under ``policy``."""
    cfg = sc.shooter
    lag, delay = sc.display_lag_s, sc.delay_s
    seg_start = np.zeros(n)
    x_start = np.tile(np.asarray(sc.x0, float), (n, 1))
    aim = np.tile(np.asarray(sc.start_aim_px, float), (n, 1))
    hit = np.full((n, 5), np.inf)
    dep = np.full((n, 5), np.inf)
    if sc.plate4_at_zero:
        hit[:, 3] = dep[:, 3] = 0.0
    shot_at = np.full((n, 5), -np.inf)
    last_fire = np.full(n, -np.inf)
    t_ready = lag + _lognormal(rng, cfg.reaction_median_s, cfg.reaction_sigma, n)
    shots = np.zeros(n, int)
    misses = np.zeros(n, int)
    status = np.full(n, -1)
    last_shot = np.full(n, np.nan)
    live = np.arange(n)
    while live.size:
        i = live
        up = ~np.isfinite(hit[i])
        # Nothing to engage (every plate up was just shot at): as the rig's shooter, wait until confirm_s has
        # passed for the first of them, conclude it missed, and react a reaction time later.
        expiry = np.where(up, shot_at[i] + cfg.confirm_s, np.inf).min(axis=1)
        w = np.flatnonzero(expiry > t_ready[i])
        t_ready[i[w]] = expiry[w] + _lognormal(rng, cfg.reaction_median_s, cfg.reaction_sigma, w.size)
        ok = up & (t_ready[i][:, None] >= shot_at[i] + cfg.confirm_s - 1e-12)
        late = (t_ready[i] > sc.timeout_s) | (shots[i] >= MAX_SHOTS)
        status[i[late]] = TIMEOUT
        i, ok = i[~late], ok[~late]
        if not i.size:
            break
        # Decide at t_ready from what is seen then.
        seg = _integrate(sc, seg_start[i], x_start[i], dep[i], t_ready[i])
        px, py, vx, vy = _seen(sc, seg, t_ready[i])
        dist = np.hypot(px - aim[i, :1], py - aim[i, 1:])
        pick = choose(policy, ok, py, np.hypot(vx, vy), dist)
        rows = np.arange(i.size)
        tx, ty, tvx, tvy = px[rows, pick], py[rows, pick], vx[rows, pick], vy[rows, pick]
        ex, ey = tx.copy(), ty.copy()
        for _ in range(3):  # the lead point depends on the shot time, which depends on the swing
            amp = np.hypot(ex - aim[i, 0], ey - aim[i, 1])
            t_fire = np.maximum(t_ready[i] + _fitts(sc, amp) + cfg.trigger_s, last_fire[i] + cfg.min_shot_interval_s)
            ex, ey = tx + tvx * (t_fire - t_ready[i]), ty + tvy * (t_fire - t_ready[i])
        amp = np.hypot(ex - aim[i, 0], ey - aim[i, 1])
        t_look = np.maximum(t_ready[i], t_fire - cfg.correction_s)
        # The last look and the shot: a segment from the grid state before the first look.
        g, xg = seg.grid_at_or_before(t_ready[i] - lag - VELOCITY_BASELINE_S)
        seg = _integrate(sc, g, xg, dep[i], t_fire)
        px, py, vx, vy = _seen(sc, seg, t_look)
        lead_x = px[rows, pick] + vx[rows, pick] * (t_fire - t_look)
        lead_y = py[rows, pick] + vy[rows, pick] * (t_fire - t_look)
        shot_x, shot_y = _endpoint(sc, lead_x, lead_y, amp, rng)
        struck, scored = _hit_test(sc, seg, t_fire, hit[i], shot_x, shot_y)
        hit[i[scored], struck[scored]] = t_fire[scored]
        dep[i[scored], struck[scored]] = t_fire[scored] + delay
        shots[i] += 1
        misses[i[~scored]] += 1
        shot_at[i, pick] = t_fire
        last_fire[i] = t_fire
        last_shot[i] = t_fire
        aim[i, 0], aim[i, 1] = shot_x, shot_y - cfg.recoil_px
        t_ready[i] = t_fire + cfg.pulse_s + _lognormal(rng, cfg.decision_median_s, cfg.reaction_sigma, i.size)
        # The next segment starts on the grid before the next first look can be.
        seg_start[i], x_start[i] = seg.grid_at_or_before(t_fire + cfg.pulse_s - lag - VELOCITY_BASELINE_S)
        done = np.isfinite(hit[i]).all(axis=1)
        over = done & (t_fire > sc.timeout_s)
        status[i[over]] = TIMEOUT
        status[i[done & ~over]] = DONE
        live = i[~done]
    return _result(sc, status, seg_start, x_start, dep, last_shot, shots, misses, hit)


def _endpoint(sc: Scenario, lead_x, lead_y, amp, rng: np.random.Generator):
    """Where each shot lands: the lead point plus motor noise growing with the swing, and now and
    then a lapse far off (the draws in this order: noise, lapse, its angle, its distance)."""
    cfg, n = sc.shooter, lead_x.size
    sd = cfg.noise_floor_px + cfg.noise_gain * amp
    noise = sd[:, None] * rng.standard_normal((n, 2))
    lapse = rng.random(n) < cfg.lapse_rate
    ang = rng.uniform(0.0, 2 * math.pi, n)
    far = sc.plate_radius_px * rng.uniform(2.0, 5.0, n)
    return (lead_x + noise[:, 0] + np.where(lapse, far * np.cos(ang), 0.0),
            lead_y + noise[:, 1] + np.where(lapse, far * np.sin(ang), 0.0))


def _hit_test(sc: Scenario, seg, t_fire, hit, shot_x, shot_y):
    """The hit test at the shot time: the nearest active plate, scored when within its radius."""
    hx, hy = _plates(sc, seg, t_fire)
    active = ~np.isfinite(hit)
    if sc.require_plate4_first:
        active &= (np.arange(5) == 3)[None, :] | np.isfinite(hit[:, 3])[:, None]
    d = np.where(active, np.hypot(hx - shot_x[:, None], hy - shot_y[:, None]) - sc.plate_radius_px, np.inf)
    struck = np.argmin(d, axis=1)
    return struck, d[np.arange(d.shape[0]), struck] <= 0.0


def _result(sc: Scenario, status, seg_start, x_start, dep, last_shot, shots, misses, hit) -> ChunkResult:
    """Completion times, and for the finished trials the star's tail (spin-overs, the state after the last shot)."""
    n = status.size
    completion = np.where(status == DONE, np.where(np.isfinite(dep), dep, -np.inf).max(axis=1), np.nan)
    after = np.full((n, 4), np.nan)
    turns = np.full(n, -1)
    peak = np.full(n, np.nan)
    fin = np.flatnonzero(status == DONE)
    if fin.size:
        after[fin], turns[fin], peak[fin] = _tail(sc, seg_start[fin], x_start[fin], dep[fin], last_shot[fin])
        status[fin[turns[fin] > 0]] = SPIN_OVER
    completion[status != DONE] = np.nan
    return ChunkResult(completion, status, shots, misses, hit, after, turns, peak)


def _tail(sc: Scenario, start, x_start, dep, last_shot):
    """The star after the last departure: passes over the top, and the state 1 s after the last shot."""
    until = np.maximum(dep.max(axis=1) + TAIL_S, last_shot + SPREAD_AFTER_S)
    samples = _integrate(sc, start, x_start, dep, until, sample_dt=1.0 / TAIL_FPS)
    t_out = np.arange(samples.x.shape[1]) * samples.dt
    o = outcomes(samples.x, t_out, dep - start[:, None])
    return samples.at(last_shot + SPREAD_AFTER_S), o["turns_over_top"], o["peak_theta1"]
