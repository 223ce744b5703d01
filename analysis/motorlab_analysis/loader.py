"""Session logs to tidy pandas tables: ``load_session(path_or_paths)``.

One table per topic, one row per message (``/target/shapes``: one row per
shape per frame), nested JSON flattened to columns joined with ``_``
(``outcome_plates_down``, ``data_x``); the target's state variables become
columns of their own (``theta1``, ``masses_1`` .. ``masses_5``).

Times: ``t`` is the message's log time on the session clock in seconds
(``log_time_ns`` keeps the integer). A message field called ``t`` is the
trial time and becomes ``t_trial``; device and arrival times (``t_ns``,
``t_device_ns``, ``t_arrival_ns``, ...) stay integer nanoseconds in their
own columns, never merged with the session clock.

Several logs (or a directory of them) concatenate, with ``session`` and
``participant`` columns in every table.
"""

from __future__ import annotations

import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import pandas as pd

from motorlab.errors import BadInput

from .decoding import LogRecords, parse_metadata_value, read_log

NS_PER_S = 1_000_000_000

# Topics with a documented meaning (docs/ARCHITECTURE.md); others load generically.
SESSION, TRIAL, STATE, SHAPES, HITS, FRAMES, LOG = (
    "/session", "/trial", "/target/state", "/target/shapes", "/hits", "/render/frames", "/log",
)
SENSOR_PREFIX = "/sensor/"
SUMMARY_TOPICS = (TRIAL, HITS)  # what trial_summary / shot_table / aggregate read
KEY_COLUMNS = ["session", "participant", "part"]


def _topic_table(topic: str) -> property:
    """A read-only attribute that is the table of ``topic``."""

    def table(self: "SessionData") -> pd.DataFrame:
        return self[topic]

    return property(table, doc=f"The {topic} table (empty, with key columns, if nothing was logged on it).")


@dataclass
class SessionData:
    """Tables of one or more session logs.

    ``tables`` maps topic -> DataFrame; ``sessions`` has one row per log
    (session, part, log id, participant, protocol, wall time of zero,
    versions, torn, ...); ``metadata`` and ``attachments`` map a log id
    (``P01/session-1``, ``P01/session-1.part2``) -> record name -> content.
    """

    tables: dict[str, pd.DataFrame]
    sessions: pd.DataFrame
    metadata: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    attachments: dict[str, dict[str, bytes]] = field(default_factory=dict)

    def __getitem__(self, topic: str) -> pd.DataFrame:
        """The table of ``topic``; an empty table (with key columns) if nothing was logged on it."""
        if topic in self.tables:
            return self.tables[topic]
        return pd.DataFrame(columns=KEY_COLUMNS + ["t", "log_time_ns"])

    @property
    def topics(self) -> list[str]:
        return sorted(self.tables)

    # The documented topics by name: data.trials is data["/trial"].
    trials = _topic_table(TRIAL)
    hits = _topic_table(HITS)
    state = _topic_table(STATE)
    shapes = _topic_table(SHAPES)
    frames = _topic_table(FRAMES)

    def sensor(self, name: str, kind: str) -> pd.DataFrame:
        return self[f"{SENSOR_PREFIX}{name}/{kind}"]

    @property
    def participants(self) -> list[str]:
        return sorted(self.sessions["participant"].dropna().astype(str).unique())


def load_session(path_or_paths: str | Path | Iterable[str | Path], topics: Iterable[str] | None = None) -> SessionData:
    """Open one session log, several, or a directory of them, into tidy tables.

    A torn log (writer killed: no footer, a torn last chunk) loads everything
    that is complete; ``sessions["torn"]`` says so. ``topics`` limits the
    tables to those topics (``SUMMARY_TOPICS`` is all the trial summaries need),
    which skips decoding the rest: much faster when pooling many sessions.
    """
    paths = _expand(path_or_paths)
    wanted = None if topics is None else set(topics)
    logs = _drop_copies([read_log(p, topics=wanted) for p in paths])
    per_topic: dict[str, list[pd.DataFrame]] = {}
    session_rows, metadata, attachments = [], {}, {}
    for log, (sid, part, log_id) in zip(logs, _log_ids(logs)):
        meta = {name: {k: parse_metadata_value(k, v) for k, v in rec.items()} for name, rec in log.metadata.items()}
        participant = _participant(meta, log)
        metadata[log_id] = meta
        attachments[log_id] = dict(log.attachments)
        session_rows.append(_session_row(sid, part, log_id, participant, log, meta))
        for topic, frame in _topic_frames(log).items():
            _insert_key(frame, "part", part)
            _insert_key(frame, "participant", participant)
            _insert_key(frame, "session", sid, own_wins=False)
            per_topic.setdefault(topic, []).append(frame)
    tables = {t: pd.concat(fs, ignore_index=True) if len(fs) > 1 else fs[0] for t, fs in per_topic.items()}
    return SessionData(tables=tables, sessions=pd.DataFrame(session_rows), metadata=metadata, attachments=attachments)


def _drop_copies(logs: list[LogRecords]) -> list[LogRecords]:
    """Keep one log per recorded session part: a torn log and its `platform recover` output (or
    any copy) share participant, part and wall time of zero; the fuller one is kept, with a
    warning naming both, so no trial is counted twice."""
    kept: dict[tuple, LogRecords] = {}
    order: list[LogRecords] = []
    for log in logs:
        meta = log.metadata.get("session", {})
        key = (meta.get("participant"), meta.get("part", "1"), meta.get("wall_time_of_zero_ns"))
        if key[0] is None or key[2] is None:
            order.append(log)
            continue
        other = kept.get(key)
        if other is None:
            kept[key] = log
            order.append(log)
            continue
        keep, drop = (log, other) if len(log.messages) > len(other.messages) else (other, log)
        warnings.warn(f"{drop.path} records the same session part as {keep.path} (participant {key[0]}, "
                      f"part {key[1]}, same wall time of zero); loading only {keep.path}, which holds more messages",
                      stacklevel=3)
        kept[key] = keep
        order = [keep if o is other else o for o in order]
    return order


def _insert_key(frame: pd.DataFrame, name: str, value, own_wins: bool = True) -> None:
    """Put a key column first; with ``own_wins`` a message's own field of that name wins where present."""
    own = frame.pop(name) if name in frame.columns else None
    if own is not None and own_wins:
        frame.insert(0, name, own.where(own.notna(), value))
    else:
        if own is not None:  # keep the message's field beside the key rather than lose it
            frame.insert(0, f"msg_{name}", own)
        frame.insert(0, name, value)


def _expand(path_or_paths) -> list[Path]:
    items = [path_or_paths] if isinstance(path_or_paths, (str, Path)) else list(path_or_paths)
    if not items:
        raise BadInput("no session logs given; pass one or more .mcap files or a directory holding them")
    paths: list[Path] = []
    for item in items:
        p = Path(item)
        if p.is_dir():
            found = sorted(p.rglob("*.mcap"))
            if not found:
                raise BadInput(f"{p}: directory holds no .mcap session logs")
            paths.extend(found)
        else:
            paths.append(p)
    return paths


_PART = re.compile(r"^(?P<stem>.+)\.part(?P<part>\d+)$")


def _log_ids(logs: list[LogRecords]) -> list[tuple[str, int, str]]:
    """(session, part, log id) per log.

    A resumed session continues in ``<name>.partN.mcap`` (motorlab.scheduler.resume):
    all its parts share one ``session``, ``participant/<name>``, so a trial retried
    in a later part is a second attempt of the same trial; ``part`` tells them apart.
    Different participants' logs often share a file name, hence the participant prefix.
    """
    out: list[tuple[str, int, str]] = []
    for log in logs:
        meta = log.metadata.get("session", {})
        stem, part = log.path.stem, 1
        m = _PART.match(stem)
        if m:
            stem, part = m.group("stem"), int(m.group("part"))
        try:
            part = int(meta.get("part", part))
        except ValueError:
            pass
        participant = meta.get("participant")
        sid = meta.get("session_id") or (f"{participant}/{stem}" if participant else stem)
        base, n = sid, 2
        while any(o[0] == sid and o[1] == part for o in out):  # the same log twice, or copies
            sid, n = f"{base}~{n}", n + 1
        out.append((sid, part, sid if part == 1 else f"{sid}.part{part}"))
    return out


def _participant(meta: dict, log: LogRecords) -> str | None:
    value = meta.get("session", {}).get("participant")
    if value is None:  # a log torn before its metadata: fall back on the /session or /trial messages
        for m in log.messages:
            if isinstance(m.data, dict) and m.data.get("participant") is not None:
                value = m.data["participant"]
                break
    return None if value is None else str(value)


def _session_row(sid: str, part: int, log_id: str, participant, log: LogRecords, meta: dict) -> dict[str, Any]:
    session_meta = meta.get("session", {})
    protocol = meta.get("protocol", {})
    wall = session_meta.get("wall_time_of_zero_ns")
    row: dict[str, Any] = {
        "session": sid,
        "part": part,
        "log": log_id,
        "participant": participant,
        "path": str(log.path),
        "protocol": _protocol_name(protocol),
        "wall_time_of_zero_ns": wall,
        "wall_time_of_zero": pd.to_datetime(wall, unit="ns", utc=True) if isinstance(wall, (int, float)) else pd.NaT,
        "n_messages": len(log.messages),
        "torn": log.torn,
        "torn_reason": log.torn_reason,
        "undecodable": log.undecodable,
        "duration_s": (max(m.log_time_ns for m in log.messages) / NS_PER_S) if log.messages else 0.0,
    }
    for key, value in session_meta.items():
        if key not in row and key not in ("participant", "session_id", "part"):
            row[key] = value
    return row


def _protocol_name(protocol: dict) -> str | None:
    """The protocol's name (its ``name`` or ``study``) from the resolved-protocol metadata,
    whichever key holds the JSON; else the protocol file's name."""
    candidates = [protocol] + [v for v in protocol.values() if isinstance(v, dict)]
    for key in ("name", "study"):
        for c in candidates:
            if isinstance(c.get(key), str):
                return c[key]
    path = protocol.get("path")
    return Path(path).stem if isinstance(path, str) and path else None


# ---------------------------------------------------------------------------
# Messages -> rows
# ---------------------------------------------------------------------------


def _topic_frames(log: LogRecords) -> dict[str, pd.DataFrame]:
    rows: dict[str, list[dict[str, Any]]] = {}
    for m in log.messages:
        base = {"t": m.log_time_ns / NS_PER_S, "log_time_ns": m.log_time_ns}
        if not isinstance(m.data, dict):
            rows.setdefault(m.topic, []).append({**base, "value": m.data})
            continue
        if m.topic == SHAPES:
            rows.setdefault(m.topic, []).extend(_shape_rows(base, m.data))
        elif m.topic == STATE:
            rows.setdefault(m.topic, []).append({**base, **_state_row(m.data)})
        else:
            rows.setdefault(m.topic, []).append({**base, **_flatten(_rename_t(m.data))})
    frames = {}
    for topic, rs in rows.items():
        frame = pd.DataFrame.from_records(rs)
        if topic == STATE:
            frame = _expand_fixed_lists(frame)
        # Chunks of a torn log may interleave; tables are in session-clock order.
        frames[topic] = frame.sort_values("log_time_ns", kind="stable", ignore_index=True)
    return frames


def _rename_t(data: dict) -> dict:
    """A message's own ``t`` is trial time; ``t`` in the tables is the session clock."""
    if "t" in data and "t_trial" not in data:
        data = dict(data)
        data["t_trial"] = data.pop("t")
    return data


def _flatten(data: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            out.update(_flatten(value, name + "_"))
        else:
            out[name] = value
    return out


def _state_row(data: dict) -> dict[str, Any]:
    data = _rename_t(data)
    row = _flatten({k: v for k, v in data.items() if k != "state"})
    state = data.get("state", {})
    if isinstance(state, dict):
        for key, value in _flatten(state).items():
            if key == "t":  # a target may repeat its trial time inside its state
                row.setdefault("t_trial", value)
                continue
            row[f"state_{key}" if key in row or key in _RESERVED else key] = value
    return row


_RESERVED = {"t", "log_time_ns", "session", "participant", "part"}


def _expand_fixed_lists(frame: pd.DataFrame) -> pd.DataFrame:
    """A state variable that is always a list of the same length of numbers (masses of the five
    plates) becomes numbered columns, from 1 like the plates; lists whose length varies
    (plates_down) stay lists."""
    for col in [c for c in frame.columns if frame[c].dtype == object]:
        values = frame[col]
        if not values.map(lambda v: isinstance(v, list)).all():
            continue
        lengths = {len(v) for v in values}
        if len(lengths) != 1 or not all(x is None or (isinstance(x, (int, float)) and not isinstance(x, bool))
                                        for v in values for x in v):
            continue
        (n,) = lengths
        wide = pd.DataFrame(values.tolist(), index=frame.index, dtype=float,
                            columns=[f"{col}_{i}" for i in range(1, n + 1)])
        at = frame.columns.get_loc(col)
        frame = pd.concat([frame.iloc[:, :at], wide, frame.iloc[:, at + 1:]], axis=1)
    return frame


def _shape_rows(base: dict, data: dict) -> list[dict[str, Any]]:
    data = _rename_t(data)
    frame_fields = _flatten({k: v for k, v in data.items() if k != "shapes"})
    shapes = data.get("shapes") or []
    return [{**base, **frame_fields, **_flatten(s)} for s in shapes if isinstance(s, dict)]


def logs_from_env(var: str, runs_dir: str | Path = "runs", newest_only: bool = False) -> list[Path]:
    """Logs named by environment variable ``var`` (paths or directories, ``os.pathsep``-separated),
    else those under ``runs_dir`` (relative to the working directory or the repository root):
    the newest one if ``newest_only``, else all. Used by the notebooks in ``analysis/``.
    """
    value = os.environ.get(var, "").strip()
    if value:
        return [Path(p) for p in value.split(os.pathsep) if p]
    repo_root = Path(__file__).resolve().parents[2]
    for base in (Path.cwd() / runs_dir, repo_root / runs_dir):
        found = sorted(base.rglob("*.mcap"), key=lambda p: p.stat().st_mtime) if base.is_dir() else []
        if found:
            return found[-1:] if newest_only else found
    raise BadInput(
        f"no session log: set {var} to a .mcap file (or a directory of them), "
        f"or run `platform run protocols/pilot.yaml` so that {runs_dir}/ holds one"
    )
