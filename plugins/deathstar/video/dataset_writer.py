"""Writing tracked trials as a measured dataset (docs/spec/measured-data.md).

Files: ``<trial>.csv`` (t, theta1, theta2; empty cells for rejected frames),
``<trial>.events.csv`` (t, plate; plate 4 first at t = -shot_to_departure_s),
``dataset.yaml`` (fps, shot_to_departure_s, parameters, trials; no other
keys, readers reject unknown ones), and a sidecar ``<trial>.tracking.json``
with what the tracker did (geometry, shot times, per-reason rejection
counts), which no reader of the format needs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Sequence

import numpy as np
import yaml

from motorlab.errors import BadInput

PLATE_UNKNOWN_NOTE = "plate unknown: fill in the plate (1..5) this shot knocked off"


def write_angles(path: Path, t: np.ndarray, theta1: np.ndarray, theta2: np.ndarray) -> None:
    def cell(x: float) -> str:
        return "" if not math.isfinite(x) else f"{x:.6f}"

    with open(path, "w") as fh:
        fh.write("t,theta1,theta2\n")
        for ti, a, b in zip(t, theta1, theta2):
            fh.write(f"{ti:.6f},{cell(float(a))},{cell(float(b))}\n")


def write_events(path: Path, shot_t: Sequence[float], plates: Sequence[int] | None) -> bool:
    """Shots heard (seconds, data clock). Without plates, the rows after plate 4 are left for the user.

    Returns True when the plate column is complete. An incomplete file gets a
    ``note`` column on the rows to fill, so the file itself says what is missing.
    """
    with open(path, "w") as fh:
        if plates is not None:
            fh.write("t,plate\n")
            for t, p in zip(shot_t, plates):
                fh.write(f"{t:.4f},{int(p)}\n")
            return True
        fh.write("t,plate,note\n")
        for k, t in enumerate(shot_t):
            if k == 0:
                fh.write(f"{t:.4f},4,\n")  # the first shot always knocks off plate 4 (the activator)
            else:
                fh.write(f"{t:.4f},,{PLATE_UNKNOWN_NOTE}\n")
    return len(shot_t) <= 1


def read_meta(folder: Path) -> dict:
    ypath = folder / "dataset.yaml"
    try:
        meta = yaml.safe_load(ypath.read_text())
    except yaml.YAMLError as exc:
        raise BadInput(f"{ypath}: not valid YAML ({exc}); fix it or start a new dataset elsewhere with --start-dataset") from None
    if not isinstance(meta, dict) or "fps" not in meta or "trials" not in meta:
        raise BadInput(f"{ypath}: not a dataset description (needs fps and trials, see spec/measured-data.md)")
    return meta


def start_dataset(folder: Path, fps: float, shot_to_departure_s: float, parameters: dict, trial: str) -> Path:
    ypath = folder / "dataset.yaml"
    if ypath.exists():
        raise BadInput(f"{ypath} already exists; leave out --start-dataset to add the trial to it, or choose another folder")
    meta = {"fps": round(float(fps), 6), "shot_to_departure_s": float(shot_to_departure_s), "parameters": dict(parameters), "trials": [trial]}
    ypath.write_text(yaml.safe_dump(meta, sort_keys=False))
    return ypath


def append_trial(folder: Path, fps: float, trial: str) -> Path:
    """Add ``trial`` to an existing dataset.yaml (once); its fps must match the file's."""
    ypath = folder / "dataset.yaml"
    meta = read_meta(folder)
    if abs(float(meta["fps"]) - fps) > 1e-3 * fps:
        raise BadInput(
            f"{ypath}: field 'fps' is {meta['fps']} but this video runs at {fps:.6g} fps; a dataset holds one frame rate, "
            "so track it into another folder (with --start-dataset)"
        )
    trials = [str(n) for n in (meta.get("trials") or [])]
    if trial not in trials:
        trials.append(trial)
    meta["trials"] = trials
    ypath.write_text(yaml.safe_dump(meta, sort_keys=False))
    return ypath


def write_sidecar(path: Path, content: dict) -> None:
    path.write_text(json.dumps(content, indent=2, default=float) + "\n")
