"""load_protocol: YAML file -> validated Protocol, or one ProtocolError listing every problem.

Order of checks, all of which run so that every problem is reported at once:
bytes (size, UTF-8, binary) -> YAML (syntax, tags, duplicate keys, depth,
aliases) -> schema (pydantic, with locations and "did you mean") -> plugin
declarations (names, ranges, files) -> cross-field rules.
"""

from __future__ import annotations

import json
import math
import re
import string
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from .. import registry
from ..errors import BadInput
from . import yamlsafe
from .issues import Issue, ProtocolError, format_path, short_repr
from .models import BREAK_FIELDS, OUTPUT_FIELDS, Protocol
# A session of 20 000 trials already lasts days; more is a typo (or a file built to exhaust memory).
MAX_TRIALS_PER_SESSION = 20_000

from .plugins import Declared, Resolver, check_values, declaration, default_resolver


def load_protocol(path: str | Path, resolver: Resolver | None = None) -> Protocol:
    """Read and validate a protocol file; raise ProtocolError listing every problem."""
    path = Path(path)
    label = str(path)
    try:
        with open(path, "rb") as fh:
            data = fh.read(yamlsafe.MAX_BYTES + 1)
    except IsADirectoryError:
        raise ProtocolError(label, [Issue(label, 1, 1, "", "is a directory, not a protocol file")]) from None
    except FileNotFoundError:
        raise ProtocolError(label, [Issue(label, 1, 1, "", "no such file")]) from None
    except OSError as exc:
        raise ProtocolError(label, [Issue(label, 1, 1, "", f"cannot read: {exc.strerror or exc}")]) from None
    return load_protocol_bytes(data, label=label, base_dir=path.resolve().parent, resolver=resolver,
                               source_path=path.resolve())


def load_protocol_bytes(data: bytes, label: str = "<protocol>", base_dir: Path | None = None,
                        resolver: Resolver | None = None, source_path: Path | None = None) -> Protocol:
    """As load_protocol, from bytes; ``base_dir`` resolves relative file references."""
    base_dir = Path(base_dir) if base_dir is not None else Path.cwd()
    resolver = resolver or default_resolver
    try:
        text = yamlsafe.decode(data)
    except yamlsafe.YamlProblem as p:
        raise ProtocolError(label, [Issue(label, p.line, p.column, "", p.message)]) from None
    root, problems = yamlsafe.parse(text)
    issues = [Issue(label, p.line, p.column, format_path(p.path) if p.path else "", p.message) for p in problems]
    if root is None:
        if not issues:  # a stream with no document: only comments / blank lines
            issues.append(Issue(label, 1, 1, "", "the file has only comments or blank lines; the top level "
                                "must be a mapping (study:, seed:, target:, blocks: ...)",
                                "see docs/protocols.md or protocols/pilot.yaml"))
        raise ProtocolError(label, issues)
    if root.kind != "map":
        got = {"seq": "a list"}.get(root.kind, f"the value {short_repr(root.value)}")
        issues.append(Issue(label, root.line, root.column, "",
                            f"the top level must be a mapping (study:, seed:, target:, blocks: ...), got {got}",
                            "see docs/protocols.md or protocols/pilot.yaml"))
        raise ProtocolError(label, issues)

    checker = _Checker(label, root, base_dir, resolver)
    checker.issues.extend(issues)
    plain = root.to_plain()
    model = None
    try:
        model = Protocol.model_validate(plain)
    except ValidationError as exc:
        checker.schema_errors(exc)
    declared = checker.plugins(plain)
    if model is not None:
        checker.cross_fields(model)
    checker.non_finite(root, (), set(), {(i.line, i.column) for i in checker.issues})
    if checker.issues:
        raise ProtocolError(label, sorted(checker.issues, key=lambda i: (i.line, i.column)))
    model._source_path = source_path
    model._source_text = text
    model._declared = declared
    return model


class _Checker:
    def __init__(self, label: str, root: yamlsafe.Node, base_dir: Path, resolver: Resolver):
        self.label, self.root, self.base_dir, self.resolver = label, root, base_dir, resolver
        self.issues: list[Issue] = []

    def add(self, loc: tuple[Any, ...], message: str, valid: str = "", at_key: bool = False) -> None:
        node = yamlsafe.locate_key(self.root, loc) if at_key else yamlsafe.locate(self.root, loc)[0]
        self.issues.append(Issue(self.label, node.line, node.column, format_path(loc), message, valid))

    # -- schema ---------------------------------------------------------------
    def schema_errors(self, exc: ValidationError) -> None:
        for err in exc.errors(include_url=False):
            loc = tuple(err["loc"])
            kind = err["type"]
            if kind == "extra_forbidden":
                fields = _fields_at(loc[:-1])
                self.add(loc, f"unknown key {loc[-1]!r}{registry.did_you_mean(loc[-1], fields)}",
                         "keys here: " + ", ".join(fields), at_key=True)
            elif kind == "missing":
                self.add(loc, f"missing required key {loc[-1]!r}", "see docs/protocols.md")
            else:
                msg = err["msg"].removeprefix("Value error, ")
                # pydantic speaks Python; researchers read YAML.
                msg = re.sub(r"a valid dictionary( or instance of \w+)?", "a mapping (key: value lines)", msg)
                msg = msg.replace("a valid list", "a list ([a, b] or '- ' lines)")
                valid = ""
                if kind == "literal_error":
                    choices = re.findall(r"'([^']*)'", err.get("ctx", {}).get("expected", ""))
                    msg = f"invalid choice {short_repr(err['input'])}{registry.did_you_mean(str(err['input']), choices)}"
                    valid = ", ".join(choices)
                elif kind == "string_pattern_mismatch":
                    msg = f"invalid name {short_repr(err['input'])}"
                    valid = "1-64 characters: letters, digits, '_', '.', '-' (starting with a letter or digit)"
                elif kind not in ("value_error",) and not isinstance(err["input"], (dict, list)):
                    msg += f" (got {short_repr(err['input'])})"
                    if kind == "string_type":  # YAML reads no/yes/on/off/~ and digits as non-text
                        msg += "; put it in quotes if you mean the text"
                elif kind in ("model_type", "dict_type", "list_type"):
                    msg += f" (got {_type_word(err['input'])})"
                self.add(loc, msg, valid)

    # -- plugins --------------------------------------------------------------
    def _declared(self, kind: str, name: Any, loc: tuple[Any, ...]) -> Declared | None:
        if not isinstance(name, str):
            return None  # reported by the schema
        try:
            return declaration(kind, name, self.resolver)
        except BadInput as exc:
            self.add(loc, str(exc))
        except Exception as exc:  # a broken resolver/plugin must not look like a crash of ours
            self.add(loc, f"{kind} plugin {name!r} could not be loaded: {type(exc).__name__}: {exc}")
        return None

    def plugins(self, plain: dict[str, Any]) -> dict[str, Any]:
        """Check target params, condition overrides, sensor settings, file references."""
        declared: dict[str, Any] = {"target": None, "sensors": []}
        target = plain.get("target")
        if isinstance(target, dict) and "plugin" in target:
            decl = self._declared("target", target["plugin"], ("target", "plugin"))
            declared["target"] = decl
            if decl is not None:
                check_values(decl, target.get("params", {}), ("target", "params"), self.add, self.base_dir)
                blocks = plain.get("blocks")
                for bi, block in enumerate(blocks if isinstance(blocks, list) else []):
                    conds = block.get("conditions") if isinstance(block, dict) else None
                    for ci, cond in enumerate(conds if isinstance(conds, list) else []):
                        if isinstance(cond, dict) and "params" in cond:
                            check_values(decl, cond["params"], ("blocks", bi, "conditions", ci, "params"),
                                         self.add, self.base_dir)
        sensors = plain.get("sensors")
        for si, sensor in enumerate(sensors if isinstance(sensors, list) else []):
            if not isinstance(sensor, dict):
                continue
            decl = None
            if "plugin" in sensor:
                decl = self._declared("sensor", sensor["plugin"], ("sensors", si, "plugin"))
                if decl is not None:
                    check_values(decl, sensor.get("settings", {}), ("sensors", si, "settings"), self.add,
                                 self.base_dir)
            declared["sensors"].append(decl)
            calib = sensor.get("calibration")
            if isinstance(calib, str):
                self._calibration(calib, ("sensors", si, "calibration"))
        return declared

    def _calibration(self, ref: str, loc: tuple[Any, ...]) -> None:
        path = (self.base_dir / ref).resolve()
        if not path.is_file():
            self.add(loc, f"calibration file not found: {path}",
                     "a path relative to the protocol file; create it with `platform calibrate` "
                     "(or remove 'calibration:' to run uncalibrated)")
            return
        try:
            content = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            self.add(loc, f"calibration file {path} is not readable JSON: {exc}", "a JSON object")
            return
        if not isinstance(content, dict):
            self.add(loc, f"calibration file {path} holds {_type_word(content)}, not a JSON object", "a JSON object")

    # -- cross-field ----------------------------------------------------------
    def cross_fields(self, p: Protocol) -> None:
        names = [b.name for b in p.blocks]
        for i, n in enumerate(names):
            if n in names[:i]:
                self.add(("blocks", i, "name"), f"block name {n!r} is used twice", "unique block names")
        for bi, b in enumerate(p.blocks):
            cn = [c.name for c in b.conditions]
            for ci, n in enumerate(cn):
                if n in cn[:ci]:
                    self.add(("blocks", bi, "conditions", ci, "name"),
                             f"condition name {n!r} is used twice in block {b.name!r}", "unique condition names")
        plugins = [s.plugin for s in p.sensors]
        for si, n in enumerate(plugins):
            if n in plugins[:si]:
                self.add(("sensors", si, "plugin"), f"sensor {n!r} is listed twice", "each sensor plugin once")
        cb = p.counterbalance
        if cb.blocks is not None:
            for i, n in enumerate(cb.blocks):
                if n not in names:
                    self.add(("counterbalance", "blocks", i), f"no block named {n!r}{registry.did_you_mean(n, names)}",
                             ", ".join(names))
                elif n in cb.blocks[:i]:
                    self.add(("counterbalance", "blocks", i), f"block {n!r} is listed twice", "each block once")
            if cb.method == "fixed":
                self.add(("counterbalance", "blocks"), "'blocks' has no effect with method 'fixed'",
                         "method latin_square or random, or remove 'blocks'")
        n_trials = sum(b.repetitions * sum(c.weight for c in b.conditions) for b in p.blocks)
        if n_trials > MAX_TRIALS_PER_SESSION:
            self.add(("blocks",), f"{n_trials} trials per session (repetitions x weights, summed over blocks)",
                     f"at most {MAX_TRIALS_PER_SESSION}")
        self._template(p.output, ("output",), OUTPUT_FIELDS, required=("participant",))
        if not p.output.endswith(".mcap"):
            self.add(("output",), f"output file must end in '.mcap': got {short_repr(p.output)}",
                     "e.g. " + "runs/{study}/{participant}/session-{session}.mcap")
        if p.screens.between_blocks is not None:
            self._template(p.screens.between_blocks.text, ("screens", "between_blocks", "text"), BREAK_FIELDS)

    def _template(self, text: str, loc: tuple[Any, ...], allowed: tuple[str, ...], required: tuple[str, ...] = ()) -> None:
        valid = ", ".join("{" + a + "}" for a in allowed)
        try:
            parsed = [(f, spec, conv) for _, f, spec, conv in string.Formatter().parse(text) if f is not None]
        except ValueError as exc:
            self.add(loc, f"bad placeholder syntax in {short_repr(text)}: {exc}", valid + " (write {{ }} for braces)")
            return
        used = [f for f, _, _ in parsed]
        for f, spec, conv in parsed:
            if spec or conv:  # "{participant:d}" would fail (or pad to any width) when filled in
                self.add(loc, f"placeholder {{{f}{'!' + conv if conv else ''}{':' + spec if spec else ''}}} "
                         "has a conversion or format spec", valid + ", plain")
        for f in used:
            if f not in allowed:
                self.add(loc, f"unknown placeholder {{{f}}}{registry.did_you_mean(f, allowed)}", valid)
        for r in required:
            if r not in used:
                self.add(loc, f"must contain {{{r}}}, or every participant writes to the same file", valid)

    # -- NaN / inf anywhere (plugin params may have no declaration to catch them) --
    def non_finite(self, node: yamlsafe.Node, loc: tuple[Any, ...], seen: set[int],
                   reported: set[tuple[int, int]]) -> None:
        if id(node) in seen:  # aliased nodes: check once
            return
        seen.add(id(node))
        if node.kind == "scalar":
            if isinstance(node.value, float) and not math.isfinite(node.value) and (node.line, node.column) not in reported:
                self.issues.append(Issue(self.label, node.line, node.column, format_path(loc),
                                         f"{node.raw} is not a finite number", "a finite number"))
        elif node.kind == "seq":
            for i, child in enumerate(node.items):
                self.non_finite(child, loc + (i,), seen, reported)
        else:
            for k, (_, child) in node.entries.items():
                self.non_finite(child, loc + (k,), seen, reported)


def _type_word(value: Any) -> str:
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "an integer", float: "a number"}.get(type(value), type(value).__name__)


def _model_at(loc: tuple[Any, ...]) -> type[BaseModel] | None:
    """The pydantic model class that validates the mapping at ``loc``."""
    model: type[BaseModel] = Protocol
    for part in loc:
        if isinstance(part, int):
            continue
        field = model.model_fields.get(part)
        if field is None:
            return None
        nxt = _find_model(field.annotation)
        if nxt is None:
            return None
        model = nxt
    return model


def _find_model(annotation: Any) -> type[BaseModel] | None:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _find_model(arg)
        if found is not None:
            return found
    return None


def _fields_at(loc: tuple[Any, ...]) -> list[str]:
    model = _model_at(loc)
    return sorted(model.model_fields) if model is not None else []
