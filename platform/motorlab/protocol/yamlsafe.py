"""Safe, located YAML: plain data plus the file:line:column of every value.

Why not ``yaml.safe_load``: it forgets where values came from, silently keeps
the last of two duplicate keys, and its composer recurses (a deeply nested
file overflows the stack). This module builds its own small node tree from
PyYAML's event stream with an explicit stack, so that

* every node keeps its 1-based line and column,
* duplicate keys, non-standard tags (``!!python/object``, ``!foo``,
  ``!!binary``...), undefined/recursive aliases, nesting deeper than
  ``MAX_DEPTH`` and alias "bombs" (more than ``MAX_NODES`` values after
  expansion) are reported as located problems, and
* nothing is ever constructed except str/int/float/bool/None/list/dict.
"""

from __future__ import annotations

from dataclasses import dataclass, field
import re
from typing import Any

import yaml

MAX_BYTES = 1 << 20  # 1 MiB: a protocol is a page of text, not a data set
MAX_DEPTH = 32
MAX_NODES = 100_000

_T = "tag:yaml.org,2002:"
STR, INT, FLOAT, BOOL, NULL = _T + "str", _T + "int", _T + "float", _T + "bool", _T + "null"
SEQ, MAP, MERGE = _T + "seq", _T + "map", _T + "merge"
_SCALAR_TAGS = {STR, INT, FLOAT, BOOL, NULL}
# Implicitly resolved tags we deliberately read as the text the user typed.
_AS_TEXT = {_T + "timestamp", _T + "value", _T + "yaml"}


# libyaml's parser is ~25x faster than PyYAML's pure-Python one (a 1 MiB file:
# 0.6 s instead of 15 s); only its event stream is used, so both behave alike.
_SafeBase = getattr(yaml, "CSafeLoader", yaml.SafeLoader) if yaml.__with_libyaml__ else yaml.SafeLoader


class ProtocolLoader(_SafeBase):  # type: ignore[misc, valid-type]
    """SafeLoader that also reads YAML 1.2 exponent floats ("1e-3", "2E6") as numbers.

    YAML 1.1 (PyYAML) requires a dot, so ``timeout_s: 1e3`` would be the
    string "1e3": a needless trap for researchers. Only the parser's events
    and the resolver are used; nothing is constructed through it.
    """


ProtocolLoader.add_implicit_resolver(
    FLOAT, re.compile(r"^[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+$"), list("-+0123456789"))


class YamlProblem(Exception):
    """A problem that stops reading: ``line``/``column`` are 1-based."""

    def __init__(self, message: str, line: int = 1, column: int = 1, path: tuple[Any, ...] = ()):
        super().__init__(message)
        self.message, self.line, self.column, self.path = message, line, column, path


@dataclass(eq=False)
class Node:
    """One value of the document. Aliased nodes are shared, not copied."""

    kind: str  # "scalar" | "seq" | "map"
    line: int
    column: int
    value: Any = None  # scalars: the constructed value
    items: list["Node"] = field(default_factory=list)  # seq
    # map: key text -> (key node, value node), in file order
    entries: dict[str, tuple["Node", "Node"]] = field(default_factory=dict)
    size: int = 1  # values in this subtree after alias expansion
    raw: str | None = None  # scalars: the text as typed (keys are names, not values)
    merged_keys: set[str] = field(default_factory=set)  # map entries that came from '<<'

    def to_plain(self) -> Any:
        """The Python value: dict / list / scalar (depth is bounded by MAX_DEPTH)."""
        if self.kind == "scalar":
            return self.value
        if self.kind == "seq":
            return [n.to_plain() for n in self.items]
        return {k: v.to_plain() for k, (_, v) in self.entries.items()}


def locate(root: Node, loc: tuple[Any, ...]) -> tuple[Node, bool]:
    """The node at a field path, or the deepest existing ancestor (found=False)."""
    node = root
    for part in loc:
        if node.kind == "map" and isinstance(part, str) and part in node.entries:
            node = node.entries[part][1]
        elif node.kind == "seq" and isinstance(part, int) and 0 <= part < len(node.items):
            node = node.items[part]
        else:
            return node, False
    return node, True


def locate_key(root: Node, loc: tuple[Any, ...]) -> Node:
    """The key node for the last element of ``loc`` (for 'unknown key' errors)."""
    parent, found = locate(root, loc[:-1])
    if found and parent.kind == "map" and isinstance(loc[-1], str) and loc[-1] in parent.entries:
        return parent.entries[loc[-1]][0]
    return locate(root, loc)[0]


def _mark(mark: Any) -> tuple[int, int]:
    return (mark.line + 1, mark.column + 1) if mark is not None else (1, 1)


def decode(data: bytes) -> str:
    """UTF-8 text of a protocol file, or YamlProblem saying why it is not one."""
    if len(data) > MAX_BYTES:
        raise YamlProblem(f"file is {len(data)} bytes; a protocol may be at most {MAX_BYTES} bytes (1 MiB)")
    if not data.strip():
        raise YamlProblem("file is empty; a protocol is a YAML mapping (see docs/protocols.md)")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        col = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise YamlProblem(f"not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start}); "
                          "save the protocol as UTF-8", line, col) from None
    if "\x00" in text:
        pos = text.index("\x00")
        raise YamlProblem("binary data (NUL character); a protocol is a YAML text file",
                          text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1)
    return text


def parse(text: str) -> tuple[Node | None, list[YamlProblem]]:
    """Parse one YAML document into a Node tree.

    Returns (root, problems). Fatal problems (syntax, depth, size) give
    root=None; non-fatal ones (duplicate keys, tags) still return a tree.
    """
    problems: list[YamlProblem] = []
    loader = None
    try:
        loader = ProtocolLoader(text)
        root = _build(loader, problems)
    except YamlProblem as exc:
        problems.append(exc)
        return None, problems
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line, col = _mark(mark)
        what = " ".join(x for x in (exc.context, exc.problem) if x)
        problems.append(YamlProblem(f"YAML syntax error: {what}", line, col))
        return None, problems
    except yaml.YAMLError as exc:  # reader errors (control characters) carry a position too
        pos = getattr(exc, "position", None)
        line, col = (text.count("\n", 0, pos) + 1, pos - (text.rfind("\n", 0, pos) + 1) + 1) if pos else (1, 1)
        problems.append(YamlProblem(f"cannot read YAML: {exc}".split("\n")[0], line, col))
        return None, problems
    finally:
        if loader is not None:
            loader.dispose()
    return root, problems


def _shown(tag: str) -> str:
    return "!!" + tag[len(_T):] if tag.startswith(_T) else tag


def _scalar(loader: ProtocolLoader, ev: Any, problems: list[YamlProblem], path: tuple[Any, ...]) -> Node:
    line, col = _mark(ev.start_mark)
    explicit = ev.tag not in (None, "!")
    tag = ev.tag if explicit else loader.resolve(yaml.ScalarNode, ev.value, ev.implicit)
    if explicit and tag not in _SCALAR_TAGS:
        problems.append(YamlProblem(f"YAML tag {_shown(ev.tag)!r} is not allowed; use plain values "
                                    "(strings, numbers, true/false, null, lists, mappings)", line, col, path))
        return Node("scalar", line, col, value=ev.value, raw=ev.value)
    if tag == STR or tag in _AS_TEXT or tag not in _SCALAR_TAGS:
        return Node("scalar", line, col, value=ev.value, raw=ev.value)
    ynode = yaml.ScalarNode(tag, ev.value, ev.start_mark, ev.end_mark, ev.style)
    try:
        value = loader.yaml_constructors[tag](loader, ynode)
    except Exception as exc:  # e.g. an int with 5000 digits, or "!!int abc"
        problems.append(YamlProblem(f"cannot read {ev.value[:40]!r} as {tag.rsplit(':', 1)[-1]}: "
                                    f"{type(exc).__name__}", line, col, path))
        return Node("scalar", line, col, value=ev.value, raw=ev.value)
    return Node("scalar", line, col, value=value, raw=ev.value)


def _build(loader: ProtocolLoader, problems: list[YamlProblem]) -> Node | None:
    return _TreeBuilder(loader, problems).run()


class _TreeBuilder:
    """The node tree from the parser's event stream, iteratively (no recursion on deep nesting)."""

    def __init__(self, loader: ProtocolLoader, problems: list[YamlProblem]):
        self.loader, self.problems = loader, problems
        self.anchors: dict[str, Node | None] = {}  # None while the anchored node is still open
        self.stack: list[list[Any]] = []  # open collections: [node, anchor, pending key node or None]
        self.root: Node | None = None
        self.documents = 0

    def run(self) -> Node | None:
        while True:
            ev = self.loader.get_event()
            if isinstance(ev, yaml.StreamEndEvent):
                return self.root
            if isinstance(ev, yaml.DocumentStartEvent):
                self.document(ev)
            elif isinstance(ev, yaml.AliasEvent):
                self.alias(ev)
            elif isinstance(ev, yaml.ScalarEvent):
                node = _scalar(self.loader, ev, self.problems, self.where(len(self.stack)))
                if ev.anchor:
                    self.anchors[ev.anchor] = node
                self.attach(node)
            elif isinstance(ev, (yaml.SequenceStartEvent, yaml.MappingStartEvent)):
                self.open(ev)
            elif isinstance(ev, (yaml.SequenceEndEvent, yaml.MappingEndEvent)):
                node, anchor, _ = self.stack.pop()
                if anchor:
                    self.anchors[anchor] = node
                self.attach(node)
            # StreamStart and DocumentEnd carry nothing

    def where(self, depth: int) -> tuple[Any, ...]:
        """Field path of the value now being read inside the first ``depth`` open collections."""
        out: list[Any] = []
        for node, _, pending in self.stack[:depth]:
            if node.kind == "seq":
                out.append(len(node.items))
            elif pending is not None:
                out.append(pending.raw if pending.raw is not None else "?")
        return tuple(out)

    def attach(self, child: Node) -> None:
        if not self.stack:
            self.root = child
            return
        frame = self.stack[-1]
        parent: Node = frame[0]
        if parent.kind == "seq":
            parent.items.append(child)
        elif frame[2] is None:  # this child is a key
            frame[2] = child
        else:
            key, frame[2] = frame[2], None
            _add_entry(parent, key, child, self.problems, self.where(len(self.stack) - 1))
        parent.size += child.size
        if parent.size > MAX_NODES:
            raise YamlProblem(f"more than {MAX_NODES} values (after expanding aliases); "
                              "a protocol should be far smaller: is this an alias bomb?",
                              parent.line, parent.column)

    def document(self, ev: Any) -> None:
        self.documents += 1
        if self.documents > 1:
            line, col = _mark(ev.start_mark)
            raise YamlProblem("more than one YAML document ('---'); a protocol is a single mapping", line, col)

    def alias(self, ev: Any) -> None:
        line, col = _mark(ev.start_mark)
        if ev.anchor not in self.anchors:
            raise YamlProblem(f"alias *{ev.anchor} refers to no anchor &{ev.anchor} above it", line, col)
        target = self.anchors[ev.anchor]
        if target is None:
            raise YamlProblem(f"alias *{ev.anchor} is inside its own anchor (recursive)", line, col)
        self.attach(target)

    def open(self, ev: Any) -> None:
        line, col = _mark(ev.start_mark)
        kind = "seq" if isinstance(ev, yaml.SequenceStartEvent) else "map"
        if len(self.stack) >= MAX_DEPTH:
            raise YamlProblem(f"nested more than {MAX_DEPTH} levels deep; a protocol needs only a few", line, col)
        std = SEQ if kind == "seq" else MAP
        if ev.tag not in (None, "!", std):
            self.problems.append(YamlProblem(f"YAML tag {_shown(ev.tag)!r} is not allowed; use plain lists and mappings",
                                             line, col, self.where(len(self.stack))))
        node = Node(kind, line, col)
        if ev.anchor:
            self.anchors[ev.anchor] = None
        self.stack.append([node, ev.anchor, None])


def _add_entry(parent: Node, key: Node, value: Node, problems: list[YamlProblem], path: tuple[Any, ...]) -> None:
    if key.kind != "scalar":
        problems.append(YamlProblem("a mapping key must be a plain name, not a list or mapping",
                                    key.line, key.column))
        return
    # '<<' is YAML's merge key: copy the merged mapping's entries that are not set here.
    if key.value == "<<" and value.kind in ("map", "seq"):
        sources = [value] if value.kind == "map" else value.items
        for src in sources:
            if src.kind != "map":
                problems.append(YamlProblem("'<<' (merge) needs a mapping or a list of mappings",
                                            src.line, src.column))
                continue
            for k, (kn, vn) in src.entries.items():
                if k not in parent.entries:
                    parent.entries[k] = (kn, vn)
                    parent.merged_keys.add(k)
        return
    # Keys are names: 'yes', '1' or 'null' as a key mean the text typed, not a bool/int/None.
    name = key.raw if key.raw is not None else str(key.value)
    if name in parent.entries and name not in parent.merged_keys:
        first = parent.entries[name][0]
        problems.append(YamlProblem(f"duplicate key {name!r} (first set at line {first.line}); "
                                    "YAML would silently keep only the last one",
                                    key.line, key.column, path + (name,)))
    parent.merged_keys.discard(name)
    parent.entries[name] = (key, value)
