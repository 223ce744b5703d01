"""The corrected model against what was shown, per trial (`platform replay --extension ... --plot`)."""

from __future__ import annotations

import numpy as np

from .replay import SessionReplay


def plot_corrected(result: SessionReplay, path: str, max_trials: int = 8) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    pairs = [(r, t) for r, t in zip(result.trials, result.logged) if r.states][:max_trials]
    fig, axes = plt.subplots(len(pairs) or 1, 2, figsize=(11, 2.4 * max(len(pairs), 1)), squeeze=False)
    for row, (r, trial) in zip(axes, pairs):
        t = np.array([f[0] for f in trial.frames])
        for ax, name in zip(row, ("theta1", "theta2")):
            ax.plot(t, [f[1][name] for f in trial.frames], "k-", lw=1.2, label="shown (logged)")
            ax.plot(t, [s[name] for s in r.states], "tab:red", ls="--", lw=1.2, label="corrected model, same hits")
            ax.set_ylabel(f"{name} (rad)")
            ax.set_title(f"trial {r.index} {r.key}: up to {r.max_angle_diff:.3g} rad apart", fontsize=8)
            ax.grid(alpha=0.3)
    for ax in axes[-1]:
        ax.set_xlabel("trial time (s)")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
