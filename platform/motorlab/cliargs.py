"""Checks of command-line arguments shared by every `platform` subcommand.

Each raises :class:`motorlab.errors.BadInput` naming the option and what
would be valid, so every command reports the same mistake the same way.
Imports nothing heavy: subcommand modules use it at start-up.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable, Sequence

from .api import Param
from .errors import BadInput


def output_file(path: str | Path, option: str = "-o", suffixes: Sequence[str] | None = None) -> Path:
    """``path`` as a file the command may create or overwrite: not a directory, in an existing folder.

    ``suffixes`` (lower case, with the dot) restricts the file type.
    """
    out = Path(path)
    if not str(path):
        raise BadInput(f"{option}: an output file path is required")
    if out.is_dir():
        raise BadInput(f"{option} {out}: is a directory; give a file name inside it")
    if not out.parent.exists():
        raise BadInput(f"{option} {out}: directory {out.parent} does not exist")
    if not out.parent.is_dir():
        raise BadInput(f"{option} {out}: {out.parent} is a file, not a directory")
    if suffixes is not None and out.suffix.lower() not in suffixes:
        raise BadInput(f"{option} {out}: unknown file type {out.suffix!r}; valid: {', '.join(suffixes)}")
    return out


def output_dir(path: str | Path, option: str = "-o") -> Path:
    """``path`` as a directory to write into: created (with its parents) unless it exists."""
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise BadInput(f"{option} {out}: exists and is not a directory; give a directory to write into")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"{option} {out}: cannot create this directory ({exc.strerror or exc}); "
                       "give a folder you can write to") from None
    return out


def read_json_file(path: str | Path, what: str, where: str | None = None, fix: str = "") -> Any:
    """The JSON document in a file the user named; BadInput naming the file (``where``, default the
    path), what the file is (``what``, e.g. "calibration file") and ``fix``, how to put it right."""
    import json

    where = where or str(path)
    tail = f"; {fix}" if fix else ""
    try:
        return json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise BadInput(f"{where}: {what} not found{tail}") from None
    except json.JSONDecodeError as exc:
        raise BadInput(f"{where}: {what} is not valid JSON (line {exc.lineno}, column {exc.colno}: {exc.msg}){tail}") from None
    except UnicodeDecodeError as exc:
        raise BadInput(f"{where}: {what} is not valid JSON (not UTF-8 text: {exc.reason} at byte {exc.start}){tail}") from None
    except OSError as exc:
        raise BadInput(f"{where}: cannot read the {what} ({exc.strerror or exc}){tail}") from None


def name_values(items: Iterable[str], declared: Sequence[Param], option: str = "--param") -> dict[str, Any]:
    """``NAME=VALUE`` items checked against declared numeric parameters -> {name: float}."""
    from .registry import did_you_mean

    by_name = {p.name: p for p in declared}
    names = list(by_name)
    values: dict[str, Any] = {}
    for item in items:
        name, sep, raw = item.partition("=")
        name = name.strip()
        if not sep:
            raise BadInput(f"{option} {item!r}: expected NAME=VALUE, e.g. {option} {names[0]}=1; names: {', '.join(names)}")
        spec = by_name.get(name)
        if spec is None:
            raise BadInput(f"{option} {item!r}: unknown parameter {name!r}{did_you_mean(name, names)}; valid: {', '.join(names)}")
        try:
            value = float(raw)
        except ValueError:
            raise BadInput(f"{option} {item!r}: {raw.strip()!r} is not a number") from None
        why = spec.check(value)
        if why is not None:
            raise BadInput(f"{option} {item!r}: {why}; valid: {spec.describe_valid()}")
        values[name] = value
    return values
