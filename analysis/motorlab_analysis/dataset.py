"""Many sessions, one query: session logs to a Hive-partitioned Parquet dataset.

``DIR/<table>/study=<study>/participant=<id>/session=<n>/part-<k>.parquet``
(docs/spec/cli.md), one file per log: a resumed session's parts share
their session's partition, each in its own file, so exporting a log again
replaces exactly that log's rows. Tables:

- ``trials``: one row per trial attempt (``summary.trial_summary``: labels,
  condition, resolved parameters ``param_*``, shots, outcome), with the
  protocol's definition of the trial's condition joined on
  (``condition_activator_delay_s``, ``condition_weight``, ``condition_params``
  as JSON text). The per-shot wide columns (``shot3_t`` ...) are left out:
  their number varies by trial, and the ``hits`` table has every shot.
- ``hits``: one row per resolved hit as on ``/hits``, with the trial's
  labels and parameters joined on (``trial_key, block, condition,
  practice, repetition, param_*``).
- ``target_state``: ``/target/state`` (one row per simulation step).
- ``frames``: ``/render/frames`` (one row per displayed frame).

The partition keys (study, participant, session) live in the directory
names only, as Hive readers expect; ``session_id`` keeps the loader's
session name and ``part`` the log part. Nested values are JSON text.
"""

from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

import pandas as pd

from motorlab.errors import BadInput

from .export import _plain
from .loader import FRAMES, HITS, STATE, TRIAL, SessionData, load_session
from .summary import trial_summary

TABLES = ("trials", "hits", "target_state", "frames")
TOPICS_READ = (TRIAL, HITS, STATE, FRAMES)  # the rest (scene images, sensor events) is never decoded: 3-4x faster
PARTITION_KEYS = ("study", "participant", "session")
JOIN_FROM_TRIALS = ("trial_key", "block", "condition", "practice", "repetition")
_SESSION_IN_NAME = re.compile(r"session-(\d+)")


@dataclass
class Exported:
    log: Path
    partition: str  # study=<s>/participant=<p>/session=<n>
    part: int
    rows: dict[str, int]


def _partition_value(value: Any, what: str, log: Path) -> str:
    text = str(value)
    if not text or "/" in text or "=" in text or text in (".", ".."):
        raise BadInput(f"{log}: {what} {text!r} cannot name a Hive partition (empty, or holds '/' or '='); "
                       "valid: a protocol name such as P01")
    return text


def session_number(data: SessionData, log: Path) -> int:
    """The session number: the log's metadata (`platform run --session N`), else ``session-N`` in its file name, else 1."""
    meta = next(iter(data.metadata.values()), {}).get("session", {})
    for candidate in (meta.get("session"), (_SESSION_IN_NAME.search(log.name) or [None, None])[1]):
        try:
            return int(candidate)
        except (TypeError, ValueError):
            continue
    return 1


def _conditions(data: SessionData) -> dict[tuple[str, str], dict[str, Any]]:
    """(block, condition) -> the protocol's definition of that condition, from the resolved-protocol metadata."""
    meta = next(iter(data.metadata.values()), {}).get("protocol", {})
    resolved = meta.get("resolved")
    if isinstance(resolved, str):
        try:
            resolved = json.loads(resolved)
        except ValueError:
            resolved = None
    out: dict[tuple[str, str], dict[str, Any]] = {}
    for block in (resolved or {}).get("blocks", []) if isinstance(resolved, dict) else []:
        for cond in block.get("conditions", []):
            out[(block.get("name"), cond.get("name"))] = {
                "condition_activator_delay_s": cond.get("activator_delay_s"),
                "condition_weight": cond.get("weight"),
                "condition_params": json.dumps(cond.get("params") or {}, sort_keys=True),
            }
    return out


def _trials(data: SessionData) -> pd.DataFrame:
    table = trial_summary(data)
    table = table[[c for c in table.columns if not re.fullmatch(r"shot\d+_\w+", c)]].copy()
    defs = _conditions(data)
    for col in ("condition_activator_delay_s", "condition_weight", "condition_params"):
        table[col] = [defs.get((b, c), {}).get(col) for b, c in zip(table.get("block", []), table.get("condition", []))]
    table["condition_activator_delay_s"] = pd.to_numeric(table["condition_activator_delay_s"], errors="coerce")
    table["condition_weight"] = pd.to_numeric(table["condition_weight"], errors="coerce")
    return table


def _hits(data: SessionData, trials: pd.DataFrame) -> pd.DataFrame:
    hits = data.hits.copy()
    if hits.empty:
        return hits
    labels = [c for c in (*JOIN_FROM_TRIALS, *sorted(c for c in trials.columns if c.startswith("param_"))) if c in trials.columns]
    # One row per (part, trial index): a trial retried within a part keeps its first attempt's labels (they are equal).
    per_trial = trials.drop_duplicates(["part", "trial_index"])[["part", "trial_index", *labels]]
    hits = hits.drop(columns=[c for c in labels if c in hits.columns])
    return hits.merge(per_trial, on=["part", "trial_index"], how="left")


def session_tables(data: SessionData) -> dict[str, pd.DataFrame]:
    """The four exported tables of one log's data, partition keys dropped (they are the directories)."""
    trials = _trials(data)
    tables = {"trials": trials, "hits": _hits(data, trials), "target_state": data.state.copy(), "frames": data.frames.copy()}
    out = {}
    for name, frame in tables.items():
        frame = frame.rename(columns={"session": "session_id"}).drop(columns=[c for c in ("participant", "study") if c in frame.columns])
        out[name] = _typed(_plain(frame))
    return out


def _typed(frame: pd.DataFrame) -> pd.DataFrame:
    """One Parquet type per column whatever the session: text columns (even all-null ones) are strings."""
    for col in frame.columns:
        if frame[col].dtype == object:
            frame[col] = frame[col].astype("string")
    return frame


def _write_atomic(frame: pd.DataFrame, path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    frame.to_parquet(tmp, index=False)
    os.replace(tmp, path)  # a reader sees the old file or the new one, never half of one


def export_log(log: str | Path, out_dir: str | Path) -> Exported:
    """Export one session log (one part) into the dataset under ``out_dir``, replacing its earlier export."""
    log = Path(log)
    data = load_session(log, topics=TOPICS_READ)
    session_meta = next(iter(data.metadata.values()), {}).get("session", {})
    row = data.sessions.iloc[0]
    study = _partition_value(session_meta.get("study") or row.get("protocol") or "unknown", "study", log)
    participant = _partition_value(row["participant"], "participant", log)
    partition = f"study={study}/participant={participant}/session={session_number(data, log)}"
    part = int(row["part"])
    rows = {}
    for name, frame in session_tables(data).items():
        _write_atomic(frame, Path(out_dir) / name / partition / f"part-{part}.parquet")
        rows[name] = len(frame)
    return Exported(log, partition, part, rows)


def export_dataset(logs: Iterable[str | Path], out_dir: str | Path, progress: Callable[[Exported], None] | None = None) -> list[Exported]:
    """Export every log (files or directories of them), one at a time: memory stays that of one session."""
    from .loader import _expand

    done = []
    for log in _expand(logs):
        done.append(export_log(log, out_dir))
        if progress is not None:
            progress(done[-1])
    return done
