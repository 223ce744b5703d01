"""``check_target``: a target plugin exercised the way the runtime uses it, as small named checks.

Each check starts from ``reset(params, seed)`` on its own, so one problem
does not hide the others: declaration, params, construct, state,
seed_determinism, step_determinism, state_schema, shapes, history, hit_test,
finish, render.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from typing import Any

from ..api import Param, Shape, Target, defaults
from .runner import (Check, CheckFailed, CheckReport, check_declared_params, check_identity, declared_class,
                     run_checks, scoped_env, to_json)


@dataclass
class TargetCheck:
    """What the checks share: the plugin, how to get it reset, the frame times, the first run."""

    cls: type
    instance: Target | None
    params: dict[str, Any]
    seed: int
    times: list[float]
    surface_size: tuple[int, int]
    history_tol_px: float
    report: CheckReport
    given: dict[str, Any] = field(default_factory=dict)  # the values the caller asked for (must be declared)
    _runs: dict[int, list[str]] = field(default_factory=dict)

    def make(self) -> Target:
        """The given instance, or a fresh one from the class."""
        return self.instance if self.instance is not None else self.cls()

    def reset(self, seed: int | None = None) -> Target:
        tg = self.make()
        tg.reset(dict(self.params), self.seed if seed is None else seed)
        return tg

    def run(self, k: int) -> list[str]:
        """state() as JSON (NaN allowed: the ``state`` check judges it) after reset and each step; run k."""
        if k not in self._runs:
            self._runs[k] = states_over(self.reset(), self.times)
        return self._runs[k]


def states_over(tg: Target, times: list[float]) -> list[str]:
    out = [json.dumps(tg.state(), sort_keys=True, default=repr)]
    for t in times[1:]:
        tg.step(t)
        out.append(json.dumps(tg.state(), sort_keys=True, default=repr))
    return out


def valid_shapes(tg: Target, t: float | None, when: str) -> list[Shape]:
    shapes = tg.shapes(t) if t is not None else tg.shapes()
    if not isinstance(shapes, list) or not all(isinstance(s, Shape) for s in shapes):
        raise CheckFailed(f"shapes({when}) must return a list of motorlab.api.Shape, got {shapes!r:.100}")
    ids = [s.id for s in shapes]
    if len(set(ids)) != len(ids):
        raise CheckFailed(f"shapes({when}) has duplicate ids: {ids}")
    for s in shapes:
        if not all(math.isfinite(v) for v in (s.x, s.y, s.radius)):
            raise CheckFailed(f"shapes({when}): {s.id!r} has a non-finite position or radius ({s.x}, {s.y}, r={s.radius}); "
                              "NaN means the simulation diverged")
        if s.radius <= 0:
            raise CheckFailed(f"shapes({when}): {s.id!r} has radius {s.radius}; must be > 0")
    return shapes


def _first_difference(a: list[str], b: list[str]) -> int:
    return next((i for i, (x, y) in enumerate(zip(a, b)) if x != y), min(len(a), len(b)))


# -- the named checks ---------------------------------------------------------------------------

def check_construct(c: TargetCheck) -> str:
    if c.instance is not None:
        return "checked on the instance given"
    try:
        c.cls()
    except Exception as exc:
        raise CheckFailed(f"cannot be constructed without arguments: {type(exc).__name__}: {exc}") from exc
    return "constructed without arguments"


def check_state(c: TargetCheck) -> str:
    tg = c.reset()
    to_json("state() after reset", tg.state())
    for t in c.times[1:]:
        tg.step(t)
        to_json(f"state() at t={t:.3f}", tg.state())
    return f"reset/step/state JSON-serialisable and finite over {len(c.times)} steps"


def check_seed_determinism(c: TargetCheck) -> str:
    """reset(seed) alone fixes the trial: nothing of an earlier trial (another seed, hits) leaks in."""
    first = c.run(0)
    tg = c.reset(c.seed + 1)
    half = c.times[: len(c.times) // 2 + 1]
    for t in half[1:]:
        tg.step(t)
    for s in tg.shapes():
        if s.active and s.id != "activator":
            tg.apply_hit(s.id, half[-1])
    if c.instance is None:  # a class: the same instance must be reset, not a fresh one
        c.instance = tg
        try:
            again = c.run(-1)
        finally:
            c.instance = None
    else:
        again = c.run(-1)
    if again != first:
        i = _first_difference(first, again)
        raise CheckFailed(f"reset(params, {c.seed}) after a trial with seed {c.seed + 1} and hits does not start the same trial: "
                          f"state differs at step {i} (t={c.times[min(i, len(c.times) - 1)]:.3f}): {first[i][:80]} vs "
                          f"{again[i][:80]}; reset must clear everything the last trial changed")
    return f"reset(seed={c.seed}) after another trial reproduces the trial"


def check_step_determinism(c: TargetCheck) -> str:
    a, b = c.run(0), c.run(1)
    if a != b:
        i = _first_difference(a, b)
        raise CheckFailed(f"not deterministic: two runs with seed {c.seed} differ at step {i} "
                          f"(t={c.times[min(i, len(c.times) - 1)]:.3f}): {a[i][:80]} vs {b[i][:80]}")
    return f"two runs with seed {c.seed} step identically over {len(c.times)} steps"


def check_state_schema(c: TargetCheck) -> str:
    schema = getattr(c.cls, "state_schema", None)
    if not schema:
        return "no state_schema declared"
    try:
        import jsonschema
    except ImportError:
        c.report.warnings.append("jsonschema not installed: state_schema not checked")
        return "state_schema not checked (no jsonschema)"
    try:
        jsonschema.validate(json.loads(c.run(0)[-1]), schema)
    except jsonschema.ValidationError as exc:
        raise CheckFailed(f"state() does not match its state_schema: {str(exc).splitlines()[0]}") from exc
    return "state() matches state_schema"


def check_shapes(c: TargetCheck) -> str:
    tg = c.reset()
    rest = valid_shapes(tg, 0.0, "t=0")
    if not any(s.active for s in rest):
        raise CheckFailed("no active shape at rest: nothing can be hit")
    if not any(s.id == "activator" for s in rest):
        c.report.warnings.append("no 'activator' shape at rest: the runtime starts a trial on a hit on any element")
    for t in c.times[1:]:
        tg.step(t)
        valid_shapes(tg, None, f"t={t:.3f}")
    return f"shapes() well formed at rest and over {len(c.times)} steps"


def _stepped_to_past(c: TargetCheck) -> tuple[Target, float, list[Shape]]:
    """A target stepped to the end, the mid time, and its shapes as they were then."""
    tg = c.reset()
    t_past = c.times[len(c.times) // 2]
    past: list[Shape] = []
    for t in c.times[1:]:
        tg.step(t)
        if t == t_past:
            past = valid_shapes(tg, None, f"t={t:.3f}")
    return tg, t_past, past


def check_history(c: TargetCheck) -> str:
    tg, t_past, past = _stepped_to_past(c)
    later = {s.id: s for s in valid_shapes(tg, t_past, f"t={t_past:.3f} queried at t={c.times[-1]:.3f}")}
    for s in past:
        q = later.get(s.id)
        if q is None or math.hypot(q.x - s.x, q.y - s.y) > c.history_tol_px or q.active != s.active:
            raise CheckFailed(f"shapes({t_past:.3f}) asked later does not give where {s.id!r} was at that time "
                              f"(then ({s.x:.2f}, {s.y:.2f}) active={s.active}, recalled {q}); keep a history for past-time queries")
    return f"shapes at a past time (t={t_past:.3f}) recalled within {c.history_tol_px} px"


def check_hit_test(c: TargetCheck) -> str:
    tg, t_past, past = _stepped_to_past(c)
    for s in past:
        if not s.active:
            continue
        r = tg.hit_test(s.x, s.y, t_past)
        if r.target_id != s.id or not (r.miss_distance_px <= 0):
            raise CheckFailed(f"hit_test at the centre of {s.id!r} at t={t_past:.3f} gave target_id={r.target_id!r}, "
                              f"miss_distance_px={r.miss_distance_px}; expected {s.id!r} with miss distance <= 0")
    far = tg.hit_test(-1e6, -1e6, t_past)
    if far.target_id is not None:
        raise CheckFailed(f"hit_test far outside the screen hit {far.target_id!r}; expected a miss (target_id None)")
    return "hit_test hits every active shape at its centre (past time) and misses far away"


def check_finish(c: TargetCheck) -> str:
    """Knock every element down: "all down" must become true within 3 s."""
    tg = c.reset()
    for t in c.times[1:]:
        tg.step(t)
    t = c.times[-1]
    for s in tg.shapes(t):
        if s.active and s.id != "activator":
            tg.apply_hit(s.id, t)
    rate = (len(c.times) - 1) / c.times[-1] if c.times[-1] > 0 else 60.0
    for _ in range(int(3 * rate)):
        t += 1 / rate
        tg.step(t)
        to_json(f"state() after hits at t={t:.3f}", tg.state())
        if tg.finished():
            break
    if not isinstance(tg.finished(), bool):
        raise CheckFailed(f"finished() must return a bool, got {tg.finished()!r}")
    if not tg.finished():
        raise CheckFailed("finished() stays False for 3 s after every element was hit; the 'all_down' end condition could never end a trial")
    return "apply_hit on every element makes finished() true"


def check_render(c: TargetCheck) -> str:
    with scoped_env(SDL_VIDEODRIVER="dummy", PYGAME_HIDE_SUPPORT_PROMPT="1"):
        import pygame

        surf = pygame.Surface(c.surface_size)
        tg = c.reset()
        tg.step(c.times[1])
        surf.fill((0, 0, 0))
        try:
            tg.render(surf, c.times[1])
        except Exception as exc:
            raise CheckFailed(f"render(surface, t) failed: {type(exc).__name__}: {exc}") from exc
        drew = pygame.surfarray.array3d(surf).any()
    if not drew:
        c.report.warnings.append("render() drew nothing visible on a black surface")
        return "render() ran but drew nothing visible"
    return f"render() draws on a {c.surface_size[0]}x{c.surface_size[1]} pygame Surface"


TARGET_CHECKS = (
    Check("declaration", lambda c: check_identity(c.cls, Target)),
    Check("params", lambda c: check_declared_params(getattr(c.cls, "parameters", None), "parameters", c.given)),
    Check("construct", check_construct),
    Check("state", check_state, needs=("params", "construct")),
    Check("seed_determinism", check_seed_determinism, needs=("params", "construct")),
    Check("step_determinism", check_step_determinism, needs=("params", "construct")),
    Check("state_schema", check_state_schema, needs=("params", "construct")),
    Check("shapes", check_shapes, needs=("params", "construct")),
    Check("history", check_history, needs=("params", "construct")),
    Check("hit_test", check_hit_test, needs=("params", "construct")),
    Check("finish", check_finish, needs=("params", "construct")),
    Check("render", check_render, needs=("params", "construct")),
)


def check_target(target: Any, params: dict[str, Any] | None = None, seed: int = 0, seconds: float = 2.0,
                 rate_hz: float = 60.0, surface_size: tuple[int, int] = (1280, 720), history_tol_px: float = 0.5,
                 raise_on_failure: bool = True) -> CheckReport:
    """Run every named target check on a Target class or instance and report them together.

    Raises PluginCheckError (its ``report`` holds every finding) when any check failed,
    unless ``raise_on_failure`` is False; returns the CheckReport otherwise.
    """
    cls = declared_class(target)
    rep = CheckReport(str(getattr(cls, "name", cls.__name__)), kind="target")
    declared = getattr(cls, "parameters", ())
    p = {**defaults([q for q in declared if isinstance(q, Param)] if isinstance(declared, (tuple, list)) else []),
         **(params or {})}
    ctx = TargetCheck(cls, None if isinstance(target, type) else target, p, seed,
                      [i / rate_hz for i in range(int(seconds * rate_hz) + 1)], surface_size, history_tol_px, rep,
                      given=dict(params or {}))
    return run_checks(TARGET_CHECKS, ctx, rep, raise_on_failure)
