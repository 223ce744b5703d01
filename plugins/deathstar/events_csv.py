"""Reader of the ``t,plate`` events CSV (shots heard) of docs/spec/measured-data.md.

One reader for everything that takes shots from a file: ``platform simulate``
(any shots, in any order) and the measured-dataset reader behind
``platform diagnose`` (``strict=True``: the spec's order, which lines the
shots up with the angles' t = 0). Errors are BadInput naming the file, the
line as an editor counts it, the column and what would be valid.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

from motorlab.errors import BadInput

from .dynamics import N_PLATES

COLUMNS = ("t", "plate")
FIRST_PLATE = 4  # the coloured plate, always shot first: its departure defines t = 0
_VALID_PLATES = f"valid: 1..{N_PLATES}"


def read_events(path: str | Path, strict: bool = False) -> list[tuple[float, int]]:
    """Shots ``(t, plate)`` in file order.

    Always checked: a header naming ``t`` and ``plate`` (any case, other
    columns ignored), one field per header column, finite times, plates
    1..5, each plate at most once. ``strict`` adds what the spec promises of
    a measured trial: at least one shot, rows in time order, plate 4 first.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise BadInput(f"{path}: no such file; give a CSV of shots with columns t,plate (docs/spec/measured-data.md)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise BadInput(f"{path}: cannot read it as UTF-8 text ({exc}); give a CSV with columns t,plate") from None
    # Blank lines are skipped but still counted, so line numbers match an editor's.
    rows = [(i + 1, r) for i, r in enumerate(csv.reader(text.splitlines())) if any(c.strip() for c in r)]
    if not rows:
        raise BadInput(f"{path}: the file is empty; it needs a header line 't,plate' and one row per shot")
    header_line, raw_header = rows[0]
    header = [c.strip().lower() for c in raw_header]
    if any(c not in header for c in COLUMNS):
        raise BadInput(f"{path}, line {header_line}: header is {','.join(raw_header)!r}; "
                       "it must name the columns t and plate (e.g. 't,plate')")
    it, ip = header.index("t"), header.index("plate")
    if strict and len(rows) == 1:
        raise BadInput(f"{path}: no shots; the first row must be plate {FIRST_PLATE} at t = -shot_to_departure_s")

    shots: list[tuple[float, int]] = []
    line_of_plate: dict[int, int] = {}
    for line, r in rows[1:]:
        if len(r) != len(header):
            raise BadInput(f"{path}, line {line}: {len(r)} fields, expected {len(header)} ({','.join(header)})")
        t = _time(r[it].strip(), f"{path}, line {line}, column t")
        plate = _plate(r[ip].strip(), f"{path}, line {line}, column plate")
        if strict and not shots and plate != FIRST_PLATE:
            raise BadInput(f"{path}, line {line}: the first shot knocks off plate {plate}; "
                           f"it must be plate {FIRST_PLATE}, whose departure defines t = 0")
        if strict and shots and t < shots[-1][0]:
            raise BadInput(f"{path}, line {line}: t = {t:g} is earlier than the row before (t = {shots[-1][0]:g}); "
                           "shots must be in time order")
        if plate in line_of_plate:
            raise BadInput(f"{path}, line {line}: plate {plate} is shot again (first on line {line_of_plate[plate]}); "
                           "a plate cannot be knocked off twice, each leaves the star once")
        line_of_plate[plate] = line
        shots.append((t, plate))
    return shots


def _time(raw: str, where: str) -> float:
    if not raw:
        raise BadInput(f"{where}: empty; every row needs the time the shot was heard, in seconds")
    try:
        t = float(raw)
    except ValueError:
        raise BadInput(f"{where}: {raw!r} is not a number (seconds)") from None
    if not math.isfinite(t):
        raise BadInput(f"{where}: {raw!r} is not finite; give the time the shot was heard in seconds")
    return t


def _plate(raw: str, where: str) -> int:
    try:
        plate = float(raw)
    except ValueError:
        raise BadInput(f"{where}: {raw!r} is not a plate number; {_VALID_PLATES}") from None
    if not plate.is_integer() or not 1 <= plate <= N_PLATES:
        raise BadInput(f"{where}: {raw!r} is not a plate number; {_VALID_PLATES}")
    return int(plate)
