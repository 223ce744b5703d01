"""Checking protocol values against what plugins declare (motorlab.api.Param).

Validation takes a *resolver* ``(kind, name) -> plugin class`` so tests and
tools can supply plugin classes without installing them; the default is
``motorlab.registry.load``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

from .. import registry
from ..api import Param, resolve
from ..errors import BadInput
from .issues import got, short_repr

Resolver = Callable[[str, str], Any]
# (field path, message, valid choices); the loader adds file:line:column.
Report = Callable[[tuple[Any, ...], str, str], None]

# Which class attribute holds the declaration for each plugin kind.
DECLARATION_ATTR = {"target": "parameters", "sensor": "settings"}


def default_resolver(kind: str, name: str) -> Any:
    return registry.load(kind, name)


@dataclass(frozen=True)
class Declared:
    """A loaded plugin class and its declared parameters, by name."""

    kind: str
    name: str
    cls: Any
    params: dict[str, Param]


def declaration(kind: str, name: str, resolver: Resolver) -> Declared:
    """Load a plugin and its Param declarations; BadInput names what is wrong."""
    cls = resolver(kind, name)
    attr = DECLARATION_ATTR[kind]
    decl = getattr(cls, attr, None)
    if not isinstance(decl, (tuple, list)) or not all(isinstance(p, Param) for p in decl):
        raise BadInput(f"{kind} plugin {name!r} ({getattr(cls, '__qualname__', cls)!s}) must declare "
                       f"'{attr}' as a tuple of motorlab.api.Param; got {short_repr(decl)}")
    return Declared(kind, name, cls, {p.name: p for p in decl})


def check_values(decl: Declared, given: Any, loc: tuple[Any, ...], report: Report, base_dir: Path) -> None:
    """Report every unknown name and invalid value in ``given`` (a mapping from the YAML)."""
    if not isinstance(given, Mapping):
        return  # the schema already reported the wrong type
    what = "parameter" if decl.kind == "target" else "setting"
    names = sorted(decl.params)
    for key, value in given.items():
        p = decl.params.get(key)
        if p is None:
            report(loc + (key,), f"unknown {what} {key!r} for {decl.kind} plugin {decl.name!r}"
                   f"{registry.did_you_mean(key, names)}",
                   ", ".join(names) if names else f"(the plugin declares no {what}s)")
            continue
        try:
            reason = p.check(value)
        except (OverflowError, ValueError, TypeError):  # e.g. a 400-digit integer has no float value
            reason = "not a usable number"
        if reason is None and p.kind == "path":
            path = (base_dir / value)
            if not path.is_file():
                reason = f"file not found ({path})"
        if reason is not None:
            report(loc + (key,), f"{reason}: {got(value)}", p.describe_valid())


def resolve_values(decl: Declared, *layers: Mapping[str, Any] | None, base_dir: Path | None = None) -> dict[str, Any]:
    """Plugin defaults, then each layer in turn (later wins), coerced to the declared kind
    (``motorlab.api.resolve``, the one resolution path: ``check_values`` has reported every
    problem with its place already); paths relative to the protocol's folder."""
    given: dict[str, Any] = {}
    for layer in layers:
        given.update(layer or {})
    out = resolve(tuple(decl.params.values()), given, f"{decl.kind} {decl.name}", check=False)
    for n, v in out.items():
        if decl.params[n].kind == "path" and isinstance(v, str) and v and base_dir is not None:  # "" = no file
            out[n] = str((base_dir / v).resolve())
    return out
