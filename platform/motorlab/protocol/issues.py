"""Located validation problems and the exception that carries all of them.

Every problem found in a protocol becomes one `Issue`; the loader collects
them all and raises a single `ProtocolError`, so a researcher fixes a file
in one pass instead of one error per run.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable

from ..errors import BadInput

# More than this many problems usually means the wrong file; show the first ones.
MAX_SHOWN = 40


def format_path(loc: Iterable[Any]) -> str:
    """('blocks', 1, 'conditions', 0, 'params', 'b1') -> 'blocks[1].conditions[0].params.b1'."""
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(top level)"


def short_repr(value: Any, limit: int = 60) -> str:
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def type_word(value: Any) -> str:
    """How a YAML reader would name the type of ``value``."""
    return {dict: "a mapping", list: "a list", str: "a string", bool: "a boolean", type(None): "null",
            int: "an integer", float: "a number"}.get(type(value), type(value).__name__)


def got(value: Any) -> str:
    """The bad value and its type, in every message: "got '2' (a string)"."""
    if isinstance(value, list):
        return f"got a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    if isinstance(value, dict):
        return f"got {type_word(value)}"
    return f"got {short_repr(value)} ({type_word(value)})"


@dataclass(frozen=True)
class Issue:
    """One problem: where (file, 1-based line/column, field path), what, and what would be valid."""

    file: str
    line: int
    column: int
    path: str
    message: str
    valid: str = ""
    context: str = ""  # names for the indices in the path: "block main, condition high-damping"

    def __str__(self) -> str:
        where = f"{self.file}:{self.line}:{self.column}"
        named = f" ({self.context})" if self.context else ""
        field = f" {self.path}{named}:" if self.path else ""
        valid = f"; valid: {self.valid}" if self.valid else ""
        return f"{where}:{field} {self.message}{valid}"


class ProtocolError(BadInput):
    """A protocol file could not be used; ``issues`` lists every problem found."""

    def __init__(self, file: str, issues: list[Issue]):
        self.file = file
        self.issues = list(issues)
        shown = [f"  {i}" for i in self.issues[:MAX_SHOWN]]
        if len(self.issues) > MAX_SHOWN:
            shown.append(f"  ... and {len(self.issues) - MAX_SHOWN} more")
        n = len(self.issues)
        head = f"{file}: {n} problem{'s' if n != 1 else ''} in protocol"
        super().__init__(head + ":\n" + "\n".join(shown))
