"""Reader of measured-trial datasets (docs/spec/measured-data.md).

Accepts what real tracking data looks like (noise, gross outliers, NaN gaps,
any frame rate) without preparation, and rejects malformed datasets with a
BadInput that names the file, the line or field, and what would be valid.
Outliers are *not* removed here: that is the analysis' job (see
motorlab_analysis.diagnose.noise), so the reader returns exactly the file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import pandas as pd
import yaml

from deathstar.events_csv import read_events  # the events format is the Death Star's
from motorlab.errors import BadInput

ANGLE_COLUMNS = ("theta1", "theta2")


@dataclass
class MeasuredTrial:
    name: str
    t: np.ndarray  # (M,) s, increasing
    angles: np.ndarray  # (M, 2) rad, theta1 and theta2; NaN where the tracker lost the target
    shots: list[tuple[float, int]]  # heard shots (t, plate), time order, plate 4 first

    @property
    def duration(self) -> float:
        return float(self.t[-1]) if self.t.size else 0.0


@dataclass
class MeasuredDataset:
    path: Path
    fps: float
    shot_to_departure_s: float
    parameters: dict[str, float]
    trials: list[MeasuredTrial] = field(default_factory=list)

    @property
    def trial_names(self) -> list[str]:
        return [tr.name for tr in self.trials]


def _number(value: Any, where: str, low: float | None = None, strictly_positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(float(value)):
        raise BadInput(f"{where}: {value!r} is not a finite number")
    v = float(value)
    if strictly_positive and not v > 0:
        raise BadInput(f"{where}: must be > 0, got {v:g}")
    if low is not None and v < low:
        raise BadInput(f"{where}: must be >= {low:g}, got {v:g}")
    return v


def _read_csv(path: Path, columns: Iterable[str], what: str) -> pd.DataFrame:
    if not path.is_file():
        raise BadInput(f"{path}: {what} file is missing (listed under 'trials' in dataset.yaml)")
    try:
        df = pd.read_csv(path, skipinitialspace=True)
    except pd.errors.EmptyDataError:
        raise BadInput(f"{path}: file is empty; expected a header line {','.join(columns)} and rows") from None
    except Exception as exc:  # pandas' parser errors name the line already
        raise BadInput(f"{path}: not a readable CSV file ({exc})") from None
    df.columns = [str(c).strip() for c in df.columns]
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise BadInput(f"{path}: missing column(s) {missing}; the header must contain {list(columns)} (found {list(df.columns)})")
    return df


def _numeric_column(df: pd.DataFrame, col: str, path: Path, allow_nan: bool) -> np.ndarray:
    raw = df[col]
    num = pd.to_numeric(raw, errors="coerce")
    # Text that is not a number is a broken file; an empty cell is a tracking gap.
    bad = num.isna() & raw.notna() & (raw.astype(str).str.strip() != "") & (raw.astype(str).str.strip().str.lower() != "nan")
    if bad.any():
        i = int(np.flatnonzero(bad.to_numpy())[0])
        raise BadInput(f"{path}, line {i + 2}, column '{col}': {raw.iloc[i]!r} is not a number (leave the cell empty for a gap)")
    arr = num.to_numpy(dtype=float)
    if not allow_nan and np.isnan(arr).any():
        i = int(np.flatnonzero(np.isnan(arr))[0])
        raise BadInput(f"{path}, line {i + 2}, column '{col}': empty; every row needs a value here")
    if np.isinf(arr).any():
        i = int(np.flatnonzero(np.isinf(arr))[0])
        raise BadInput(f"{path}, line {i + 2}, column '{col}': infinite value; use a finite number or an empty cell")
    return arr


def read_trial(folder: Path, name: str) -> MeasuredTrial:
    """One trial: ``<name>.csv`` (t, theta1, theta2) and ``<name>.events.csv`` (t, plate)."""
    path = folder / f"{name}.csv"
    df = _read_csv(path, ("t",) + ANGLE_COLUMNS, "trial angle")
    if len(df) < 2:
        raise BadInput(f"{path}: needs at least 2 rows of t,theta1,theta2, found {len(df)}")
    t = _numeric_column(df, "t", path, allow_nan=False)
    angles = np.stack([_numeric_column(df, c, path, allow_nan=True) for c in ANGLE_COLUMNS], axis=1)
    steps = np.diff(t)
    if np.any(steps <= 0):
        i = int(np.flatnonzero(steps <= 0)[0])
        raise BadInput(f"{path}, line {i + 3}: t = {t[i + 1]:g} does not increase (previous row t = {t[i]:g}); rows must be in time order")
    # Frames from before plate 4 left (t < 0) are outside the model's trial; keep t >= 0 only.
    keep = t >= -1e-9
    if not keep.any():
        raise BadInput(f"{path}: every t is < 0; angle times count from 0, when plate 4 leaves the star")
    t, angles = np.maximum(t[keep], 0.0), angles[keep]
    if np.all(np.isnan(angles)):
        raise BadInput(f"{path}: every theta1/theta2 cell is empty; nothing was tracked")

    epath = folder / f"{name}.events.csv"
    if not epath.is_file():
        raise BadInput(f"{epath}: trial events file is missing (listed under 'trials' in dataset.yaml)")
    shots = read_events(epath, strict=True)
    return MeasuredTrial(name=name, t=t, angles=angles, shots=shots)


def read_dataset(folder: str | Path, known_parameters: Iterable[str] | None = None) -> MeasuredDataset:
    """Read a dataset folder. ``known_parameters`` (the target model's names) enables the check for unknown ones."""
    folder = Path(folder)
    if not folder.is_dir():
        raise BadInput(f"{folder}: not a directory; a dataset is a folder holding dataset.yaml and the trial CSV files")
    ypath = folder / "dataset.yaml"
    if not ypath.is_file():
        raise BadInput(f"{ypath}: missing; a dataset folder needs dataset.yaml with fps, shot_to_departure_s, parameters and trials")
    try:
        meta = yaml.safe_load(ypath.read_text())
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        line = f", line {mark.line + 1}" if mark is not None else ""
        raise BadInput(f"{ypath}{line}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(meta, dict):
        raise BadInput(f"{ypath}: must be a mapping with keys fps, shot_to_departure_s, parameters, trials")
    valid_keys = ("fps", "shot_to_departure_s", "parameters", "trials")
    for key in meta:
        if key not in valid_keys:
            raise BadInput(f"{ypath}: unknown field {key!r}; valid fields: {list(valid_keys)}")
    for key in ("fps", "trials"):
        if key not in meta:
            raise BadInput(f"{ypath}: field {key!r} is missing; required: fps, trials (shot_to_departure_s and parameters are optional)")
    fps = _number(meta["fps"], f"{ypath}, field 'fps'", strictly_positive=True)
    delay = _number(meta.get("shot_to_departure_s", 0.1), f"{ypath}, field 'shot_to_departure_s'", low=0.0)
    params_raw = meta.get("parameters") or {}
    if not isinstance(params_raw, dict):
        raise BadInput(f"{ypath}, field 'parameters': must be a mapping NAME: VALUE")
    params: dict[str, float] = {}
    known = list(known_parameters) if known_parameters is not None else None
    for k, v in params_raw.items():
        if known is not None and k not in known:
            from motorlab.registry import did_you_mean

            raise BadInput(f"{ypath}, field 'parameters': unknown parameter {k!r}{did_you_mean(k, known)}; valid: {known}")
        params[str(k)] = _number(v, f"{ypath}, field 'parameters.{k}'")
    trials = meta["trials"]
    if not isinstance(trials, list) or not trials or not all(isinstance(n, (str, int)) for n in trials):
        raise BadInput(f"{ypath}, field 'trials': must be a non-empty list of trial names (file stems such as trial01)")
    names = [str(n) for n in trials]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise BadInput(f"{ypath}, field 'trials': {dup} listed more than once")
    ds = MeasuredDataset(path=folder, fps=fps, shot_to_departure_s=delay, parameters=params)
    ds.trials = [read_trial(folder, n) for n in names]
    return ds
