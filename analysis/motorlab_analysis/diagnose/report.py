"""The diagnosis report: the spec's JSON (docs/spec/measured-data.md) and a terminal summary."""

from __future__ import annotations

import json
from pathlib import Path

from motorlab.errors import BadInput

from .adequacy import FLOOR_FACTOR
from .evaluation import jackknife_se
from .noise import OUTLIER_K
from .pipeline import Diagnosis
from .selection import REL_MARGIN, TIE_MARGIN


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


def _fmt_terms(terms: list[dict]) -> str:
    return ", ".join(f"{t['form']}({t['coordinate'] or ''}) = {t['coefficient']:.4g} {t['unit']}" for t in terms)


def _per_output(values: dict) -> str:
    return ", ".join(f"{k} {v:.4f}" for k, v in values.items())


def print_summary(diagnosis: Diagnosis, console) -> None:
    """A readable summary with rich: the verdict, the evidence, and how it was measured."""
    from rich.table import Table

    rep, d = diagnosis.report, diagnosis
    n = d.data.n_trials
    console.print(f"[bold]Dataset[/] {d.dataset.path}  ({n} trials, {d.dataset.fps:g} fps)")
    console.print(
        f"  noise (robust, model-free): {_per_output(rep['noise_rms_rad'])} rad; {d.noise.gap_fraction:.1%} gaps\n"
        f"  {d.noise.outlier_fraction:.1%} of samples rejected as outliers (> {OUTLIER_K:g} MAD sigmas from a local fit; "
        f"the same samples for every model)"
    )
    table = Table(title=f"Candidates, held-out RMS ({rep['validation']}, search step)", show_lines=False)
    table.add_column("model")
    table.add_column("held-out RMS (rad)", justify="right")
    table.add_column("as heard", justify="right")
    table.add_column("vs none", justify="right")
    table.add_column("parameters (all trials)")
    none_rms = next((c.heldout_rms for c in d.candidates if c.name == "none"), d.baseline.heldout_rms)
    for c in d.candidates:
        mark = "[bold green]*[/] " if c.name == d.chosen.name else "  "
        table.add_row(mark + c.name, f"{c.heldout_rms:.4f}", f"{c.as_heard.pooled:.4f}", f"{none_rms / c.heldout_rms:.2f}x", _fmt_params(c.parameters))
    console.print(table)
    cause = rep["cause"]
    if cause == "none":
        console.print(f"[bold]Cause: none[/] - no model cut the held-out RMS by {REL_MARGIN:.0%} (pooled and on the median trial).")
    elif cause == "discovered":
        beside = f"{_fmt_params(rep['parameters'])}; " if rep["parameters"] else ""
        console.print(f"[bold]Cause: discovered[/] (library terms reach the noise floor where no named model does, or beat the best named one "
                      f"by more than {TIE_MARGIN:.0%})  {beside}{_fmt_terms(rep['terms'])}")
    elif cause == "unexplained":
        g = rep["gap"]
        close = rep["closest"]
        console.print(f"[bold red]Cause: unexplained[/] - nothing tried reaches the noise floor; closest: {close['cause']} "
                      f"({_fmt_params(close['parameters']) if close['parameters'] else _fmt_terms(close['terms']) or '-'})")
        console.print(f"  remaining RMS above the noise: {_per_output(g['rms_rad'])} rad; largest on {g['largest']['output']} "
                      f"in {g['largest']['phase']} ({g['largest']['rms_rad']:.4f} rad)")
    else:
        console.print(f"[bold]Cause: {cause}[/]  {_fmt_params(rep['parameters'])}")
        se = jackknife_se(d.chosen)
        if se:
            console.print("  fold-to-fold spread (jackknife SE): " + ", ".join(f"{k} +- {v:.2g}" for k, v in se.items()))
    console.print(
        f"  held-out RMS (accurate step), heard times calibrated: baseline {_per_output(rep['baseline_rms_rad'])} -> "
        f"{_per_output(rep['extended_rms_rad'])} rad; gain {rep['gain']:.3g}x\n"
        f"  with shot times as heard: baseline {_per_output(rep['baseline_rms_as_heard_rad'])} -> {_per_output(rep['extended_rms_as_heard_rad'])} rad"
    )
    verdict = "[green]reaches the noise floor[/]" if rep["at_noise_floor"] else "[red]does NOT reach the noise floor[/]"
    console.print(f"  final model {verdict} (held-out RMS <= {FLOOR_FACTOR:g} x noise on each angle)")
    if d.runner_up is not None:
        ratio = d.runner_up.heldout_rms / max(d.chosen.heldout_rms, 1e-300)
        console.print(f"  runner-up: {d.runner_up.name} ({_fmt_params(d.runner_up.parameters)}), held-out RMS {ratio:.2f}x the final model's")
    console.print(f"  [dim]{d.final_fit_message}; {d.n_simulated_rows} trial simulations in {d.seconds:.1f} s[/]")
