"""Video file -> measured-data trial: shots from the audio, angles from the frames, files on disk.

The clock of the written data (docs/spec/measured-data.md) starts when
plate 4 leaves the star. Video does not show that instant sharply, so it is
derived from the first shot heard (which always knocks off plate 4):
t = 0 at (first shot heard) + shot_to_departure_s. Rows before t = 0 (the
star at rest) are not written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence


from deathstar.dynamics import N_PLATES, TABLE1

from motorlab.errors import BadInput

from . import dataset_writer as dw
from .audio import ShotReport, ShotSettings, Shot, detect_shots
from .media import read_audio
from .tracker import TrackResult, TrackSettings, track


@dataclass
class TrialOutput:
    angles_csv: Path
    events_csv: Path
    sidecar: Path
    dataset_yaml: Path | None
    result: TrackResult
    shots: ShotReport
    plates_complete: bool


def validate_order(order: Sequence[int], n_shots: int, shot_times: Sequence[float]) -> list[int]:
    order = [int(p) for p in order]
    if sorted(order) != sorted(set(order)) or not all(1 <= p <= N_PLATES for p in order):
        raise BadInput(f"--order {','.join(map(str, order))}: each plate 1..{N_PLATES} at most once, e.g. 4,1,5,2,3")
    if order[0] != 4:
        raise BadInput(f"--order {','.join(map(str, order))}: the first plate must be 4 (the activator plate starts the motion)")
    if len(order) != n_shots:
        heard = ", ".join(f"{t:.3f}" for t in shot_times)
        raise BadInput(
            f"--order lists {len(order)} plates but the audio has {n_shots} shots (heard at {heard} s from the first frame); "
            "give one plate per shot, or leave out --order and fill the plates in the events file by hand "
            "(a miss knocks off no plate), or tune the detector with --shot-threshold / --refractory"
        )
    return order


def _trial_csv(out_csv: Path) -> Path:
    out_csv = Path(out_csv)
    if out_csv.suffix != ".csv" or out_csv.name.endswith(".events.csv"):
        raise BadInput(f"-o {out_csv}: must name the trial's angle file, e.g. DIR/trial01.csv")
    if not out_csv.parent.is_dir():
        raise BadInput(f"-o {out_csv}: folder {out_csv.parent} does not exist")
    return out_csv


def _dataset_terms(folder: Path, start_dataset: bool, shot_to_departure_s: float | None,
                   parameters: dict | None) -> tuple[dict, float]:
    """(nominal parameters, shot-to-departure delay): the dataset fixes both when we append to it."""
    params = dict(parameters or {k: v for k, v in TABLE1.items() if k != "shot_to_departure_s"})
    if not start_dataset:
        if not (folder / "dataset.yaml").is_file():
            raise BadInput(f"{folder / 'dataset.yaml'}: missing; pass --start-dataset to create the dataset with this trial, or write into a dataset folder")
        meta = dw.read_meta(folder)
        file_delay = float(meta.get("shot_to_departure_s", TABLE1["shot_to_departure_s"]))
        if shot_to_departure_s is not None and abs(shot_to_departure_s - file_delay) > 1e-9:
            raise BadInput(f"--shot-to-departure {shot_to_departure_s} differs from {folder / 'dataset.yaml'} field 'shot_to_departure_s' = {file_delay}; one dataset has one delay")
        shot_to_departure_s = file_delay
        params.update(meta.get("parameters") or {})
    delay = float(TABLE1["shot_to_departure_s"] if shot_to_departure_s is None else shot_to_departure_s)
    if not delay >= 0:
        raise BadInput(f"--shot-to-departure must be >= 0 seconds, got {delay}")
    return params, delay


def _shots(video: Path, shots_video_s: Sequence[float] | None, shot_settings: ShotSettings) -> ShotReport:
    """The shots given (video seconds), or those heard in the audio track."""
    if shots_video_s is not None:
        report = ShotReport([Shot(float(t), float("nan")) for t in sorted(shots_video_s)], [], float("nan"), float("nan"))
    else:
        samples, rate, offset = read_audio(video)
        report = detect_shots(samples, rate, offset, shot_settings)
    if not report.shots:
        raise BadInput(f"{video}: no shot found in the audio track (threshold {report.threshold:.3g} full scale); lower --shot-threshold, or give the shot times with --shots")
    return report


def _sidecar(video: Path, result: TrackResult, report: ShotReport, t0: float, delay: float, order: list[int] | None,
             complete: bool, params: dict, rows_written: int, settings: TrackSettings) -> dict:
    """What the tracking did, beside the trial's files (``<trial>.tracking.json``)."""
    shot_v = [s.t for s in report.shots]
    kept = result.frames.t >= -1e-9
    rejected_written = {k: int(((result.frames.rejected == k) & kept).sum()) for k in result.rejected if k not in ("total", "frames")}
    g = result.geometry
    return {
        "video": str(video),
        "fps": result.fps,
        "time_zero": f"t = 0 is the first shot heard ({shot_v[0]:.4f} s into the video) + shot_to_departure_s ({delay} s)",
        "t0_video_s": t0,
        "shots_video_s": shot_v,
        "echoes_rejected_video_s": [e.t for e in report.echoes_rejected],
        "plates": list(order) if order else None,
        "plates_complete": complete,
        "geometry_px": g.as_dict(),
        "anchors_px": [r.as_dict() for r in result.anchors],
        "scale_px_per_m": g.L2_px / float(params.get("L2", TABLE1["L2"])),
        "rows_written": rows_written,
        "rejected_in_written_rows": {**rejected_written, "total": int(sum(rejected_written.values()))},
        "rejected_whole_video": result.rejected,
        "settings": {k: (v.as_text() if hasattr(v, "as_text") else v) for k, v in vars(settings).items()},
    }


def track_trial(
    video: Path,
    out_csv: Path,
    order: Sequence[int] | None = None,
    start_dataset: bool = False,
    settings: TrackSettings = TrackSettings(),
    shot_settings: ShotSettings = ShotSettings(),
    shot_to_departure_s: float | None = None,
    parameters: dict | None = None,
    shots_video_s: Sequence[float] | None = None,
) -> TrialOutput:
    out_csv = _trial_csv(out_csv)
    folder, trial = out_csv.parent, out_csv.stem
    params, delay = _dataset_terms(folder, start_dataset, shot_to_departure_s, parameters)
    report = _shots(video, shots_video_s, shot_settings)
    shot_v = [s.t for s in report.shots]
    if order is not None:
        order = validate_order(order, len(shot_v), shot_v)

    t0 = shot_v[0] + delay
    L2_over_L1 = float(params.get("L2", TABLE1["L2"])) / float(params.get("L1", TABLE1["L1"]))
    result = track(video, t0, settings, nominal_L2_over_L1=L2_over_L1)
    rows = result.frames[result.frames.t >= -1e-9]
    if len(rows) < 2:
        raise BadInput(f"{video}: the video ends {result.frames.t.iloc[-1]:.3f} s after plate 4 left the star; nothing to write")

    dw.write_angles(out_csv, rows.t.to_numpy(), rows.theta1.to_numpy(), rows.theta2.to_numpy())
    events_csv = folder / f"{trial}.events.csv"
    shot_t = [t - t0 for t in shot_v]  # first = -delay by construction
    complete = dw.write_events(events_csv, shot_t, order)
    if start_dataset:
        ypath = dw.start_dataset(folder, result.fps, delay, params, trial)
    else:
        ypath = dw.append_trial(folder, result.fps, trial)
    sidecar = folder / f"{trial}.tracking.json"
    dw.write_sidecar(sidecar, _sidecar(video, result, report, t0, delay, order, complete, params, int(len(rows)), settings))
    return TrialOutput(out_csv, events_csv, sidecar, ypath, result, report, complete)
