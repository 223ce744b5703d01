"""Re-run every trial of a session log through its own target plugin and compare.

A trial is reproduced from what the log holds: the target and its resolved
parameters and the trial seed (``/trial`` prepare), the frame times
(``/target/state``) and the hits that counted (``/hits``). The target is
driven through the plugin API exactly as the trial loop drove it: reset,
then for every frame ``step(t)`` and ``state()``, with each counted hit
applied (``apply_hit``, at the hit's own time) while the target stands
where the trial loop had it. Departures therefore come from the target's
own rule, whatever it is in the installed version; nothing here knows the
Death Star.

A motion hit logs ``first_frame_s``, the trial time the target stood at
when the hit was applied (the trial loop applies a hit that arrived before
the newest flip before stepping on, the others just after the step): it is
applied after the last frame at or before that time, in file order. Logs
without the field are replayed in file order (the trial loop writes a
frame's state before that frame's later hits). A hit of the activator
delay (phase ``delay``: the target held at trial time 0) is applied before
the first frame, as the trial loop applied it.

Every number in the replayed state is compared with the logged one (angles,
velocities, masses, departure times), and so is every number ``apply_hit``
returns with the hit's logged field of the same name (the Death Star's
``departure_s``, ``late_by_s``): the recomputed departures are checked
against the logged ones. A trial reproduces when the largest difference is
within the tolerance, otherwise the first frame that exceeds it is named.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from motorlab import registry
from motorlab.errors import BadInput, PluginError
from motorlab.logging.reader import Salvage, salvage
from motorlab.logging.writer import encode
from motorlab.scheduler.hits import ACTIVATOR_ID

TOLERANCE_RAD = 1e-9  # docs/spec/cli.md


@dataclass
class LoggedTrial:
    index: int
    key: str
    target: str
    target_version: str
    params: dict[str, Any]
    seed: int
    frames: list[tuple[float, dict[str, Any]]] = field(default_factory=list)  # (t, state)
    # frame index (-1: before the first) -> [(element, t_trial, the hit's logged message)] applied after that frame
    hits: dict[int, list[tuple[str, float, dict[str, Any]]]] = field(default_factory=dict)
    shown_hits: list[dict[str, Any]] = field(default_factory=list)  # every motion /hits message (for drawing)
    end: str | None = None  # "end" | "aborted" | None (torn)

    @property
    def duration_s(self) -> float:
        return self.frames[-1][0] if self.frames else 0.0


@dataclass
class TrialReplay:
    index: int
    key: str
    frames: int
    hits_applied: int
    max_diff: float  # largest |replayed - logged| over every number of every frame
    max_field: str | None
    max_angle_diff: float = 0.0  # the same over the state's angles (fields the target's schema gives in rad)
    bad_frame: int | None = None  # first frame (0-based within the trial) beyond the tolerance
    bad_t: float | None = None
    bad_field: str | None = None
    bad_logged: Any = None
    bad_replayed: Any = None
    states: list[dict[str, Any]] = field(default_factory=list)  # replayed states, when kept

    @property
    def ok(self) -> bool:
        return self.bad_frame is None


@dataclass
class SessionReplay:
    path: str
    trials: list[TrialReplay]
    logged_versions: dict[str, str]
    installed_versions: dict[str, str]
    logged: list[LoggedTrial] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return all(t.ok for t in self.trials)

    @property
    def version_differences(self) -> dict[str, tuple[str, str]]:
        keys = set(self.logged_versions) | set(self.installed_versions)
        return {k: (self.logged_versions.get(k, "?"), self.installed_versions.get(k, "?")) for k in sorted(keys)
                if self.logged_versions.get(k) != self.installed_versions.get(k)}


# -- reading ---------------------------------------------------------------------


def read_trials(s: Salvage) -> list[LoggedTrial]:
    """The trials of a salvaged log, with their frames and the hits applied in each frame."""
    trials: dict[int, LoggedTrial] = {}
    for msg in s.messages:
        topic = s.topic(msg)
        if topic not in ("/trial", "/target/state", "/hits"):
            continue
        data = json.loads(msg.data)
        idx = data.get("trial_index")
        if topic == "/trial":
            if data.get("event") == "prepare":
                p = data.get("params") or {}
                trials[idx] = LoggedTrial(int(idx), str(data.get("trial_key", "")), str(p.get("target", "")),
                                          str(p.get("target_version", "?")), dict(p.get("target_params") or {}), int(data.get("seed", 0)))
            elif data.get("event") in ("end", "aborted") and idx in trials:
                trials[idx].end = data["event"]
            continue
        trial = trials.get(idx)
        if trial is None:
            continue  # a trial whose prepare was lost (torn start): nothing to replay it from
        if topic == "/target/state":
            trial.frames.append((float(data["t"]), data["state"]))
        elif data.get("phase") in ("delay", "motion"):  # delay hits act on the held target, before frame 0
            trial.shown_hits.append(data)
            element = data.get("target_id")
            if element is None or element == ACTIVATOR_ID:
                continue  # a miss, or a stray activator hit: the trial loop applied neither
            frame = len(trial.frames) - 1  # the frame written just before
            if data.get("first_frame_s") is not None:
                while frame >= 0 and trial.frames[frame][0] > float(data["first_frame_s"]):
                    frame -= 1
            trial.hits.setdefault(frame, []).append((str(element), float(data["t_trial"]), data))
    return [trials[k] for k in sorted(trials)]


def _versions(s: Salvage, trials: list[LoggedTrial]) -> dict[str, str]:
    meta = s.metadata_dict("session") or {}
    out = {"motorlab": str(meta.get("software_version", "?"))}
    for t in trials:
        out[f"target:{t.target}"] = t.target_version
    return out


def _installed_versions(trials: list[LoggedTrial]) -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    try:
        out = {"motorlab": version("motorlab")}
    except PackageNotFoundError:
        out = {"motorlab": "?"}
    for t in trials:
        try:
            out[f"target:{t.target}"] = str(getattr(registry.load("target", t.target), "version", "?"))
        except Exception:
            out[f"target:{t.target}"] = "not installed"
    return out


# -- comparing -------------------------------------------------------------------


def _leaves(obj: Any, path: str = "") -> Iterator[tuple[str, Any]]:
    if isinstance(obj, dict):
        for k in sorted(obj):
            yield from _leaves(obj[k], f"{path}.{k}" if path else str(k))
    elif isinstance(obj, (list, tuple)):
        yield f"{path}#len", len(obj)
        for i, v in enumerate(obj):
            yield from _leaves(v, f"{path}[{i}]")
    else:
        yield path, obj


def _as_logged(obj: Any) -> Any:
    """The state as the log stores it (the writer's own encoding: JSON, inf/NaN as null)."""
    return json.loads(encode(obj))


def state_difference(logged: dict[str, Any], replayed: dict[str, Any]) -> tuple[float, str | None, Any, Any]:
    """Largest difference between two states (numbers by value, anything else must be equal)."""
    a = dict(_leaves(logged))
    b = dict(_leaves(_as_logged(replayed)))
    worst, where, va, vb = 0.0, None, None, None
    for k in a.keys() | b.keys():
        x, y = a.get(k, "<missing>"), b.get(k, "<missing>")
        if isinstance(x, bool) or isinstance(y, bool) or not (isinstance(x, (int, float)) and isinstance(y, (int, float))):
            d = 0.0 if x == y else math.inf
        else:
            d = abs(float(x) - float(y))
            if math.isnan(d):
                d = math.inf
        if d > worst or where is None and d > 0:
            worst, where, va, vb = d, k, x, y
    return worst, where, va, vb


# -- replaying -------------------------------------------------------------------


_RAD_UNIT = re.compile(r",\s*rad\b(?!/)")


def angle_fields(target_cls: Any) -> set[str]:
    """Top-level state fields whose schema description gives the unit as rad (not rad/s)."""
    props = (getattr(target_cls, "state_schema", None) or {}).get("properties", {})
    return {k for k, v in props.items() if _RAD_UNIT.search(str(v.get("description", "")))}


def replay_trial(trial: LoggedTrial, target_cls: Any = None, tol: float = TOLERANCE_RAD, keep_states: bool = False,
                 params: dict[str, Any] | None = None, on_frame: Callable[[Any, int, float], None] | None = None) -> TrialReplay:
    """Drive a fresh target through the trial's frames and hits; compare every frame.

    ``params`` replaces the logged target parameters (a corrected model); the
    comparison then measures how far it departs from what was shown.
    ``on_frame(target, i, t)`` sees the target after each frame's step (to draw it).
    """
    cls = target_cls or registry.load("target", trial.target)
    target = cls()
    target.reset(dict(trial.params if params is None else params), int(trial.seed))
    angles = angle_fields(cls)
    out = TrialReplay(trial.index, trial.key, len(trial.frames), 0, 0.0, None)

    def apply(frame: int) -> None:
        for element, t_hit, logged_hit in trial.hits.get(frame, ()):
            effect = target.apply_hit(element, t_hit)
            out.hits_applied += 1
            if params is None and isinstance(effect, dict):
                shown = {k: logged_hit[k] for k in effect if k in logged_hit}
                d, where, va, vb = state_difference(shown, {k: effect[k] for k in shown})
                shows = min(frame + 1, len(trial.frames) - 1)  # the first frame the hit can change
                _note(out, d, f"hit on {element} at t = {t_hit:.6f} s: {where}", va, vb, shows,
                      trial.frames[shows][0] if trial.frames else 0.0, tol)

    apply(-1)
    for i, (t, logged) in enumerate(trial.frames):
        target.step(t)
        state = target.state()
        if keep_states:
            out.states.append(state)
        d, where, va, vb = state_difference(logged, state)
        for name in angles:
            a, b = logged.get(name), state.get(name)
            diff = abs(float(a) - float(b)) if isinstance(a, (int, float)) and isinstance(b, (int, float)) else math.inf
            out.max_angle_diff = max(out.max_angle_diff, diff if diff == diff else math.inf)
        _note(out, d, where, va, vb, i, t, tol)
        if on_frame is not None:
            on_frame(target, i, t)
        apply(i)
    return out


def _note(out: TrialReplay, d: float, where: str | None, logged: Any, replayed: Any, frame: int, t: float, tol: float) -> None:
    """Keep the largest difference, and the first frame beyond the tolerance."""
    if d > out.max_diff or out.max_field is None and where is not None and d > 0:
        out.max_diff, out.max_field = d, where
    if d > tol and out.bad_frame is None:
        out.bad_frame, out.bad_t, out.bad_field, out.bad_logged, out.bad_replayed = frame, t, where, logged, replayed


def corrected_params(trial: LoggedTrial, extension_path: str) -> dict[str, Any]:
    """The trial's target parameters with a model-extension file's corrections applied (Death Star logs).

    The file's physics (named causes and force terms) changes the Death Star's
    parameters; observation terms (angle and clock offsets of a camera) are
    about measuring, not about what the target did, and are not applied.
    """
    from deathstar import dynamics
    from deathstar.extension_file import load
    from deathstar.target import resolve_params

    if trial.target != "deathstar":
        raise BadInput(f"--extension {extension_path}: a model-extension file corrects the deathstar target; "
                       f"trial {trial.index} ran {trial.target!r}")
    correction = load(extension_path)
    p = resolve_params(trial.params)
    star = dynamics.StarParams(**{k: float(p[k]) for k in dynamics.StarParams.names()})
    fixed = correction.apply(star).star
    return {**trial.params, **{k: float(getattr(fixed, k)) for k in dynamics.StarParams.names()}}


def replay_log(path: str, tol: float = TOLERANCE_RAD, on_trial: Callable[[TrialReplay, int], None] | None = None,
               keep_states: bool = False, extension: str | None = None,
               on_frame: Callable[[LoggedTrial, Any, int, float], None] | None = None) -> SessionReplay:
    """Replay every trial of the log at ``path``; BadInput for a file that is not a session log.

    ``extension``: a model-extension file; each trial then runs the corrected
    model on the same hits, and the differences say how far it departs from
    what was shown.
    """
    s = salvage(path)
    trials = read_trials(s)
    if not trials:
        raise BadInput(f"{path}: no trial to replay (no /trial prepare event); give a session log written by `platform run`")
    for t in trials:
        if not t.target:
            raise BadInput(f"{path}: trial {t.index}: its prepare event names no target (params.target); "
                           "the log was not written by `platform run`")
        try:
            registry.load("target", t.target)
        except PluginError as exc:
            raise BadInput(f"{path}: trial {t.index} used target {t.target!r}: {exc}") from None
    params = {t.index: corrected_params(t, extension) for t in trials} if extension else {}
    results = []
    for t in trials:
        hook = None if on_frame is None else (lambda target, i, tt, trial=t: on_frame(trial, target, i, tt))
        r = replay_trial(t, tol=tol, keep_states=keep_states, params=params.get(t.index), on_frame=hook)
        results.append(r)
        if on_trial is not None:
            on_trial(r, len(trials))
    return SessionReplay(str(path), results, _versions(s, trials), _installed_versions(trials), trials)
