"""A synthetic shooter: decides which element to engage, swings to it, fires.

The model, one shot at a time:

1. When a new thing to shoot appears (the activator, then the plates once
   the activator is down), the shooter waits a lognormal reaction time.
2. It picks a target by its strategy among the active elements it has not
   just fired at ("highest_first": the plate highest on the screen, i.e. with
   the largest potential energy, as the paper reports top competitors do;
   "fixed_order"; "nearest" to the current aim), optionally plate 4 first
   (the 3-Gun rule).
3. It predicts where the target will be when the shot breaks by extrapolating
   the motion it sees (constant velocity from two looks 50 ms apart) over the
   movement plus trigger time, and swings there along a minimum-jerk path whose
   duration follows Fitts' law. A last look ``correction_s`` before the shot
   (the visuomotor delay) re-predicts the lead point over that shorter span.
4. The endpoint scatters with signal-dependent noise (Harris & Wolpert 1998):
   SD = floor + gain * amplitude, so big fast swings are less precise. An
   optional lapse rate adds gross errors (flinches). Misses then happen
   naturally: from noise and from the lead prediction going wrong on a
   swinging, accelerating plate.
5. Shots are at least ``min_shot_interval_s`` apart (the gun's cadence). An
   element shot at is ignored for ``confirm_s``; if it is still up after that
   (in what the shooter sees: for the activator, until the host registers
   its hit and stops showing it), the shooter concludes it missed and, a
   reaction time later, engages it again. So a hit the camera dropped is
   shot again, as a participant would.

Times are seconds on one clock chosen by the caller (the rig uses session
seconds); ``view(t)`` returns the shapes as the shooter sees them at ``t``.
Projector pixels, y down, so "highest" is the smallest y.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

from motorlab.api import Shape

from . import min_jerk

STRATEGIES = ("highest_first", "fixed_order", "nearest")
DEFAULT_ORDER = ("plate4", "plate1", "plate5", "plate2", "plate3")  # the paper's Fig. 5 run
VELOCITY_BASELINE_S = 0.05  # the two looks used to estimate a target's velocity

ShapeView = Callable[[float], Sequence[Shape]]


@dataclass(frozen=True)
class ShooterConfig:
    strategy: str = "highest_first"
    order: tuple[str, ...] = DEFAULT_ORDER  # used by "fixed_order"
    plate4_first: bool = True  # the 3-Gun Nation rule
    reaction_median_s: float = 0.25  # lognormal median
    reaction_sigma: float = 0.2  # lognormal shape (SD of log)
    decision_median_s: float = 0.06  # between consecutive shots, lognormal
    fitts_a_s: float = 0.10  # movement time = a + b log2(A / W + 1)
    fitts_b_s: float = 0.08
    trigger_s: float = 0.04  # from the end of the swing to the shot breaking
    min_shot_interval_s: float = 0.25  # cadence limit
    noise_floor_px: float = 2.0  # holding tremor, SD per axis
    noise_gain: float = 0.02  # extra SD per px of swing amplitude
    lapse_rate: float = 0.0  # probability of a gross error per shot
    pulse_s: float = 0.025  # laser pulse length
    recoil_px: float = 0.0  # upward streak of the dot during the pulse
    confirm_s: float = 0.45  # time after a shot before re-engaging the same element
    correction_s: float = 0.15  # last look at the target before the shot (visuomotor delay)

    def __post_init__(self) -> None:
        if self.strategy not in STRATEGIES:
            raise ValueError(f"shooter strategy {self.strategy!r} is not one of {', '.join(STRATEGIES)}")
        for name in ("reaction_median_s", "decision_median_s", "pulse_s", "fitts_a_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"shooter {name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Pulse:
    """One laser pulse, with the ground truth of what was intended."""

    index: int
    t_on_s: float  # onset
    duration_s: float
    x: float  # spot at onset, projector px
    y: float
    dx: float  # displacement of the spot over the pulse (recoil streak)
    dy: float
    intended: str  # element aimed at
    lead_x: float  # the noiseless aim point (predicted lead point)
    lead_y: float
    t_planned_s: float  # when the swing started
    swing_px: float  # swing amplitude
    lapse: bool = False


@dataclass(frozen=True)
class _Plan:
    target: str
    t_ready: float
    t_look: float  # last visual correction
    t_fire: float
    start: tuple[float, float]
    amp: float


@dataclass(frozen=True)
class _Swing:
    t0: float
    duration: float
    start: tuple[float, float]
    end: tuple[float, float]


def reaction_time(rng: np.random.Generator, median_s: float, sigma: float) -> float:
    return float(median_s * math.exp(sigma * rng.standard_normal()))


class SyntheticShooter:
    """Plans and fires shots against a shape source. Deterministic for a seed."""

    def __init__(self, config: ShooterConfig, seed: int | Sequence[int] = 0,
                 rest_aim: tuple[float, float] = (640.0, 600.0)) -> None:
        self.config = config
        self.rest_aim = rest_aim
        self.reset(seed)

    # -- state -------------------------------------------------------------
    def reset(self, seed: int | Sequence[int], t_s: float | None = None, keep_aim: bool = False) -> None:
        """Start afresh (a new trial or phase): new random stream, no memory of
        shots; the gun goes back to rest unless ``keep_aim``."""
        aim = self.aim_at(t_s if t_s is not None else math.inf) if keep_aim else self.rest_aim
        self._rng = np.random.default_rng(np.random.SeedSequence(seed))
        self._phase: str | None = None  # "activator" | "plates" | None
        self._t_ready: float | None = None
        self._last_fire = -math.inf
        self._shot_at: dict[str, float] = {}
        self._swing = _Swing(-math.inf, 1.0, aim, aim)
        self._plan: _Plan | None = None
        self._n = 0

    @property
    def phase(self) -> str | None:
        """What the shooter is engaging: "activator", "plates" or None (nothing seen)."""
        return self._phase

    def aim_at(self, t: float) -> tuple[float, float]:
        """Where the gun points at time ``t`` (projector px)."""
        s = self._swing
        p = min_jerk.point(s.start, s.end, t - s.t0, s.duration)
        return float(p[0]), float(p[1])

    # -- main step ---------------------------------------------------------
    def advance(self, t_now: float, view: ShapeView) -> list[Pulse]:
        """Plan and aim every shot that can be decided by ``t_now``; return their pulses.

        A shot is decided (target, swing, shot time) when the shooter is
        ready, and its final aim point is set by a last look at the target
        ``correction_s`` before the shot breaks (online visual correction).
        The pulse is returned at that last look, so its onset lies
        ``correction_s`` in the future: the camera renders it when due.
        """
        pulses: list[Pulse] = []
        while True:
            if self._plan is not None:
                if t_now < self._plan.t_look:
                    break
                pulse = self._aim(self._plan, view)
                self._plan = None
                if pulse is not None:
                    pulses.append(pulse)
                continue
            t_look = t_now if self._t_ready is None else min(self._t_ready, t_now)
            shapes = _safe_view(view, t_look)
            phase = _phase_of(shapes)
            if phase != self._phase:
                self._phase = phase
                self._shot_at.clear()
                self._t_ready = None if phase is None else t_look + reaction_time(
                    self._rng, self.config.reaction_median_s, self.config.reaction_sigma)
            if self._t_ready is None or self._t_ready > t_now:
                break
            plan = self._decide(self._t_ready, shapes if t_look == self._t_ready else _safe_view(view, self._t_ready), view)
            if plan is None:  # everything up was just shot at: wait for the result
                self._t_ready = self._next_look(self._t_ready)
                if self._t_ready > t_now:
                    break
                continue
            self._plan = plan
            self._t_ready = plan.t_fire + self.config.pulse_s + reaction_time(
                self._rng, self.config.decision_median_s, self.config.reaction_sigma)
        return pulses

    def _next_look(self, t: float) -> float:
        """When to look again after finding nothing to shoot at ``t``: if an
        element shot at is still up when its ``confirm_s`` has passed, the
        shooter concludes it missed and reacts (a reaction time later);
        with nothing pending, it looks again shortly."""
        pending = [t_fire + self.config.confirm_s for t_fire in self._shot_at.values() if t_fire + self.config.confirm_s > t]
        if not pending:
            return t + 0.05
        return min(pending) + reaction_time(self._rng, self.config.reaction_median_s, self.config.reaction_sigma)

    # -- one shot ----------------------------------------------------------
    def _choose(self, shapes: Sequence[Shape], t: float) -> Shape | None:
        cfg = self.config
        recent = {k for k, t_fire in self._shot_at.items() if t < t_fire + cfg.confirm_s}
        if self._phase == "activator":
            cands = [s for s in shapes if s.id == "activator" and s.active and s.id not in recent]
            return cands[0] if cands else None
        plates = [s for s in shapes if s.active and s.id != "activator" and s.id not in recent]
        if not plates:
            return None
        if cfg.plate4_first:
            four = [s for s in plates if s.id == "plate4"]
            if four:
                return four[0]
        if cfg.strategy == "highest_first":
            return min(plates, key=lambda s: (s.y, s.id))
        if cfg.strategy == "nearest":
            ax, ay = self.aim_at(t)
            return min(plates, key=lambda s: (math.hypot(s.x - ax, s.y - ay), s.id))
        rank = {name: i for i, name in enumerate(cfg.order)}
        return min(plates, key=lambda s: (rank.get(s.id, len(rank)), s.id))

    def _decide(self, t_ready: float, shapes: Sequence[Shape], view: ShapeView) -> "_Plan | None":
        """Choose the target, predict its lead point, commit to the swing and the shot time."""
        cfg = self.config
        target = self._choose(shapes, t_ready)
        if target is None:
            return None
        vx, vy = _velocity(view, target, t_ready)
        start = self.aim_at(t_ready)
        width = max(2.0 * target.radius, 1.0)
        # The lead point depends on the shot time, which depends on the swing
        # length (Fitts): a few fixed-point passes converge at these speeds.
        end = (target.x, target.y)
        for _ in range(3):
            amp = math.hypot(end[0] - start[0], end[1] - start[1])
            move = cfg.fitts_a_s + cfg.fitts_b_s * math.log2(amp / width + 1.0)
            t_fire = max(t_ready + move + cfg.trigger_s, self._last_fire + cfg.min_shot_interval_s)
            end = (target.x + vx * (t_fire - t_ready), target.y + vy * (t_fire - t_ready))
        amp = math.hypot(end[0] - start[0], end[1] - start[1])
        move = max(cfg.fitts_a_s + cfg.fitts_b_s * math.log2(amp / width + 1.0), 1e-3)
        t_look = max(t_ready, t_fire - cfg.correction_s)
        self._swing = _Swing(t_ready, move, start, end)
        self._last_fire = t_fire
        self._shot_at[target.id] = t_fire
        return _Plan(target.id, t_ready, t_look, t_fire, start, amp)

    def _aim(self, plan: "_Plan", view: ShapeView) -> Pulse | None:
        """The last look: re-predict the lead point, add motor noise, fire."""
        cfg = self.config
        seen = {s.id: s for s in _safe_view(view, plan.t_look)}
        target = seen.get(plan.target)
        if target is None or not target.active:
            return None  # it went down (or away) before the shot: hold fire
        vx, vy = _velocity(view, target, plan.t_look)
        dt = plan.t_fire - plan.t_look
        lead = (target.x + vx * dt, target.y + vy * dt)
        sd = cfg.noise_floor_px + cfg.noise_gain * plan.amp
        ex, ey = sd * self._rng.standard_normal(2)
        lapse = bool(self._rng.random() < cfg.lapse_rate)
        if lapse:  # a flinch: well off the element, in a random direction
            ang = self._rng.uniform(0.0, 2.0 * math.pi)
            dist = target.radius * self._rng.uniform(2.0, 5.0)
            ex, ey = ex + dist * math.cos(ang), ey + dist * math.sin(ang)
        hit_x, hit_y = lead[0] + ex, lead[1] + ey
        # The correction bends the end of the swing to the new aim point.
        self._swing = replace(self._swing, end=(hit_x, hit_y - cfg.recoil_px))
        pulse = Pulse(
            index=self._n, t_on_s=plan.t_fire, duration_s=cfg.pulse_s, x=hit_x, y=hit_y,
            dx=0.0, dy=-cfg.recoil_px, intended=plan.target, lead_x=lead[0], lead_y=lead[1],
            t_planned_s=plan.t_ready, swing_px=plan.amp, lapse=lapse,
        )
        self._n += 1
        return pulse


def _velocity(view: ShapeView, target: Shape, t: float) -> tuple[float, float]:
    """Constant-velocity estimate from two looks ``VELOCITY_BASELINE_S`` apart."""
    before = {s.id: s for s in _safe_view(view, t - VELOCITY_BASELINE_S)}
    prev = before.get(target.id)
    if prev is None:
        return 0.0, 0.0
    return (target.x - prev.x) / VELOCITY_BASELINE_S, (target.y - prev.y) / VELOCITY_BASELINE_S


def _safe_view(view: ShapeView, t: float) -> list[Shape]:
    """The shapes at ``t``; none when the source has nothing for that time."""
    try:
        shapes = view(t)
    except (ValueError, IndexError, KeyError, LookupError):
        return []
    return list(shapes or [])


def _phase_of(shapes: Sequence[Shape]) -> str | None:
    if any(s.id == "activator" and s.active for s in shapes):
        return "activator"
    if any(s.active and s.id != "activator" for s in shapes):
        return "plates"
    return None
