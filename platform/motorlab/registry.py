"""Plugin discovery through entry points, with "did you mean" for unknown names."""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any

from .errors import PluginError

GROUPS = {
    "target": "motorlab.targets",
    "sensor": "motorlab.sensors",
    "model_extension": "motorlab.model_extensions",
    "command": "motorlab.commands",
}


@dataclass(frozen=True)
class PluginInfo:
    kind: str
    name: str
    value: str  # "module:attr"
    distribution: str
    version: str


def available(kind: str) -> dict[str, PluginInfo]:
    """All installed plugins of a kind, by name."""
    group = GROUPS[kind]
    out: dict[str, PluginInfo] = {}
    for ep in entry_points(group=group):
        dist = getattr(ep, "dist", None)
        out[ep.name] = PluginInfo(
            kind=kind,
            name=ep.name,
            value=ep.value,
            distribution=dist.metadata["Name"] if dist is not None else "?",
            version=dist.version if dist is not None else "?",
        )
    return out


def did_you_mean(name: str, choices: list[str] | tuple[str, ...] | set[str]) -> str:
    """' (did you mean 'x'?)' or '' when nothing is close."""
    close = difflib.get_close_matches(str(name), sorted(choices), n=1, cutoff=0.6)
    return f" (did you mean {close[0]!r}?)" if close else ""


def load(kind: str, name: str) -> Any:
    """Load one plugin object by name; errors name the plugin and what is wrong."""
    group = GROUPS[kind]
    eps = {ep.name: ep for ep in entry_points(group=group)}
    if name not in eps:
        valid = ", ".join(sorted(eps)) or "(none installed)"
        raise PluginError(
            f"unknown {kind.replace('_', ' ')} plugin {name!r}{did_you_mean(name, list(eps))}; "
            f"installed: {valid}"
        )
    try:
        obj = eps[name].load()
    except Exception as exc:  # a broken plugin must not look like our crash
        raise PluginError(
            f"{kind.replace('_', ' ')} plugin {name!r} ({eps[name].value}) failed to import: "
            f"{type(exc).__name__}: {exc}"
        ) from exc
    problems = interface_problems(kind, obj)
    if problems:
        raise PluginError(f"{kind.replace('_', ' ')} plugin {name!r} ({eps[name].value}) does not provide the "
                          f"{kind.replace('_', ' ')} interface: {'; '.join(problems)}")
    return obj


def interface_problems(kind: str, obj: Any) -> list[str]:
    """What a loaded plugin object lacks of its kind's declared interface (motorlab.api), as at
    registration in pluggy: checked when it is loaded, before any of it runs. The behaviour
    behind the interface is ``motorlab.checks``' job."""
    from . import api

    if kind == "model_extension":
        missing = api.missing_members(obj, api.ModelExtension)
        return [f"missing {', '.join(missing)}"] if missing else []
    base = {"target": api.Target, "sensor": api.Sensor}.get(kind)
    if base is None:
        return []
    if not isinstance(obj, type):
        return [f"{obj!r:.60} is not a class (a {kind} plugin is a subclass of motorlab.api.{base.__name__})"]
    problems = [] if issubclass(obj, base) else [f"{obj.__qualname__} does not subclass motorlab.api.{base.__name__}"]
    missing = api.missing_members(obj, base) + sorted(getattr(obj, "__abstractmethods__", ()))
    if missing:
        problems.append(f"missing {', '.join(dict.fromkeys(missing))}")
    decl = getattr(obj, "parameters" if kind == "target" else "settings", ())
    if not isinstance(decl, (tuple, list)) or not all(isinstance(p, api.Param) for p in decl):
        problems.append(f"{'parameters' if kind == 'target' else 'settings'} must be a tuple of motorlab.api.Param")
    return problems
