"""Block orders across participants, kept in a persistent ledger.

The ledger (JSON, next to the study's output) records which order each
participant got, so a rerun, a resume or a protocol whose participant list
grew gives participant P07 exactly the order it had before.

Latin square: a Williams design (balanced for first-order carry-over): n
rows for an even number of blocks, 2n rows for an odd number. A listed
participant takes the row at its position in the participant list unless
another participant already holds that slot in the ledger; it then takes
the lowest free slot.
"""

from __future__ import annotations

import fcntl
import json
import os
from contextlib import contextmanager
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Iterator

from ..errors import BadInput
from .models import Protocol
from .seeds import rng

LEDGER_FORMAT = "motorlab.counterbalance-ledger/1"


def williams_square(n: int) -> list[list[int]]:
    """Rows of a Williams Latin square on 0..n-1 (each row an order)."""
    if n < 1:
        return []
    first = [0]
    lo, hi = 1, n - 1
    for i in range(1, n):
        if i % 2:
            first.append(lo)
            lo += 1
        else:
            first.append(hi)
            hi -= 1
    rows = [[(x + r) % n for x in first] for r in range(n)]
    if n % 2:
        rows += [list(reversed(r)) for r in rows]
    return rows


def counterbalanced_blocks(protocol: Protocol) -> list[str]:
    cb = protocol.counterbalance
    if cb.blocks is not None:
        return list(cb.blocks)
    return [b.name for b in protocol.blocks if not b.practice]


def orders(protocol: Protocol) -> list[list[str]]:
    """Every order the design cycles through (latin_square), or the one fixed order."""
    names = counterbalanced_blocks(protocol)
    if protocol.counterbalance.method == "latin_square":
        return [[names[i] for i in row] for row in williams_square(len(names))]
    return [names]


def balance_warning(protocol: Protocol, n_participants: int) -> str | None:
    """Why the design is unbalanced (participants not a multiple of the block orders), or None."""
    if protocol.counterbalance.method != "latin_square" or len(counterbalanced_blocks(protocol)) < 2:
        return None
    k = len(orders(protocol))
    if n_participants % k == 0:
        return None
    lo, hi = (n_participants // k) * k, (n_participants // k + 1) * k
    fix = f"{lo} or {hi}" if lo else str(hi)
    return (f"{n_participants} participants is not a multiple of the {k} block orders of the Latin square: "
            f"the orders are not used equally often, so order effects do not cancel ({fix} participants would balance it)")


def full_order(protocol: Protocol, arranged: list[str]) -> list[str]:
    """The file's block order with the counterbalanced blocks' positions refilled."""
    cbset = set(counterbalanced_blocks(protocol))
    it = iter(arranged)
    return [next(it) if b.name in cbset else b.name for b in protocol.blocks]


def assign_order(protocol: Protocol, participant: str, participant_list: list[str],
                 ledger_path: str | Path | None) -> tuple[list[str], int | None]:
    """(block order for the whole session, slot in the design or None)."""
    method = protocol.counterbalance.method
    names = counterbalanced_blocks(protocol)
    if method == "fixed" or len(names) < 2:
        return [b.name for b in protocol.blocks], None
    if ledger_path is None:
        raise BadInput(f"counterbalancing method {method!r} needs a ledger file to keep assignments "
                       "stable; pass ledger_path (see motorlab.protocol.ledger_path)")
    ledger_path = Path(ledger_path)
    with _locked(ledger_path):
        ledger = _read(ledger_path, protocol, method, names)
        entry = ledger["assignments"].get(participant)
        if entry is None:
            taken = {a["slot"] for a in ledger["assignments"].values()}
            slot = participant_list.index(participant) if participant in participant_list else 0
            if slot in taken:
                slot = next(s for s in range(len(taken) + 1) if s not in taken)
            if method == "latin_square":
                rows = orders(protocol)
                arranged = rows[slot % len(rows)]
            else:
                perm = rng(protocol.seed, participant, "block-order").permutation(len(names))
                arranged = [names[i] for i in perm]
            entry = {"slot": slot, "order": arranged,
                     "assigned_at": datetime.now(timezone.utc).isoformat(timespec="seconds")}
            ledger["assignments"][participant] = entry
            _write(ledger_path, ledger)
        arranged = entry.get("order")
        if not isinstance(arranged, list) or sorted(arranged) != sorted(names):
            raise BadInput(f"{ledger_path}: assignments.{participant}.order is {arranged!r}, which is not an "
                           f"order of the counterbalanced blocks {names}; the ledger was edited or belongs "
                           "to another protocol")
        return full_order(protocol, arranged), int(entry["slot"])


def _read(path: Path, protocol: Protocol, method: str, names: list[str]) -> dict[str, Any]:
    fresh = {"format": LEDGER_FORMAT, "study": protocol.study, "method": method, "blocks": names,
             "assignments": {}}
    if not path.exists():
        return fresh
    try:
        ledger = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise BadInput(f"{path}: counterbalancing ledger is not readable JSON ({exc}); "
                       "restore it from backup: it records which block order each participant got") from None
    if not isinstance(ledger, dict) or ledger.get("format") != LEDGER_FORMAT or not isinstance(
            ledger.get("assignments"), dict):
        raise BadInput(f"{path}: not a counterbalancing ledger (expected format {LEDGER_FORMAT!r})")
    for pid, entry in ledger["assignments"].items():
        if not (isinstance(entry, dict) and isinstance(entry.get("slot"), int) and not isinstance(entry["slot"], bool)
                and entry["slot"] >= 0 and isinstance(entry.get("order"), list)):
            raise BadInput(f"{path}: assignments.{pid} must be {{\"slot\": non-negative integer, \"order\": "
                           f"[block names]}}, got {entry!r}; the ledger was edited by hand")
    for key, want in (("study", protocol.study), ("method", method), ("blocks", names)):
        if ledger.get(key) != want:
            raise BadInput(f"{path}: ledger has {key} {ledger.get(key)!r} but the protocol now has {want!r}; "
                           "changing the design mid-study would unbalance it. Use a new output folder for "
                           "a new design, or move the old ledger away deliberately")
    return ledger


def _write(path: Path, ledger: dict[str, Any]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(ledger, fh, indent=2)
        fh.write("\n")
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)  # atomic: a crash leaves the old or the new ledger, never half of one


@contextmanager
def _locked(path: Path) -> Iterator[None]:
    """Two sessions started at once must not both take the same free slot."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path.with_name(path.name + ".lock"), "a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
