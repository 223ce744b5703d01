"""The diagnosis report: the spec's JSON (docs/spec/measured-data.md) and a terminal summary."""

from __future__ import annotations

import json
from pathlib import Path

from motorlab.errors import BadInput

from .noise import OUTLIER_K
from .pipeline import REL_MARGIN, Diagnosis, jackknife_se


def write_json(diagnosis: Diagnosis, path: str | Path) -> Path:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(diagnosis.report, indent=2) + "\n")
    except OSError as exc:
        raise BadInput(f"{path}: cannot write the JSON report ({exc.strerror}); choose a writable --json path") from None
    return path


def _fmt_params(values: dict) -> str:
    return ", ".join(f"{k} = {v:.4g}" for k, v in values.items()) or "-"


def print_summary(diagnosis: Diagnosis, console) -> None:
    """A readable summary with rich: the verdict, the evidence, and how it was measured."""
    from rich.table import Table

    rep, d = diagnosis.report, diagnosis
    n = d.data.n_trials
    console.print(f"[bold]Dataset[/] {d.dataset.path}  ({n} trials, {d.dataset.fps:g} fps)")
    console.print(
        f"  noise sigma {d.noise.sigma * 1e3:.1f} mrad (robust, model-free); {d.noise.gap_fraction:.1%} gaps\n"
        f"  {d.noise.outlier_fraction:.1%} of samples rejected as outliers (> {OUTLIER_K:g} MAD sigmas from a local fit; "
        f"the same samples for every model)"
    )
    bh = d.baseline_as_heard
    console.print(
        f"  baseline RMS with shot times as heard: theta1 {bh[1].get('theta1', float('nan')):.4f}, "
        f"theta2 {bh[1].get('theta2', float('nan')):.4f} rad"
    )
    table = Table(title=f"Candidates, held-out RMS ({rep['validation']})", show_lines=False)
    table.add_column("cause")
    table.add_column("held-out RMS (rad)", justify="right")
    table.add_column("vs none", justify="right")
    table.add_column("parameters (all trials)")
    none_rms = d.baseline.heldout_rms
    for c in d.candidates:
        mark = "[bold green]*[/] " if c is d.chosen else "  "
        table.add_row(mark + c.name, f"{c.heldout_rms:.4f}", f"{none_rms / c.heldout_rms:.2f}x", _fmt_params(c.parameters))
    console.print(table)
    if rep["cause"] == "none":
        console.print(f"[bold]Cause: none[/] - no extension cut the held-out RMS by {REL_MARGIN:.0%} (pooled and on the median trial).")
    else:
        console.print(f"[bold]Cause: {rep['cause']}[/]  {_fmt_params(rep['parameters'])}")
        se = jackknife_se(d.chosen)
        if se:
            console.print("  fold-to-fold spread (jackknife SE): " + ", ".join(f"{k} +- {v:.2g}" for k, v in se.items()))
        console.print(
            f"  held-out RMS theta1 {rep['baseline_rms_rad']['theta1']:.4f} -> {rep['extended_rms_rad']['theta1']:.4f}, "
            f"theta2 {rep['baseline_rms_rad']['theta2']:.4f} -> {rep['extended_rms_rad']['theta2']:.4f} rad; gain {rep['gain']:.3g}x"
        )
    if d.runner_up is not None:
        ratio = d.runner_up.heldout_rms / d.chosen.heldout_rms
        console.print(f"  runner-up: {d.runner_up.name} ({_fmt_params(d.runner_up.parameters)}), held-out RMS {ratio:.2f}x the chosen one's")
    console.print(f"  [dim]{d.final_fit_message}; {d.n_simulated_rows} trial simulations in {d.seconds:.1f} s[/]")
