"""``platform report``: summary tables (CSV, optionally Parquet) and figures (PNG) for session logs."""

from __future__ import annotations

from pathlib import Path
from typing import Iterable

from motorlab.cliargs import output_dir
from motorlab.errors import BadInput

from . import figures
from .export import export_parquet, session_tables
from .loader import load_session
from .star_state import by_condition, star_at_shots
from .summary import aggregate, hit_offsets


def write_report(logs: Iterable[str | Path], out_dir: str | Path, parquet: bool = False,
                 all_trials: bool = False) -> list[Path]:
    """Load ``logs``, write trials.csv, shots.csv, aggregates*.csv and figures into ``out_dir``.

    Returns the paths written, in the order written. Figures of one trial
    (angles, plate paths) are drawn for the first non-practice trial of each
    session, or for every trial with ``all_trials``; the hit-offset and split
    figures pool every session.
    """
    if Path(out_dir).exists() and not Path(out_dir).is_dir():  # before the (slow) load
        raise BadInput(f"{out_dir}: exists and is not a directory; give -o a directory to write the report into")
    data = load_session(list(logs))
    out = output_dir(out_dir, "-o")
    tables = session_tables(data, include_topics=parquet)
    written: list[Path] = []

    def csv(name: str, frame) -> None:
        path = out / f"{name}.csv"
        frame.to_csv(path, index=False)
        written.append(path)

    csv("trials", tables["trials"])
    csv("shots", tables["shots"])
    csv("aggregates", tables["aggregates"])
    csv("aggregates_by_condition", aggregate(tables["trials"], by=("condition",)))
    csv("sessions", data.sessions)
    faced = star_at_shots(data, tables["trials"], tables["shots"])
    if not faced.empty:  # a Death Star log: what the shooter faced at the first shot, per condition
        csv("star_at_first_shot", faced)
        csv("star_at_first_shot_by_condition", by_condition(faced))

    def png(name: str, fig) -> None:
        path = out / f"{name}.png"
        figures.save(fig, path)
        written.append(path)

    if not data.state.empty:
        for session in dict.fromkeys(data.state["session"]):
            if all_trials:
                chosen = [(session, int(i)) for i in dict.fromkeys(data.state.loc[data.state["session"] == session, "trial_index"])]
            else:
                chosen = [figures.pick_trial(data, session)]
            for sid, trial in chosen:
                stem = f"{_safe(sid)}_trial{trial}"
                if figures.angle_columns(data.state):
                    png(f"angles_{stem}", figures.plot_angles(data, sid, trial, model=True))
                if not data.shapes.empty:
                    png(f"plates_{stem}", figures.plot_plate_trajectories(data, sid, trial))
    if not data.shapes.empty:
        png("hit_offsets", figures.plot_hit_offsets(data, hit_offsets(data, tables["shots"])))
    png("splits_by_condition", figures.plot_split_distributions(tables["shots"]))
    if not faced.empty:
        png("star_at_first_shot", figures.plot_star_at_first_shot(faced))
    if parquet:
        written += export_parquet(tables, out / "parquet")
    return written


def _safe(name: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_." else "_" for ch in str(name))
