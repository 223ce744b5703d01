"""Finding what an interrupted session already did, so --resume never repeats a trial.

Layout: the first part of a session is the protocol's output path
(``session-1.mcap``); each resume writes the next part beside it
(``session-1.part2.mcap``, ``.part3`` ...). Before resuming, a torn part is
rewritten in place into a valid MCAP file holding every complete record; the
torn original is kept next to it as ``<name>.torn`` (raw data is never
destroyed). A trial is finished when its ``end`` or ``aborted`` event reached
the file; everything the salvage reads had been flushed.
"""

from __future__ import annotations

import os
import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..errors import BadInput
from ..logging import schemas
from ..protocol.seeds import is_legacy_seed_of
from ..logging.reader import RecoverySummary, drop_undecodable, finished_trials, salvage, summarise, trial_events, write_salvage


def part_path(base: Path, part: int) -> Path:
    return base if part == 1 else base.with_name(f"{base.stem}.part{part}{base.suffix}")


def existing_parts(base: Path) -> list[tuple[int, Path]]:
    """(part number, path) of every part of the session on disk, in order."""
    out = [(1, base)] if base.exists() else []
    pat = re.compile(re.escape(base.stem) + r"\.part(\d+)" + re.escape(base.suffix) + "$")
    if base.parent.is_dir():
        for p in base.parent.iterdir():
            m = pat.match(p.name)
            if m:
                out.append((int(m.group(1)), p))
    return sorted(out)


@dataclass
class ResumeState:
    finished: dict[int, dict[str, Any]]  # trial_index -> its end/aborted event
    next_part: int
    next_path: Path
    parts: list[Path]
    repaired: list[RecoverySummary] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    legacy_seeds: bool = False  # written before seeds fit in 53 bits: continue with the 63-bit ones


def repair_in_place(path: Path) -> RecoverySummary | None:
    """Rewrite a torn part into a valid file (keeping the original as .torn); None if it was complete."""
    s = drop_undecodable(salvage(path))
    if s.complete and not s.dropped_chunks and not s.undecodable:
        return None
    tmp = path.with_name(path.name + ".recovering")
    write_salvage(s, tmp)
    backup = path.with_name(path.name + ".torn")
    # Keep the torn bytes under a second name first (a hard link: instant), then swap the repaired
    # file in atomically: a crash at any point leaves the session's part file in place.
    if backup.exists():
        backup.unlink()
    try:
        os.link(path, backup)
    except OSError:
        shutil.copy2(path, backup)
    os.replace(tmp, path)
    return summarise(s, str(path))


def prepare_resume(base: Path, participant: str, plan_trials: list[Any]) -> ResumeState:
    """Repair torn parts, collect finished trials, and check they match the plan exactly."""
    parts = existing_parts(base)
    by_index = {int(t.index): t for t in plan_trials}
    finished: dict[int, dict[str, Any]] = {}
    repaired: list[RecoverySummary] = []
    warnings: list[str] = []
    legacy_seeds = False
    for _, path in parts:
        r = repair_in_place(path)
        if r is not None:
            repaired.append(r)
        s = salvage(path)
        meta = s.metadata_dict(schemas.METADATA_SESSION) or {}
        if meta.get("participant") not in (None, participant):
            raise BadInput(f"{path}: this log belongs to participant {meta.get('participant')!r}, not {participant!r}; "
                           "check --out and --participant")
        prepared = {int(e["trial_index"]): e for e in trial_events(s) if e.get("event") == "prepare"}
        for idx, ev in finished_trials(s).items():
            plan = by_index.get(idx)
            seen = prepared.get(idx, ev)
            logged = int(seen.get("seed", plan.seed if plan is not None else 0))
            legacy = plan is not None and is_legacy_seed_of(logged, int(plan.seed))
            legacy_seeds = legacy_seeds or legacy
            if plan is None or str(seen.get("trial_key")) != str(plan.key) or (logged != int(plan.seed) and not legacy):
                want = f"{plan.key!r} seed {plan.seed}" if plan is not None else "no such trial"
                raise BadInput(
                    f"{path}: trial {idx + 1} was run as {seen.get('trial_key')!r} seed {seen.get('seed')}, but the protocol now plans "
                    f"{want}; the protocol, its seed or the counterbalancing ledger changed since the session started. "
                    "Resume with the original protocol, or start a new session with another --out"
                )
            if idx in finished:
                warnings.append(f"{path}: trial {idx + 1} ({plan.key}) is also finished in an earlier part; keeping the earlier one")
                continue
            finished[idx] = {**ev, "_part_path": str(path)}
    next_part = (parts[-1][0] + 1) if parts else 1
    return ResumeState(finished, next_part, part_path(base, next_part), [p for _, p in parts], repaired, warnings, legacy_seeds)


def read_outcomes(paths: list[Path]) -> dict[int, dict[str, Any]]:
    """trial_index -> end/aborted event over several (valid) parts; for summaries."""
    out: dict[int, dict[str, Any]] = {}
    for p in paths:
        for idx, ev in finished_trials(salvage(p)).items():
            out.setdefault(idx, {**ev, "_part_path": str(p)})
    return out


__all__ = ["ResumeState", "existing_parts", "part_path", "prepare_resume", "read_outcomes", "repair_in_place"]
