"""The paper's figures from session logs (matplotlib, headless Agg backend).

Every function returns the Figure; the plotted arrays stay on the axes
(``ax.lines``, ``ax.collections``) with labels saying what they are, so a
test can check a figure was drawn from the right data.

- :func:`plot_angles`: theta1 and theta2 against trial time with the shots
  as circles on the curves (paper Figs. 5-7);
- :func:`plot_plate_trajectories`: a trial's plate paths with the hit
  locations (paper Fig. 10);
- :func:`plot_hit_offsets`: hits in plate-centred coordinates;
- :func:`plot_split_distributions`: split times by condition.

Figures are built as bare ``matplotlib.figure.Figure`` objects, never through
pyplot: no global figure registry to leak memory in a long report, no GUI
backend needed on a headless machine (PNG goes through Agg), and a notebook
still shows them inline.
"""

from __future__ import annotations

import io
import re
import textwrap
from pathlib import Path

import matplotlib
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from motorlab.errors import BadInput

from .loader import SHAPES, STATE, SessionData
from .summary import hit_offsets, shot_table

PLATE_COLOURS = matplotlib.colormaps["tab10"].colors


def pick_trial(data: SessionData, session: str | None = None, trial_index: int | None = None) -> tuple[str, int]:
    """The (session, trial_index) to draw: as given, else the first non-practice trial with target motion."""
    state = data[STATE]
    if state.empty:
        raise BadInput("the log holds no /target/state messages, so there is no trial motion to plot")
    sessions = list(dict.fromkeys(state["session"]))
    if session is None:
        session = sessions[0]
    elif session not in sessions:
        raise BadInput(f"session {session!r} has no target motion; valid sessions: {', '.join(map(str, sessions))}")
    indices = list(dict.fromkeys(state.loc[state["session"] == session, "trial_index"]))
    if trial_index is not None:
        if trial_index not in indices:
            raise BadInput(f"trial {trial_index} of session {session!r} has no target motion; valid trials: {indices}")
        return session, int(trial_index)
    trials = data.trials
    if "practice" in trials.columns:
        practice = set(trials.loc[(trials["session"] == session) & (trials["practice"] == True), "trial_index"])  # noqa: E712
        main = [i for i in indices if i not in practice]
        if main:
            return session, int(main[0])
    return session, int(indices[0])


def _trial_rows(frame: pd.DataFrame, session: str, trial_index: int) -> pd.DataFrame:
    """A trial's rows; a trial retried in a later part of a resumed session shows its last run."""
    rows = frame[(frame["session"] == session) & (frame["trial_index"] == trial_index)]
    if "part" in rows.columns and len(rows):
        rows = rows[rows["part"] == rows["part"].max()]
    return rows.sort_values("t_trial", kind="stable") if "t_trial" in rows.columns else rows


def _title(data: SessionData, session: str, trial_index: int) -> str:
    trials = data.trials
    row = trials[(trials["session"] == session) & (trials["trial_index"] == trial_index)]
    bits = [f"{session}", f"trial {trial_index}"]
    if not row.empty and "condition" in row.columns and pd.notna(row["condition"].iloc[0]):
        bits.append(str(row["condition"].iloc[0]))
    return ", ".join(bits)


def angle_columns(state: pd.DataFrame) -> list[str]:
    """The target's angle state variables: ``theta``, ``theta1``, ``theta2``, ... (Death Star: star, hinge)."""
    return sorted(c for c in state.columns if re.fullmatch(r"theta\d*", c))


def deathstar_model(data: SessionData, session: str, trial_index: int, t: np.ndarray,
                    departures: np.ndarray | None = None) -> np.ndarray | None:
    """The Death Star EOM (deathstar.dynamics, the one the target runs) for this trial's logged
    parameters and plate hits, each plate leaving ``shot_to_departure_s`` after its hit (or at the
    given ``departures``, 5 trial times, inf = never), sampled at trial times ``t`` -> (M, 4).
    None when the trial's target is not the Death Star.

    The target as run departs a plate only when the hit has *arrived* (camera latency), so the
    difference from this curve is the motion the latency changed.
    """
    trials = data.trials
    prepare = trials[(trials["session"] == session) & (trials["trial_index"] == trial_index) & (trials["event"] == "prepare")]
    if prepare.empty or prepare.get("params_target", pd.Series(["?"])).iloc[-1] != "deathstar":
        return None
    from deathstar import dynamics  # analysis -> plugins: allowed; only needed for this overlay

    row = prepare.iloc[-1]
    given = {name: float(row[f"params_target_params_{name}"]) for name in dynamics.StarParams.names()
             if pd.notna(row.get(f"params_target_params_{name}", np.nan))}
    params = dynamics.StarParams.from_mapping(given)
    x0 = dynamics.start_state(float(row.get("params_target_params_initial_star_deg", 0.0) or 0.0),
                              float(row.get("params_target_params_initial_hinge_deg", 0.0) or 0.0))
    shots = _trial_rows(shot_table(data), session, trial_index)
    hits = [(float(s.t_trial), int(s.plate)) for s in shots.itertuples() if s.hit and np.isfinite(s.plate)]
    if departures is None:
        # a plate shot while the star was held (t < 0) leaves it before its release: at 0 at the latest
        departures = np.maximum(dynamics.departure_times(hits, float(params.shot_to_departure_s), first_at_zero=False), 0.0)
    departures = np.asarray(departures, float)
    schedule = dynamics.PlateSchedule(departures[None, :], np.array([float(params.departure_time)]))
    return dynamics.simulate(np.asarray(t, float), schedule, params, x0=x0)[0]


def plot_angles(data: SessionData, session: str | None = None, trial_index: int | None = None,
                model: bool = False) -> Figure:
    """The target's angles (Death Star: star theta1, hinge theta2) against trial time, shots as
    circles (Figs. 5-7).

    Lines are labelled with the state variable (``theta1``); the shot markers (``theta1 shots``)
    sit on the logged curves at the shots' trial times (linear interpolation between steps).
    With ``model``, dashed ``theta1 model`` / ``theta2 model`` lines add the Death Star EOM for
    the same parameters with each plate leaving at its hit + shot_to_departure_s
    (:func:`deathstar_model`), as the paper sets model against measured motion.
    """
    session, trial_index = pick_trial(data, session, trial_index)
    state = _trial_rows(data[STATE], session, trial_index)
    names = angle_columns(state)
    if not names:
        raise BadInput(f"the target state has no angle variables (theta, theta1, ...) to plot; "
                       f"it has: {', '.join(c for c in state.columns if c not in ('session', 'participant', 'part'))}")
    shots = shot_table(data)
    shots = _trial_rows(shots, session, trial_index)
    fig = Figure(figsize=(8, 4.8), layout="constrained")
    ax = fig.subplots()
    t = state["t_trial"].to_numpy(float)
    ts = shots["t_trial"].to_numpy(float)
    early = float(ts.min()) if len(ts) and ts.min() < 0 else None
    if early is not None:  # shots in the activator delay met the star held in its pose at 0
        ax.axvspan(early, 0.0, color="0.92", label="activator delay: star held")
    for name, colour in zip(names, PLATE_COLOURS):
        y = state[name].to_numpy(float)
        ax.plot(t, y, color=colour, label=name)
        if early is not None and len(y):
            ax.plot([early, t[0]], [y[0], y[0]], color=colour, lw=1)
        ax.plot(ts, np.interp(ts, t, y), "o", mfc="none", color=colour, ms=8, label=f"{name} shots")
    if model and len(t) and set(names) >= {"theta1", "theta2"}:
        x = deathstar_model(data, session, trial_index, t)
        if x is not None:
            for name, column, colour in (("theta1", 0, PLATE_COLOURS[0]), ("theta2", 2, PLATE_COLOURS[1])):
                ax.plot(t, x[:, column], "--", color=colour, lw=1, label=f"{name} model, no sensor latency")
            ax.set_title(textwrap.fill(_latency_note(data, session, trial_index), 110), fontsize="small", color="0.25")
    ax.set_xlabel("trial time (s; 0 = motion start)")
    ax.set_ylabel("angle (rad)")
    fig.suptitle(f"Target angles with shots: {_title(data, session, trial_index)}")
    ax.legend(loc="best", fontsize="small")
    return fig


def _latency_note(data: SessionData, session: str, trial_index: int) -> str:
    """Why the dashed model leads the run: its plates leave shot_to_departure_s after each shot,
    the run's only once the sensor had reported the hit (``late_by_s`` on /hits)."""
    hits = data.hits
    rows = hits[(hits["session"] == session) & (hits["trial_index"] == trial_index)] if len(hits) else hits
    late = pd.to_numeric(rows["late_by_s"], errors="coerce").dropna() if "late_by_s" in rows else pd.Series(dtype=float)
    lat = pd.to_numeric(rows["latency_s"], errors="coerce").dropna() if "latency_s" in rows else pd.Series(dtype=float)
    note = ("Why the dashed model leads the run: the model drops each plate shot_to_departure_s after its shot; "
            "the run could drop it only once the sensor had reported the hit")
    if len(lat):
        note += f" (sensor latency: median {1e3 * lat.median():.0f} ms"
        note += f"; departures late by {1e3 * late.mean():.0f} ms on average)" if len(late) else ")"
    return note + "."


def plot_plate_trajectories(data: SessionData, session: str | None = None, trial_index: int | None = None) -> Figure:
    """A trial's plate paths in projector px with where each shot landed (Fig. 10).

    Left: each plate's centre path (line ``plateN``) while it was up, and the
    shots (``hits on plateN`` filled dots, ``misses`` crosses). Right: each
    plate's height (projector y) against trial time with the shot times.
    """
    session, trial_index = pick_trial(data, session, trial_index)
    shapes = _trial_rows(data[SHAPES], session, trial_index)
    shots = shot_table(data)
    shots = _trial_rows(shots, session, trial_index)
    fig = Figure(figsize=(11, 5), layout="constrained")
    (ax_xy, ax_t) = fig.subplots(1, 2)
    plate_ids = sorted((i for i in shapes["id"].unique() if i != "activator"), key=_plate_key)
    for n, pid in enumerate(plate_ids):
        track = shapes[(shapes["id"] == pid) & (shapes["active"].astype(bool))]
        colour = PLATE_COLOURS[n % len(PLATE_COLOURS)]
        ax_xy.plot(track["x"], track["y"], "-", color=colour, lw=1, label=pid)
        ax_t.plot(track["t_trial"], track["y"], "-", color=colour, lw=1, label=pid)
        mine = shots[shots["target_id"] == pid]
        if len(mine):
            ax_xy.scatter(mine["x"], mine["y"], s=50, color=colour, edgecolor="k", zorder=3, label=f"hits on {pid}")
    misses = shots[~shots["hit"].astype(bool)]
    if len(misses):
        ax_xy.scatter(misses["x"], misses["y"], marker="x", s=50, color="k", zorder=3, label="misses")
    for t in shots["t_trial"]:
        ax_t.axvline(t, color="0.6", lw=0.8, ls="--")
    ax_xy.set_aspect("equal", adjustable="datalim")
    ax_xy.invert_yaxis()  # projector y points down
    ax_xy.set_xlabel("x (projector px)")
    ax_xy.set_ylabel("y (projector px)")
    ax_xy.set_title(f"Plate paths and hits: {_title(data, session, trial_index)}")
    ax_xy.legend(loc="best", fontsize="x-small", ncols=2)
    ax_t.invert_yaxis()
    ax_t.set_xlabel("trial time (s)")
    ax_t.set_ylabel("plate y (projector px)")
    ax_t.set_title("Plate heights; dashed: shots")
    return fig


def _plate_key(pid: str):
    digits = "".join(ch for ch in str(pid) if ch.isdigit())
    return (int(digits) if digits else 0, str(pid))


def plot_hit_offsets(data: SessionData, offsets: pd.DataFrame | None = None) -> Figure:
    """Every shot relative to its plate's centre at the shot's time, in plate radii.

    One scatter per condition (label = condition), offsets ``dx/radius, dy/radius``
    (projector axes, y down), and the plate edge as the unit circle.
    """
    offsets = hit_offsets(data) if offsets is None else offsets
    fig = Figure(figsize=(5.5, 5.5), layout="constrained")
    ax = fig.subplots()
    ax.add_patch(Circle((0, 0), 1.0, fill=False, color="k", lw=1.2, label="plate edge"))
    if len(offsets):
        labels, names, n_practice = practice_apart(offsets, "condition")
        for n, name in enumerate(names):
            g = offsets[labels == name]
            colour = PLATE_COLOURS[n % len(PLATE_COLOURS)]
            practice = n < n_practice  # hollow: practice, apart from the experimental conditions
            ax.scatter(g["dx_px"] / g["radius"], g["dy_px"] / g["radius"], s=25, alpha=0.8,
                       facecolors="none" if practice else colour, edgecolors=colour, label=name)
    lim = max(1.5, float(np.nanmax(offsets["r_over_radius"])) * 1.1) if len(offsets) else 1.5
    ax.set_xlim(-lim, lim)
    ax.set_ylim(lim, -lim)  # projector y down
    ax.set_aspect("equal")
    ax.axhline(0, color="0.8", lw=0.6)
    ax.axvline(0, color="0.8", lw=0.6)
    ax.set_xlabel("dx / plate radius")
    ax.set_ylabel("dy / plate radius (down)")
    ax.set_title("Shots relative to plate centres")
    ax.legend(loc="upper right", fontsize="small")
    return fig


def plot_split_distributions(shots: pd.DataFrame, by: str = "condition") -> Figure:
    """Split times by condition, in two panels: the first shot (time from the activator hit,
    which includes the activator delay) and the splits between later shots.

    In each panel group ``k`` (sorted by name, the same groups in both) sits at x = k + 1, with a
    box and every value as a jittered dot: the collection labelled with the group's name.
    """
    if by not in shots.columns:
        raise BadInput(f"cannot group splits by {by!r}: the shot table has no such column; valid: {', '.join(shots.columns)}")
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax_first, ax_between = fig.subplots(1, 2)
    usable = shots.dropna(subset=["split_s"]) if len(shots) else shots
    if not len(usable):
        ax_first.text(0.5, 0.5, "no shots", ha="center", va="center", transform=ax_first.transAxes)
        return fig
    group, names, n_practice = practice_apart(usable, by)
    rng = np.random.default_rng(0)  # fixed jitter: the same log gives the same figure
    for ax, rows, title in ((ax_first, usable["shot"] == 1, "First shot (from the activator hit)"),
                            (ax_between, usable["shot"] > 1, "Splits between shots")):
        values = [usable.loc[rows & (group == name), "split_s"].to_numpy(float) for name in names]
        ax.boxplot(values, positions=range(1, len(names) + 1), widths=0.5, showfliers=False)
        for k, (name, v) in enumerate(zip(names, values), start=1):
            ax.scatter(k + rng.uniform(-0.15, 0.15, len(v)), v, s=14, alpha=0.7, label=name)
        if 0 < n_practice < len(names):
            ax.axvline(n_practice + 0.5, color="0.5", ls=":", lw=1)  # practice | experiment
        ax.set_xticks(range(1, len(names) + 1), [n.replace("practice: ", "practice:\n") for n in names])
        ax.set_xlabel(by + (" (practice apart, left of the dotted line)" if 0 < n_practice < len(names) else ""))
        ax.set_ylabel("time (s)")
        ax.set_title(title)
    return fig


def plot_star_at_first_shot(per_trial: pd.DataFrame) -> Figure:
    """What the shooter faced at the first shot, per condition (practice apart, on the left):
    the hinge's deflection from hanging and its rate (``star_state.star_at_shots`` rows).

    Filled circles (label starting ``held``): the first shot came in the activator delay, at the
    star held still; crosses (``swinging``): after its release. Groups sorted by activator delay."""
    fig = Figure(figsize=(10, 4.5), layout="constrained")
    ax_angle, ax_rate = fig.subplots(1, 2)
    if per_trial.empty:
        ax_angle.text(0.5, 0.5, "no shots", ha="center", va="center", transform=ax_angle.transAxes)
        return fig
    label, names, n_practice = practice_apart(per_trial, "condition")
    delay = per_trial.groupby(label)["activator_delay_s"].mean()
    names = names[:n_practice] + sorted(names[n_practice:], key=lambda n: (delay.get(n, np.nan), n))
    rng = np.random.default_rng(0)
    held = per_trial["first_shot_held"].fillna(False).astype(bool)
    for ax, column, ylabel in ((ax_angle, "first_shot_hinge_deg", "hinge deflection at the first shot (deg)"),
                               (ax_rate, "first_shot_hinge_rate_dps", "hinge rate at the first shot (deg/s)")):
        x = label.map({n: k for k, n in enumerate(names, start=1)}).to_numpy(float) + rng.uniform(-0.12, 0.12, len(label))
        y = per_trial[column].to_numpy(float)
        ax.scatter(x[held.to_numpy()], y[held.to_numpy()], s=36, color="tab:blue", label="held still (shot in the activator delay)")
        ax.scatter(x[~held.to_numpy()], y[~held.to_numpy()], s=36, marker="x", color="tab:red", label="swinging (shot after the release)")
        if 0 < n_practice < len(names):
            ax.axvline(n_practice + 0.5, color="0.5", ls=":", lw=1)
        ax.axhline(0, color="0.85", lw=0.8)
        ax.set_xticks(range(1, len(names) + 1), [f"{n.replace('practice: ', 'practice:' + chr(10))}\n{delay.get(n, np.nan):.1f} s delay" for n in names])
        ax.set_ylabel(ylabel)
        ax.set_xlim(0.5, len(names) + 0.5)
    ax_angle.set_title("Where the star was (0 = hanging)")
    ax_rate.set_title("How fast the hinge swung")
    ax_angle.legend(loc="best", fontsize="small")
    fig.suptitle("What the shooter faced at the first shot, by condition (practice left of the dotted line)")
    return fig


def practice_apart(rows: pd.DataFrame, by: str = "condition") -> tuple[pd.Series, list[str], int]:
    """Group labels with practice trials apart: ``practice: <condition>`` for rows of practice
    trials, the condition otherwise. Returns (label per row, names with the practice ones first,
    number of practice names)."""
    label = rows[by].fillna("(none)").astype(str)
    if "practice" in rows.columns:
        practice = rows["practice"].fillna(False).astype(bool)
        label = label.where(~practice, "practice: " + label)
    names = sorted(set(label))
    first = [n for n in names if n.startswith("practice: ")]
    return label, first + [n for n in names if n not in first], len(first)


def save(fig: Figure, path) -> None:
    fig.savefig(path, dpi=110)


FIGURES_ENV = "MOTORLAB_FIGURES"
DEFAULT_FIGURES_DIR = "figures"  # under the current folder; gitignored


def figures_dir(name: str) -> Path:
    """Where a notebook saves its figures: ``$MOTORLAB_FIGURES`` if set, else
    ``figures/<name>/`` in the current folder (created)."""
    import os

    folder = Path(os.environ.get(FIGURES_ENV) or Path(DEFAULT_FIGURES_DIR) / name)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise BadInput(f"{folder}: cannot create the figures folder ({exc.strerror}); set {FIGURES_ENV} to a writable folder") from None
    return folder


def save_into(folder: Path, name: str, fig: Figure | None) -> Path | None:
    """Save ``fig`` as ``folder/<name>.png`` (nothing for None); returns the path written."""
    if fig is None:
        return None
    path = Path(folder) / f"{name}.png"
    save(fig, path)
    return path


def show(fig: Figure | None) -> None:
    """Show a figure inline when running in a notebook; in a plain script, do nothing.

    Bare Figures (no pyplot) get no inline display hook from IPython, so the
    PNG is handed to IPython's display directly.
    """
    if fig is None:
        return
    try:
        from IPython import get_ipython
        from IPython.display import Image, display
    except ImportError:
        return
    if get_ipython() is None:
        return
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=100)
    display(Image(data=buffer.getvalue()))
