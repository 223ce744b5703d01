"""Figure: model vs data for a held-out trial, with residual panels."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from motorlab.errors import BadInput

from .pipeline import Diagnosis


def representative_trial(d: Diagnosis) -> int:
    """The trial whose held-out RMS under the chosen model is the median one (not the best-looking)."""
    rms = np.array(d.chosen.heldout_rms_by_trial)
    return int(np.argsort(rms)[len(rms) // 2])


def plot(d: Diagnosis, path: str | Path, trial: int | None = None) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    path = Path(path)
    i = representative_trial(d) if trial is None else trial
    tr = d.dataset.trials[i]
    data = d.data
    idx = data.index[i]
    t = tr.t
    usable = data.masks[i]
    k_out = len(d.outputs)
    fig, axes = plt.subplots(2 * k_out, 1, figsize=(9, 2.2 * 2 * k_out), sharex=True, gridspec_kw={"height_ratios": [2, 1] * k_out})
    models = [(d.baseline, "baseline (none)", "tab:red")]
    if d.chosen is not d.baseline:
        models.append((d.chosen, f"{d.chosen.name} (held-out fit)", "tab:blue"))
    for k, name in enumerate(d.outputs):
        ax, axr = axes[2 * k], axes[2 * k + 1]
        y = tr.angles[:, k]
        period = data.periods[k]
        ax.plot(t[usable[:, k]], y[usable[:, k]], ".", ms=2.5, color="0.3", label="measured")
        bad = np.isfinite(y) & ~usable[:, k]
        if bad.any():
            ax.plot(t[bad], y[bad], "x", ms=4, color="tab:orange", label="rejected outlier")
        for cand, label, color in models:
            pred = cand.heldout_predictions[i][idx, k]
            # draw the model on the data's branch of the angle so a full turn is not a jump
            shift = period * np.round(np.nanmedian(y - pred) / period) if period else 0.0
            ax.plot(t, pred + shift, "-", lw=1.2, color=color, label=label)
            res = data.residuals(i, cand.heldout_predictions[i])[:, k]
            axr.plot(t, res, ".", ms=2, color=color)
        ax.set_ylabel(f"{name} (rad)")
        axr.set_ylabel(f"{name} residual,\nmeasured - model (rad)")
        axr.axhline(0, color="0.6", lw=0.8)
        if k == 0:
            ax.legend(loc="best", fontsize=8)
    axes[-1].set_xlabel("t (s)")
    rep = d.report
    fig.suptitle(f"{tr.name}, held out: cause {rep['cause']}, gain {rep['gain']:.3g}x ({rep['validation']})", fontsize=10)
    fig.tight_layout()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=110)
    except OSError as exc:
        raise BadInput(f"{path}: cannot write the figure ({exc.strerror}); choose a writable --plot path") from None
    finally:
        plt.close(fig)
    return path
