"""Batch studies of the Death Star's sensitivity to shot timing (paper Section 5, Fig. 11).

Both studies run every trial in one call of :func:`deathstar.dynamics.simulate`
(vectorised over trials, same EOM as everywhere else) and write a figure.

Outcome measures, computed after the last plate has left:

* ``peak_theta1``: the largest |theta1| reached (rad).
* ``turns_over_top``: how many times the star's centre of mass (of the plates
  still on it) passes straight above the star's axle. The star "spins over"
  when this is >= 1; it "falls back" (swings down to its new rest) when 0.
  With the remaining plate sums A = sum m_i cos((i-1) alpha), B = sum m_i
  sin((i-1) alpha), the mass centre sits at angle theta1 + atan2(B, A) from
  straight up, so every crossing of a multiple of 2 pi is one pass over the top.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from motorlab import cluster

from . import compiled, dynamics
from .eom import plate_sums

# Paper Fig. 11: engage 4, 3, 2. Plate 4 leaves at t = 0 (heard at -delay).
# The paper does not print its shot times; with plate 3 heard at 0.30 s the
# baseline model falls back for a plate-2 shot up to 0.54 s and spins over
# from 0.55 s (and falls back again from 0.81 s): the knife edge.
FIG11_PLATE3_SHOT_S = 0.30
FIG11_THIRD_SHOT_RANGE = (0.40, 1.00)
# Off every frame grid, 1.5 ms past the knife edge (at 0.5425 s for plate 3 at 0.3037 s):
# the sequence of the README's accuracy table.
FIG11_KNIFE_EDGE_SHOTS = ((-0.1, 4), (0.3037, 3), (0.544, 2))
# Output sample rates of the two studies (fig11 keeps every trial's states for its traces).
FIG11_FPS = 100.0
MAP_FPS = 50.0
# Trials per chunk of work (in-process or on Dask: the same chunks, so the same results).
CHUNK_TRIALS = 4096
_MIN_CHUNK = 4  # smaller batches take the integrator's serial path; keep every chunk on the lockstep path


def _chunk_simulate(t: np.ndarray, params: dynamics.StarParams, method: str, dt: float | None, deps: np.ndarray,
                    numba_threads: int | None = None) -> np.ndarray:
    compiled.use_threads(numba_threads)  # on a Dask worker: its share of the machine's cores
    sched = dynamics.PlateSchedule(deps, np.full(deps.shape[0], float(params.departure_time)))
    return dynamics.simulate(t, sched, params, method=method, dt=dt, on_diverge="nan")


def simulate_chunks(t: np.ndarray, deps: np.ndarray, params: dynamics.StarParams, method: str = dynamics.DEFAULT_INTEGRATOR,
                    dt: float | None = None, client: Any = None, chunk: int = CHUNK_TRIALS) -> np.ndarray:
    """:func:`dynamics.simulate` of the trials with departures ``deps`` (N, 5), in chunks of ``chunk``
    trials, here or on a Dask ``client``; the chunks are the same either way."""
    n = deps.shape[0]
    edges = list(range(0, n, max(int(chunk), _MIN_CHUNK))) + [n]
    if len(edges) > 2 and edges[-1] - edges[-2] < _MIN_CHUNK:
        del edges[-2]  # fold a tiny last chunk into the one before
    parts = [deps[a:b] for a, b in zip(edges[:-1], edges[1:])]
    threads = cluster.threads_per_worker(client) if client is not None else None
    return np.concatenate(cluster.map_ordered(client, _chunk_simulate, parts, t, params, method, dt, numba_threads=threads),
                          axis=0)


def com_angle_offset(departures: np.ndarray, t, m_plate: float = 1.0) -> np.ndarray:
    """atan2(B, A) of the plates still on at time t (scalar or (N,)), per trial (N,); NaN when balanced."""
    on = (np.asarray(departures) > np.asarray(t, dtype=float)[..., None]).astype(float) * m_plate
    _, A, B = plate_sums(on)
    off = np.arctan2(B, A)
    return np.where(np.hypot(A, B) > 1e-9 * max(m_plate, 1e-300), off, np.nan)


def outcomes(x: np.ndarray, t_out: np.ndarray, departures: np.ndarray) -> dict[str, np.ndarray]:
    """peak |theta1| and passes over the top after each trial's last departure.

    x (N, M, 4) states at t_out (M,); departures (N, 5).
    """
    dep = np.where(np.isfinite(departures), departures, -np.inf)
    t_last = dep.max(axis=1)
    psi = com_angle_offset(departures, t_last + 1e-9)
    after = t_out[None, :] >= t_last[:, None]
    com = x[..., 0] + psi[:, None]
    k = np.floor(com / (2 * np.pi))
    steps = np.abs(np.diff(k, axis=1)) * (after[:, 1:] & after[:, :-1])
    turns = np.nansum(steps, axis=1)
    peak = np.max(np.where(after, np.abs(x[..., 0]), 0.0), axis=1)
    return {"peak_theta1": peak, "turns_over_top": turns.astype(int)}


@dataclass
class Fig11Result:
    third_shot_s: np.ndarray  # (N,) heard time of the plate-2 shot
    t: np.ndarray  # (M,)
    states: np.ndarray  # (N, M, 4)
    peak_theta1: np.ndarray
    turns_over_top: np.ndarray

    @property
    def bifurcation_s(self) -> float | None:
        """First third-shot time at which the outcome switches (midpoint), or None."""
        over = self.turns_over_top > 0
        idx = np.flatnonzero(over[1:] != over[:-1])
        return None if idx.size == 0 else float(0.5 * (self.third_shot_s[idx[0]] + self.third_shot_s[idx[0] + 1]))


def fig11(
    third_shots: np.ndarray | None = None,
    plate3_shot_s: float = FIG11_PLATE3_SHOT_S,
    t_end: float = 8.0,
    fps: float = FIG11_FPS,
    params: dynamics.StarParams | None = None,
    method: str = dynamics.DEFAULT_INTEGRATOR,
    dt: float | None = None,
    client: Any = None,
    chunk: int = CHUNK_TRIALS,
) -> Fig11Result:
    """Engage plates 4, 3, 2 with the third shot stepped (paper: by 0.01 s)."""
    params = params or dynamics.StarParams()
    if third_shots is None:
        third_shots = np.round(np.arange(FIG11_THIRD_SHOT_RANGE[0], FIG11_THIRD_SHOT_RANGE[1] + 1e-9, 0.01), 10)
    third_shots = np.asarray(third_shots, dtype=float)
    delay = float(params.shot_to_departure_s)
    deps = np.stack([dynamics.departure_times([(-delay, 4), (plate3_shot_s, 3), (t3, 2)], delay) for t3 in third_shots])
    t = np.arange(int(round(t_end * fps)) + 1) / fps
    x = simulate_chunks(t, deps, params, method, dt, client, chunk)
    o = outcomes(x, t, deps)
    return Fig11Result(third_shots, t, x, o["peak_theta1"], o["turns_over_top"])


def shot_time_map(
    second: np.ndarray,
    third: np.ndarray,
    order: tuple[int, int, int] = (4, 3, 2),
    t_end: float = 8.0,
    fps: float = MAP_FPS,
    params: dynamics.StarParams | None = None,
    client: Any = None,
    chunk: int = CHUNK_TRIALS,
) -> dict[str, np.ndarray]:
    """Outcomes over a grid of (second shot, third shot) heard times; arrays (len(third), len(second))."""
    params = params or dynamics.StarParams()
    delay = float(params.shot_to_departure_s)
    S, T3 = np.meshgrid(np.asarray(second, float), np.asarray(third, float))
    valid = (T3 > S).ravel()  # the third shot after the second; only those are simulated
    pairs = np.stack([S.ravel()[valid], T3.ravel()[valid]], axis=1)
    deps = np.stack([dynamics.departure_times([(-delay, order[0]), (s, order[1]), (t3, order[2])], delay) for s, t3 in pairs])
    t = np.arange(int(round(t_end * fps)) + 1) / fps
    x = simulate_chunks(t, deps, params, client=client, chunk=chunk)
    o = outcomes(x, t, deps)
    peak = np.full(S.size, np.nan)
    turns = np.full(S.size, -1)
    peak[valid] = o["peak_theta1"]
    turns[valid] = o["turns_over_top"]
    peak, turns = peak.reshape(S.shape), turns.reshape(S.shape)
    return {"second": np.asarray(second, float), "third": np.asarray(third, float), "peak_theta1": peak, "turns_over_top": turns}


# ---------------------------------------------------------------------------
# Figures (matplotlib, Agg)
# ---------------------------------------------------------------------------


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_fig11(res: Fig11Result, path: str, n_traces: int = 5) -> None:
    """Left: theta1(t) for five third shots 0.01 s apart ending just past the first
    bifurcation (as in the paper, the last two spin over); right: outcome vs third-shot time."""
    _save(fig11_figure(res, n_traces), path)


def _save(fig, path: str) -> None:
    fig.savefig(path, dpi=120)
    _plt().close(fig)


def fig11_figure(res: Fig11Result, n_traces: int = 5):
    """The figure of :func:`plot_fig11` (pyplot Figure; the caller closes it)."""
    plt = _plt()
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(12, 4.5), gridspec_kw={"width_ratios": [3, 2]})
    b = res.bifurcation_s
    first_over = int(np.argmax(res.third_shot_s > b)) if b is not None else len(res.third_shot_s) // 2
    lo = max(0, first_over - (n_traces - 2))
    picks = range(lo, min(len(res.third_shot_s), lo + n_traces))
    for i in picks:
        over = res.turns_over_top[i] > 0
        ax1.plot(res.t, res.states[i, :, 0], lw=1.2, ls="-" if over else "--",
                 label=f"3rd shot {res.third_shot_s[i]:.2f} s ({'spins over' if over else 'falls back'})")
    ax1.set_xlabel("t (s) since plate 4 left")
    ax1.set_ylabel("theta1 (rad)")
    ax1.set_title("Engage 4, 3, 2: third shot stepped by 0.01 s")
    ax1.legend(fontsize=7, loc="best", title_fontsize=7,
               title="one colour per third-shot time;\nsolid: spins over the top, dashed: falls back")
    ax1.grid(alpha=0.3)
    over = res.turns_over_top > 0
    ax2.plot(res.third_shot_s, res.peak_theta1, "k.-", lw=0.8, ms=3, label="one dot per third-shot time; black: falls back")
    ax2.scatter(res.third_shot_s[over], res.peak_theta1[over], c="tab:red", s=14, zorder=3,
                label="spins over the top (red): the plates' mass centre\npasses above the axle after the last departure")
    if b is not None:
        ax2.axvline(b, color="tab:red", ls=":", label=f"first bifurcation ~{b:.3f} s")
    ax2.set_xlabel("third shot heard (s)")
    ax2.set_ylabel("peak |theta1| after the last departure (rad)")
    ax2.legend(fontsize=8)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def _outcome_classes(turns: np.ndarray) -> tuple[np.ndarray, list[str]]:
    """Passes over the top -> class index 0.. with a label each (the top class is "k or more")."""
    top = int(max(1, min(3, np.nanmax(turns) if np.isfinite(turns).any() else 1)))
    labels = ["falls back (never over the top)"] + [f"{k} pass{'es' if k > 1 else ''} over the top" for k in range(1, top + 1)]
    if np.nanmax(turns) > top:
        labels[-1] = f"{top} or more passes over the top"
    return np.clip(turns, 0, top), labels


def plot_map(m: dict[str, np.ndarray], path: str, measure: str = "turns_over_top") -> None:
    """The outcome over (second, third) shot times (:func:`map_figure`) saved to ``path``."""
    _save(map_figure(m, measure), path)


def map_figure(m: dict[str, np.ndarray], measure: str = "turns_over_top"):
    """The outcome over (second, third) shot times. ``turns_over_top``: one colour per outcome
    (a categorical key); ``peak_theta1``: a colour bar in rad. Cells with the third shot not after
    the second are an impossible order, never simulated: hatched grey and named in the key."""
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    plt = _plt()
    fig, ax = plt.subplots(figsize=(7.5, 5.5))
    s, t = m["second"], m["third"]
    impossible = m["turns_over_top"] < 0
    ax.pcolormesh(s, t, np.where(impossible, 1.0, np.nan), shading="nearest", cmap=ListedColormap(["0.85"]))
    if len(s) > 1 and len(t) > 1:  # hatch the triangle below the diagonal (a QuadMesh cannot hatch)
        lo, hi = min(s[0], t[0]), max(s[-1], t[-1])
        ax.fill_between([lo - 1, hi + 1], [lo - 1, lo - 1], [lo - 1, hi + 1], facecolor="none", hatch="//",
                        edgecolor="0.6", lw=0)
        ax.set_xlim(s[0] - (s[1] - s[0]) / 2, s[-1] + (s[1] - s[0]) / 2)
        ax.set_ylim(t[0] - (t[1] - t[0]) / 2, t[-1] + (t[1] - t[0]) / 2)
    handles = [Patch(facecolor="0.85", hatch="//", label="impossible: third shot not after the second (not simulated)")]
    if measure == "turns_over_top":
        classes, labels = _outcome_classes(np.where(impossible, np.nan, m["turns_over_top"].astype(float)))
        colours = ["#2c7bb6", "#d7191c", "#fdae61", "#7b3294"][: len(labels)]
        ax.pcolormesh(s, t, classes, shading="nearest", cmap=ListedColormap(colours),
                      norm=BoundaryNorm(np.arange(len(labels) + 1) - 0.5, len(labels)))
        handles = [Patch(facecolor=c, label=lab) for c, lab in zip(colours, labels)] + handles
        ax.legend(handles=handles, loc="lower right", fontsize=8, title="after the last departure", title_fontsize=8)
    else:
        im = ax.pcolormesh(s, t, np.where(impossible, np.nan, m[measure]), shading="nearest", cmap="viridis")
        fig.colorbar(im, ax=ax).set_label("peak |theta1| after the last departure (rad)")
        ax.legend(handles=handles, loc="lower right", fontsize=8)
    ax.set_xlabel("second shot (plate 3) heard (s)")
    ax.set_ylabel("third shot (plate 2) heard (s)")
    ax.set_title("Death Star outcome over shot times (engage 4, 3, 2; plate 4 leaves at 0)")
    fig.tight_layout()
    return fig
