"""Parquet export: one plain type per column, values unchanged, every topic's table written."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd

from motorlab_analysis import load_session
from motorlab_analysis.export import export_parquet, session_tables


def test_nested_and_gappy_columns_become_plain_types(tmp_path):
    frame = pd.DataFrame({
        "elements_down": [["plate4", "plate1"], None, ["plate2"]],
        "settings": [{"fps": 30}, {"fps": 60}, None],
        "hits": pd.Series([5, None, 3.5], dtype=object),
        "label": ["a", None, "c"],
    })
    (path,) = export_parquet({"t": frame}, tmp_path)
    back = pd.read_parquet(path)
    assert [json.loads(v) if isinstance(v, str) else None for v in back["elements_down"]] == [["plate4", "plate1"], None, ["plate2"]]
    assert json.loads(back["settings"][1]) == {"fps": 60}
    assert back["hits"].dtype.kind == "f" and back["hits"][0] == 5 and np.isnan(back["hits"][1])
    assert [v if isinstance(v, str) else None for v in back["label"]] == ["a", None, "c"]


def test_session_tables_round_trip_through_parquet(scripted, tmp_path):
    path, truth = scripted
    data = load_session(path)
    tables = session_tables(data)
    written = export_parquet(tables, tmp_path)
    assert {p.stem for p in written} >= {"trials", "shots", "aggregates", "sessions", "hits", "target_state", "trial"}
    state = pd.read_parquet(tmp_path / "target_state.parquet")
    np.testing.assert_array_equal(state["theta1"], [m["state"]["theta1"] for _, m in truth.logged["/target/state"]])
    shots = pd.read_parquet(tmp_path / "shots.parquet")
    np.testing.assert_array_equal(shots["split_s"], tables["shots"]["split_s"])
