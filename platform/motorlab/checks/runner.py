"""Running small named checks and reporting them together (cf. Gymnasium's ``check_env``).

A check is a function of a context that returns what it verified (a line for
the report) or raises ``CheckFailed``; an exception the plugin itself raises
is a failure of that check too. Every check runs, except one whose
prerequisite failed (it is reported as skipped, naming the prerequisite).
"""

from __future__ import annotations

import contextlib
import json
import os
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

from ..api import Param
from ..errors import PluginError

PARAM_KINDS = ("float", "int", "bool", "str", "choice", "path", "floats", "color")


class CheckFailed(Exception):
    """One named check found a problem (the message says what and how to fix it)."""


@dataclass
class CheckReport:
    """What every named check found: ``passed`` lines, ``warnings``, ``failures`` and ``skipped``
    as (check name, message) pairs, and each check's status by name."""

    plugin: str
    kind: str = ""
    passed: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    failures: list[tuple[str, str]] = field(default_factory=list)
    skipped: list[tuple[str, str]] = field(default_factory=list)
    status: dict[str, str] = field(default_factory=dict)  # check name -> "passed" | "failed" | "skipped"

    def ok(self, what: str) -> None:
        self.passed.append(what)

    def summary(self) -> str:
        head = f"{self.kind} plugin {self.plugin!r}: {len(self.failures)} of {len(self.status)} checks failed"
        lines = [f"  [{name}] {msg}" for name, msg in self.failures]
        lines += [f"  [{name}] skipped: {msg}" for name, msg in self.skipped]
        return "\n".join([head, *lines])


class PluginCheckError(PluginError):
    """A plugin does not honour the motorlab plugin API; ``report`` holds every finding."""

    def __init__(self, report: CheckReport):
        super().__init__(report.summary())
        self.report = report


@dataclass(frozen=True)
class Check:
    name: str
    run: Callable[[Any], str]
    needs: tuple[str, ...] = ()  # checks that must pass first


def run_checks(checks: tuple[Check, ...], ctx: Any, report: CheckReport, raise_on_failure: bool) -> CheckReport:
    """Run every check on ``ctx``; raise PluginCheckError listing all failures (when asked)."""
    for check in checks:
        blocked = [n for n in check.needs if report.status.get(n) != "passed"]
        if blocked:
            report.status[check.name] = "skipped"
            report.skipped.append((check.name, f"needs {', '.join(blocked)}"))
            continue
        try:
            report.ok(check.run(ctx))
            report.status[check.name] = "passed"
        except CheckFailed as exc:
            report.status[check.name] = "failed"
            report.failures.append((check.name, str(exc)))
        except Exception as exc:  # the plugin raised: that is this check's finding
            report.status[check.name] = "failed"
            report.failures.append((check.name, f"raised {type(exc).__name__}: {exc}"))
    if report.failures and raise_on_failure:
        raise PluginCheckError(report)
    return report


def declared_class(obj: Any) -> type:
    return obj if isinstance(obj, type) else type(obj)


def check_identity(cls: type, base: type) -> str:
    """The class subclasses the API base and names itself (``name``, ``version``)."""
    problems = []
    if not issubclass(cls, base):
        problems.append(f"{cls.__module__}.{cls.__qualname__} does not subclass motorlab.api.{base.__name__}")
    for attr in ("name", "version"):
        if not isinstance(getattr(cls, attr, None), str) or not getattr(cls, attr):
            problems.append(f"class attribute {attr!r} must be a non-empty string")
    if problems:
        raise CheckFailed("; ".join(problems))
    return f"subclasses motorlab.api.{base.__name__}, name and version declared"


def _param_problems(attr: str, p: Any, seen: set[str]) -> list[str]:
    if not isinstance(p, Param):
        return [f"{attr} holds {p!r}, which is not a motorlab.api.Param"]
    out = []
    if not p.name.isidentifier():
        out.append(f"{attr}: parameter name {p.name!r} is not an identifier (letters, digits, _)")
    if p.name in seen:
        out.append(f"{attr}: parameter {p.name!r} is declared twice")
    seen.add(p.name)
    if p.kind not in PARAM_KINDS:
        return out + [f"{attr}: parameter {p.name!r} has kind {p.kind!r}; valid kinds: {', '.join(PARAM_KINDS)}"]
    if p.low is not None and p.high is not None and p.low > p.high:
        out.append(f"{attr}: parameter {p.name!r} has low {p.low} > high {p.high}")
    if p.kind == "choice" and not p.choices:
        out.append(f"{attr}: choice parameter {p.name!r} declares no choices")
    bad = p.check(p.default)
    if bad is not None:
        out.append(f"{attr}: the default of {p.name!r} ({p.default!r}) is {bad}; valid: {p.describe_valid()}")
    return out


def check_declared_params(params: Any, attr: str, given: dict[str, Any] | None) -> str:
    """Every declared Param well formed with a valid default; the values the check was given declared."""
    if not isinstance(params, (tuple, list)):
        raise CheckFailed(f"{attr} must be a tuple of motorlab.api.Param, got {type(params).__name__}")
    seen: set[str] = set()
    problems = [msg for p in params for msg in _param_problems(attr, p, seen)]
    for k in given or {}:
        if k not in seen:
            problems.append(f"check value {k!r} is not declared in {attr}; declared: {', '.join(sorted(seen))}")
    if problems:
        raise CheckFailed("; ".join(problems))
    return f"{len(seen)} declared {attr} well formed, defaults valid"


def to_json(what: str, value: Any) -> str:
    """``value`` as canonical JSON; CheckFailed says why it cannot be logged."""
    try:
        return json.dumps(value, sort_keys=True, allow_nan=False)
    except ValueError as exc:
        raise CheckFailed(f"{what} contains NaN or infinity ({exc}); the simulation diverged or a value is undefined") from exc
    except TypeError as exc:
        raise CheckFailed(f"{what} is not JSON-serialisable ({exc}); return plain dict/list/str/int/float/bool/None") from exc


@contextlib.contextmanager
def scoped_env(**values: str) -> Iterator[None]:
    """Set environment variables the user has not set, for the duration only (then restore)."""
    saved = {k: os.environ.get(k) for k in values}
    for k, v in values.items():
        os.environ.setdefault(k, v)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v

