"""Strategy figures: completion-time distributions per policy; outcome over the last two split times."""

from __future__ import annotations

import numpy as np

from .engagement import DONE, SPIN_OVER, TIMEOUT
from .study import StudyResult


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_completion(res: StudyResult, path: str) -> None:
    """One box per policy (best at the top), the censored rates written beside it."""
    plt = _plt()
    names = list(res.table["policy"])
    data = [res.per_policy[p].completion_s[res.per_policy[p].status == DONE] for p in names]
    fig, ax = plt.subplots(figsize=(8, 0.32 * len(names) + 1.6))
    pos = np.arange(len(names))[::-1]
    keep = [i for i, d in enumerate(data) if d.size]
    ax.boxplot([data[i] for i in keep], positions=pos[keep], orientation="horizontal", widths=0.6, showfliers=False,
               whis=(5, 95), medianprops={"color": "tab:red"})
    for i in keep:
        ax.plot(data[i].mean(), pos[i], "k|", ms=9)
    ax.set_yticks(pos, names, fontsize=8)
    x_right = max((np.percentile(d, 95) for d in data if d.size), default=1.0)
    for i, p in enumerate(names):
        r = res.per_policy[p]
        cens = np.mean(r.status == SPIN_OVER), np.mean(r.status == TIMEOUT)
        if any(cens):
            ax.text(x_right, pos[i], f"  spin-over {cens[0]:.1%}, time-out {cens[1]:.1%}", va="center", fontsize=7)
    ax.set_xlabel("completion time: motion start to the last plate's departure (s)")
    ax.set_title(f"{res.shooters} shooters per policy (box: quartiles, whiskers 5-95 %, | mean); best at the top", fontsize=9)
    ax.grid(axis="x", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def last_splits(hit_times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The last two split times of each trial (3rd to 4th hit, 4th to 5th hit), NaN when not all hit."""
    h = np.sort(hit_times, axis=1)
    ok = np.isfinite(h).all(axis=1)
    s4, s5 = np.full(len(h), np.nan), np.full(len(h), np.nan)
    # Only rows with five hits: inf - inf on the others would warn (and give NaN anyway).
    s4[ok], s5[ok] = h[ok, 3] - h[ok, 2], h[ok, 4] - h[ok, 3]
    return s4, s5


def _binned_mean(x, y, v, xe, ye):
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(v)
    total, _, _ = np.histogram2d(x[ok], y[ok], [xe, ye], weights=v[ok])
    count, _, _ = np.histogram2d(x[ok], y[ok], [xe, ye])
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / count, np.nan).T


def plot_outcome_map(res: StudyResult, path: str, bins: int = 24) -> None:
    """Every trial of every policy, binned by its last two split times: spin-over rate, peak swing, completion."""
    plt = _plt()
    cols = {"s4": [], "s5": [], "over": [], "peak": [], "comp": []}
    for r in res.per_policy.values():
        a, b = last_splits(r.hit_times)
        cols["s4"].append(a)
        cols["s5"].append(b)
        cols["over"].append(np.where(r.status == TIMEOUT, np.nan, (r.status == SPIN_OVER).astype(float)))
        cols["peak"].append(r.peak_theta1)
        cols["comp"].append(r.completion_s)
    c = {k: np.concatenate(v) for k, v in cols.items()}
    ok = np.isfinite(c["s4"]) & np.isfinite(c["s5"])
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.5))
    if not ok.any():
        for ax in axes:
            ax.text(0.5, 0.5, "no trial knocked all plates down", ha="center", va="center")
            ax.axis("off")
    else:
        # Most splits are single shots; a miss adds the shooter's re-engagement time. Show the bulk.
        xe = np.linspace(np.min(c["s4"][ok]), np.percentile(c["s4"][ok], 95), bins + 1)
        ye = np.linspace(np.min(c["s5"][ok]), np.percentile(c["s5"][ok], 95), bins + 1)
        panels = (("over", "probability the star spins over", "magma", (0, 1)),
                  ("peak", "mean peak |theta1| after the last departure (rad)", "viridis", (None, None)),
                  ("comp", "mean completion time (s), completed trials", "cividis", (None, None)))
        for ax, (key, label, cmap, (lo, hi)) in zip(axes, panels):
            im = ax.pcolormesh(xe, ye, _binned_mean(c["s4"], c["s5"], c[key], xe, ye), cmap=cmap, vmin=lo, vmax=hi)
            fig.colorbar(im, ax=ax).set_label(label)
            ax.set_xlabel("second-to-last split: 3rd to 4th hit (s)")
            ax.set_ylabel("last split: 4th to 5th hit (s)")
        axes[0].set_title(f"Outcome over the last two split times: {int(ok.sum())} trials, all policies", fontsize=9)
        axes[1].set_title("white: no trial in the bin (axes to the 95th percentile)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
