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
import types
import typing
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from .. import registry
from ..errors import BadInput
from . import yamlsafe
from .issues import Issue, ProtocolError, format_path, got, short_repr, type_word
from .models import BREAK_FIELDS, DEFAULT_OUTPUT, OUTPUT_FIELDS, Protocol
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
    plain = checker.plain
    model = None
    try:
        model = Protocol.model_validate(plain)
    except ValidationError as exc:
        checker.schema_errors(exc)
    declared = checker.plugins(plain)
    checker.cross_fields(plain)  # on the plain data: reported even when the schema found problems too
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
        self.plain: Any = root.to_plain()
        self.issues: list[Issue] = []

    def add(self, loc: tuple[Any, ...], message: str, valid: str = "", at_key: bool = False) -> None:
        node = yamlsafe.locate_key(self.root, loc) if at_key else yamlsafe.locate(self.root, loc)[0]
        self.issues.append(Issue(self.label, node.line, node.column, format_path(loc), message, valid,
                                 _context(self.plain, loc)))

    # -- schema ---------------------------------------------------------------
    def schema_errors(self, exc: ValidationError) -> None:
        """pydantic's errors in the plugin parameters' style: what is wrong, the value and its
        type, and ``valid: ...`` from the field's own declaration (pydantic speaks Python;
        researchers read YAML)."""
        for err in exc.errors(include_url=False):
            loc = tuple(err["loc"])
            kind = err["type"]
            value = err.get("input")
            if kind == "extra_forbidden":
                fields = _fields_at(loc[:-1])
                self.add(loc, f"unknown key {loc[-1]!r}{registry.did_you_mean(loc[-1], fields)}",
                         ", ".join(fields), at_key=True)
            elif kind == "missing":
                self.add(loc, f"missing required key {loc[-1]!r}", "see docs/protocols.md")
            elif kind == "literal_error":
                choices = re.findall(r"'([^']*)'", err.get("ctx", {}).get("expected", ""))
                self.add(loc, f"invalid choice: {got(value)}{registry.did_you_mean(str(value), choices)}", ", ".join(choices))
            elif kind == "string_pattern_mismatch":
                self.add(loc, f"invalid name: {got(value)}",
                         "1-64 characters: letters, digits, '_', '.', '-' (starting with a letter or digit)")
            elif kind in _SCHEMA_WORDS:
                msg = f"{_SCHEMA_WORDS[kind]}: {got(value)}"
                if kind == "string_type":  # YAML reads no/yes/on/off/~ and digits as non-text
                    msg += "; put it in quotes if you mean the text"
                self.add(loc, msg, _valid_for(loc))
            else:  # a model's own rule (its message says what to do) or a rare pydantic error
                msg = err["msg"].removeprefix("Value error, ")
                if kind != "value_error":
                    msg += f": {got(value)}"
                self.add(loc, msg, _valid_for(loc) if kind != "value_error" else "")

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
            self.add(loc, f"calibration file {path} holds {type_word(content)}, not a JSON object", "a JSON object")

    # -- cross-field ----------------------------------------------------------
    def cross_fields(self, plain: dict[str, Any]) -> None:
        """Rules across fields, on the plain YAML data: whatever else is wrong, these are checked
        wherever the values they need are usable (wrong types are the schema's to report)."""
        blocks = _list(plain.get("blocks"))
        names = [_text(b, "name") for b in blocks]
        for i, n in enumerate(names):
            if n is not None and n in names[:i]:
                self.add(("blocks", i, "name"), f"block name {n!r} is used twice", "unique block names")
        for bi, b in enumerate(blocks):
            cn = [_text(c, "name") for c in _list(b.get("conditions") if isinstance(b, dict) else None)]
            for ci, n in enumerate(cn):
                if n is not None and n in cn[:ci]:
                    self.add(("blocks", bi, "conditions", ci, "name"),
                             f"condition name {n!r} is used twice in block {names[bi]!r}", "unique condition names")
        plugins = [_text(sen, "plugin") for sen in _list(plain.get("sensors"))]
        for si, n in enumerate(plugins):
            if n is not None and n in plugins[:si]:
                self.add(("sensors", si, "plugin"), f"sensor {n!r} is listed twice", "each sensor plugin once")
        cb = plain.get("counterbalance")
        cb = cb if isinstance(cb, dict) else {}
        known = [n for n in names if n is not None]
        if isinstance(cb.get("blocks"), list):
            listed = cb["blocks"]
            for i, n in enumerate(listed):
                if not isinstance(n, str):
                    continue
                if n not in known:
                    self.add(("counterbalance", "blocks", i), f"no block named {n!r}{registry.did_you_mean(n, known)}",
                             ", ".join(known))
                elif n in listed[:i]:
                    self.add(("counterbalance", "blocks", i), f"block {n!r} is listed twice", "each block once")
            if cb.get("method", "fixed") == "fixed":
                self.add(("counterbalance", "blocks"), "'blocks' has no effect with method 'fixed'",
                         "method latin_square or random, or remove 'blocks'")
        n_trials = sum(_count(b, "repetitions") * sum(_count(c, "weight") for c in _list(b.get("conditions"), [{}]))
                       for b in blocks if isinstance(b, dict))
        if n_trials > MAX_TRIALS_PER_SESSION:
            self.add(("blocks",), f"{n_trials} trials per session (repetitions x weights, summed over blocks)",
                     f"at most {MAX_TRIALS_PER_SESSION}")
        output = plain.get("output", DEFAULT_OUTPUT)
        if isinstance(output, str):
            self._template(output, ("output",), OUTPUT_FIELDS, required=("participant",))
            if not output.endswith(".mcap"):
                self.add(("output",), f"output file must end in '.mcap': {got(output)}",
                         "e.g. " + DEFAULT_OUTPUT)
            self._stays_under_out(output)
        screens = plain.get("screens")
        between = screens.get("between_blocks") if isinstance(screens, dict) else None
        if isinstance(between, dict) and isinstance(between.get("text"), str):
            self._template(between["text"], ("screens", "between_blocks", "text"), BREAK_FIELDS)

    def _stays_under_out(self, output: str) -> None:
        """Logs stay under --out: a protocol received from elsewhere must not place them anywhere."""
        parts = Path(output).parts
        if Path(output).is_absolute() or output.startswith("~"):
            self.add(("output",), f"output is an absolute path, {got(output)}; logs must stay under "
                     "the folder given by --out (default: the current folder)", "a relative path, e.g. " + DEFAULT_OUTPUT)
        elif ".." in parts:
            self.add(("output",), f"output leaves the --out folder through '..', {got(output)}; logs must stay under "
                     "the folder given by --out (default: the current folder)",
                     "a relative path without '..' segments, e.g. " + DEFAULT_OUTPUT)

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
                                         f"not a finite number: got {node.raw} (a number)", "a finite number",
                                         _context(self.plain, loc)))
        elif node.kind == "seq":
            for i, child in enumerate(node.items):
                self.non_finite(child, loc + (i,), seen, reported)
        else:
            for k, (_, child) in node.entries.items():
                self.non_finite(child, loc + (k,), seen, reported)


def _list(value: Any, default: list | None = None) -> list:
    """A YAML list as given, else ``default`` (a wrong type is reported by the schema)."""
    return value if isinstance(value, list) else (default if default is not None else [])


def _text(mapping: Any, key: str) -> str | None:
    value = mapping.get(key) if isinstance(mapping, dict) else None
    return value if isinstance(value, str) else None


def _count(mapping: Any, key: str) -> int:
    """repetitions / weight as given, 1 (their default) when absent or unusable."""
    value = mapping.get(key, 1) if isinstance(mapping, dict) else 1
    return value if isinstance(value, int) and not isinstance(value, bool) and value >= 1 else 1


_SCHEMA_WORDS = {
    "int_type": "not an integer", "int_parsing": "not an integer", "int_from_float": "not a whole number",
    "float_type": "not a number", "float_parsing": "not a number", "finite_number": "not a finite number",
    "bool_type": "not true or false", "bool_parsing": "not true or false", "string_type": "not text",
    "greater_than_equal": "below the minimum", "greater_than": "below the minimum",
    "less_than_equal": "above the maximum", "less_than": "above the maximum",
    "too_short": "too few items", "too_long": "too many items",
    "string_too_short": "too short", "string_too_long": "too long",
    "dict_type": "not a mapping (key: value lines)", "model_type": "not a mapping (key: value lines)",
    "model_attributes_type": "not a mapping (key: value lines)", "list_type": "not a list ([a, b] or '- ' lines)",
}
_BOUNDS = (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<"))


def _valid_for(loc: tuple[Any, ...]) -> str:
    """What the schema accepts at ``loc``, from the field's declaration: "a finite number > 0 and <= 600 (s)"."""
    if not loc or not isinstance(loc[-1], str):
        return ""
    model = _model_at(loc[:-1])
    field = model.model_fields.get(loc[-1]) if model is not None else None
    if field is None:
        return ""
    ann = field.annotation
    union = typing.get_origin(ann) in (typing.Union, types.UnionType)
    kinds = [a for a in (typing.get_args(ann) if union else (ann,)) if a is not type(None)]
    kind = kinds[0] if kinds else None
    base = typing.get_origin(kind) or kind
    word = {int: "an integer", float: "a finite number", bool: "true or false", str: "text", list: "a list"}.get(base)
    if word is None:
        return "a mapping (key: value lines)" if isinstance(kind, type) and issubclass(kind, BaseModel) else ""
    bounds = [f"{sym} {getattr(m, attr)}" for m in field.metadata for attr, sym in _BOUNDS if hasattr(m, attr)]
    sizes = [getattr(m, a) for m in field.metadata for a in ("min_length", "max_length") if getattr(m, a, None) is not None]
    text = word + (" " + " and ".join(bounds) if bounds else "")
    if base in (list, str) and len(sizes) == 2:
        text += f" of {sizes[0]}-{sizes[1]} {'items' if base is list else 'characters'}"
    if loc[-1].endswith("_s"):
        text += " (s)"
    return text


def _context(plain: Any, loc: tuple[Any, ...]) -> str:
    """The names behind the indices of a path: blocks[1].conditions[2] -> "block main, condition high-damping"."""
    names = []
    node = plain
    for prev, part in zip(("",) + loc, loc):
        node = node.get(part) if isinstance(node, dict) and not isinstance(part, int) else (
            node[part] if isinstance(node, list) and isinstance(part, int) and part < len(node) else None)
        if isinstance(part, int) and isinstance(node, dict):
            label = {"blocks": "block", "conditions": "condition", "sensors": "sensor"}.get(prev)
            name = node.get("plugin" if prev == "sensors" else "name")
            if label and isinstance(name, str):
                names.append(f"{label} {name}")
        if node is None:
            break
    return ", ".join(names)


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
