"""Tables to Parquet, for labs that pool many sessions in DuckDB, Spark or pandas.

One file per table. Columns that hold nested values (lists, dicts) or
mixed types are written as JSON text, so every file has one plain type
per column and reads the same in every engine.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import pandas as pd

from .loader import SessionData


def _plain(frame: pd.DataFrame) -> pd.DataFrame:
    """Object columns that pyarrow cannot type cleanly become JSON text (None stays null)."""
    out = frame.copy()
    for col in out.columns:
        if out[col].dtype != object:
            continue
        kinds = {type(v) for v in out[col] if v is not None and not (isinstance(v, float) and pd.isna(v))}
        if kinds <= {str} or kinds <= {bool}:
            continue
        if kinds <= {int, float}:  # numbers with gaps (a field some messages lack)
            out[col] = pd.to_numeric(out[col], errors="coerce")
            continue
        out[col] = [None if v is None or (isinstance(v, float) and pd.isna(v)) else json.dumps(v, default=str)
                    for v in out[col]]
    return out


def export_parquet(tables: Mapping[str, pd.DataFrame], out_dir: str | Path) -> list[Path]:
    """Write each table to ``out_dir/<name>.parquet``; returns the paths written."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    for name, frame in tables.items():
        path = out_dir / f"{name}.parquet"
        _plain(frame).to_parquet(path, index=False)
        written.append(path)
    return written


def topic_table_name(topic: str) -> str:
    """'/target/state' -> 'target_state', '/sensor/rig/spots' -> 'sensor_rig_spots'."""
    return topic.strip("/").replace("/", "_") or "root"


def session_tables(data: SessionData, include_topics: bool = True) -> dict[str, pd.DataFrame]:
    """The analysis tables (trials, shots, aggregates, sessions) and, optionally, every topic's table."""
    from .summary import aggregate, shot_table, trial_summary

    shots = shot_table(data)
    trials = trial_summary(data)
    tables = {"sessions": data.sessions, "trials": trials, "shots": shots, "aggregates": aggregate(trials)}
    if include_topics:
        for topic in data.topics:
            tables[topic_table_name(topic)] = data[topic]
    return tables
