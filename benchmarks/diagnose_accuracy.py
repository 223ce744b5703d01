"""Regenerate the accuracy tables of docs/diagnose.md from seeds.

Every scenario hides an effect in datasets written by the independent test
generator (tests/diagnose/hidden_effects.py: its own equations, DOP853), runs
`diagnose` on the folder, and scores the verdict against the truth. The
seeds here (default 301) are not the tests' seeds (21-25, 40-45, 50-51), so
the tables are a check on data the tests never saw.

The expected verdict follows the contract (docs/spec/measured-data.md):
the named causes joined by `+`; `discovered` with the hidden terms; a
named cause hidden with a term: `discovered`, the named cause's parameters
in `parameters` and the term in `terms`. One rule is the detection limit, not
a tolerance: an effect whose true model (scored like every candidate,
`diagnose.pipeline.score`) does not cut the baseline's held-out RMS by the
earning margin (3 %), on both angles or on one, cannot earn its parameters
on these data, so `none` is
the right verdict for it; likewise a member of a compound effect whose
removal from the true model does not raise its held-out RMS by the margin
is masked by the others and left out of the expected verdict (the table
says so). Beside the verdict, every row reports the true
model's held-out RMS over the noise and the final model's over the true
model's ("the final model at the true model's noise floor").

    .venv/bin/python benchmarks/diagnose_accuracy.py                 # all scenarios, seed 301, rewrites the docs
    .venv/bin/python benchmarks/diagnose_accuracy.py --seeds 7 --only tilt,null_scarce --no-write

The table goes between the markers <!-- accuracy:begin --> and
<!-- accuracy:end --> in docs/diagnose.md; the raw results to
benchmarks/diagnose_accuracy.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from itertools import combinations
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "diagnose"))  # the test generator, on purpose: the same independent truth

NAMED = {
    "coulomb_friction": {"tau_c1": 0.5, "tau_c2": 0.4},
    "plate_departure": {"departure_time": 0.1},
    "arm_inertia": {"arm_mass": 8.0},
    "shot_delay": {"delay": 0.16},
    "viscous_damping": {"b1": 2.0, "b2": 1.5},
}
STANDARD = dict(n_trials=4, duration=6.0, fps=60.0, noise=0.01)
TERMS = {
    "quadratic_drag(theta1)": {("quadratic_drag", "theta1"): 0.04},
    "quadratic_drag(theta2) weak": {("quadratic_drag", "theta2"): 1.5},
    "quadratic_drag(theta2)": {("quadratic_drag", "theta2"): 6.0},
    "bearing_viscous": {("bearing_viscous", "bearing"): 0.8},
    "bearing_coulomb": {("bearing_coulomb", "bearing"): 0.3},
    "bearing_quadratic_drag": {("bearing_quadratic_drag", "bearing"): 0.05},
    "tilt": {("angle_offset", "theta1"): 0.03, ("angle_offset", "theta2"): -0.02},
    "time_offset": {("time_offset", ""): 0.02},
}


def _named(names) -> dict:
    return {k: v for n in names for k, v in NAMED[n].items()}


def scenarios() -> dict[str, dict]:
    out = {}
    for name in NAMED:
        out[name] = dict(STANDARD, effects=_named([name]), causes=[name])
    for pair in combinations(sorted(NAMED), 2):
        out["+".join(pair)] = dict(STANDARD, effects=_named(pair), causes=list(pair))
    for triple in [("coulomb_friction", "plate_departure", "viscous_damping"), ("arm_inertia", "coulomb_friction", "shot_delay")]:
        out["+".join(triple)] = dict(STANDARD, effects=_named(triple), causes=list(triple))
    for label, terms in TERMS.items():
        out[label] = dict(STANDARD, effects=dict(terms), causes=[])
    # A lag c of the whole measurement is, to within the noise, a departure ramp of 2 c (plate 4's mass
    # falling over [0, 2 c] starts the motion ~c late; the later shots' heard-time offsets absorb the rest),
    # and a named cause that reaches the floor is the contract's verdict: the data cannot tell them apart.
    out["time_offset"]["mimic"] = ("plate_departure", {"departure_time": 2 * TERMS["time_offset"][("time_offset", "")]}, {})
    for named, (label, terms) in [("coulomb_friction", ("bearing_viscous", TERMS["bearing_viscous"])),
                                  ("plate_departure", ("bearing_viscous", TERMS["bearing_viscous"]))]:
        out[f"{named}+{label}"] = dict(STANDARD, effects={**NAMED[named], **terms}, causes=[named])
    out["null_standard"] = dict(STANDARD, effects={}, causes=[])
    out["null_scarce"] = dict(n_trials=3, duration=6.0, fps=24000 / 1001, noise=0.01, effects={}, causes=[])
    out["null_precise"] = dict(n_trials=3, duration=5.0, fps=240.0, noise=0.002, jitter_s=0.001, effects={}, causes=[])
    return out


def expected(sc: dict) -> tuple[str, dict, dict]:
    """(cause, named parameters, {(form, coordinate): coefficient}) the contract asks for."""
    if "mimic" in sc:
        return sc["mimic"]
    terms = {k: v for k, v in sc["effects"].items() if isinstance(k, tuple)}
    causes, params = list(sc["causes"]), {k: v for k, v in sc["effects"].items() if isinstance(k, str)}
    if not terms:
        return ("+".join(sorted(causes)) or "none"), params, {}
    return "discovered", params, terms


def oracle(d, sc: dict) -> tuple[float, dict]:
    """The true model with the true values, scored like every candidate: pooled and per-angle held-out RMS."""
    from motorlab_analysis.diagnose import pipeline, targets
    from motorlab_analysis.diagnose.evaluation import Joint

    model = targets.measured_model(d.target)
    members = list(targets.load_extensions(sc["causes"])) if sc["causes"] else []
    by_form = {(t.form, t.coordinate): t for t in model.terms}
    values = {k: v for k, v in sc["effects"].items() if isinstance(k, str)}
    for (form, coord), c in ((k, v) for k, v in sc["effects"].items() if isinstance(k, tuple)):
        t = by_form[(form, coord)]
        members.append(t)
        values[t.name] = c
    truth = Joint(members)
    truth.target = d.target  # also for no effect at all (the baseline)
    return pipeline.score(d, truth, values)


def _earns(a: tuple[float, dict], b: tuple[float, dict], margin: float) -> bool:
    """The earning test's two forms (selection.beats), pooled over trials: both angles, or one angle."""
    return a[0] < (1 - margin) * b[0] or any(a[1][k] < (1 - margin) * b[1][k] for k in a[1])


def _members(sc: dict) -> list:
    return list(sc["causes"]) + [k for k in sc["effects"] if isinstance(k, tuple)]


def _without(sc: dict, *members) -> dict:
    """The scenario with some hidden members (named causes by name, terms by (form, coordinate)) left out."""
    gone = {q for m in members if isinstance(m, str) for q in NAMED[m]} | {m for m in members if isinstance(m, tuple)}
    return {**sc, "causes": [c for c in sc["causes"] if c not in members], "effects": {k: v for k, v in sc["effects"].items() if k not in gone}}


def run(name: str, sc: dict, seed: int) -> dict:
    from hidden_effects import make_dataset
    from motorlab_analysis.diagnose import diagnose
    from motorlab_analysis.diagnose.selection import REL_MARGIN

    opts = {k: v for k, v in sc.items() if k not in ("causes", "mimic")}
    with tempfile.TemporaryDirectory() as tmp:
        make_dataset(Path(tmp) / "ds", seed=seed, **opts)
        t0 = time.perf_counter()
        d = diagnose(Path(tmp) / "ds")
        seconds = time.perf_counter() - t0
        true_pooled, true_by = oracle(d, sc)
        base = d.baseline.heldout
        detectable = _earns((true_pooled, true_by), (base.pooled, base.by_output), REL_MARGIN)
        masked = [m for m in _members(sc) if len(_members(sc)) > 1 and not _earns((true_pooled, true_by), oracle(d, _without(sc, m)), REL_MARGIN)]
    rep = d.report
    cause, params, want_terms = expected(_without(sc, *masked)) if detectable else ("none", {}, {})
    got_terms = {(t["form"], t["coordinate"] or ""): t["coefficient"] for t in rep["terms"]}
    want_terms = {(f, c or ""): v for (f, c), v in want_terms.items()}
    errs = {k: rep["parameters"][k] / v - 1 for k, v in params.items() if k in rep["parameters"] and v}
    term_errs = {f"{f}({c})": got_terms[(f, c)] / v - 1 for (f, c), v in want_terms.items() if (f, c) in got_terms}
    right = rep["cause"] == cause and set(rep["parameters"]) == set(params) and set(got_terms) == set(want_terms)
    return {
        "scenario": name, "seed": seed, "expect": cause, "detectable": bool(detectable), "cause": rep["cause"], "right": bool(right),
        "masked": ["{}({})".format(*m) if isinstance(m, tuple) else m for m in masked],
        "parameters": rep["parameters"], "terms": rep["terms"], "truth": {str(k): v for k, v in sc["effects"].items()},
        "worst_rel_error": max([abs(e) for e in list(errs.values()) + list(term_errs.values())], default=0.0),
        "errors": {**errs, **term_errs}, "at_noise_floor": rep["at_noise_floor"],
        "rms_over_noise": max(rep["extended_rms_rad"][k] / rep["noise_rms_rad"][k] for k in rep["noise_rms_rad"]),
        "true_rms_over_noise": max(true_by[k] / rep["noise_rms_rad"][k] for k in rep["noise_rms_rad"]),
        "rms_over_true": max(rep["extended_rms_rad"][k] / true_by[k] for k in rep["noise_rms_rad"]),
        "baseline_over_true": d.baseline.heldout.pooled / true_pooled,
        "searched": [r["best"] for r in rep.get("discovery", [])],  # what each discovery round kept or tried last
        "seconds": round(seconds, 1),
    }


def table(results: list[dict]) -> str:
    lines = [
        "| scenario | seed | expected | verdict | right | worst parameter error | baseline / true | true / noise | final / noise | final / true | s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        errs = ", ".join(f"{k} {v:+.1%}" for k, v in r["errors"].items()) or "-"
        exp = r["expect"] + ("" if r["detectable"] or not r["truth"] else " (below the limit)")
        exp += "".join(f" ({m} masked)" for m in r.get("masked", []))
        lines.append(f"| {r['scenario']} | {r['seed']} | {exp} | {r['cause']} | {'yes' if r['right'] else '**no**'} | {errs} | "
                     f"{r['baseline_over_true']:.3f} | {r['true_rms_over_noise']:.3f} | {r['rms_over_noise']:.3f}"
                     f"{'' if r['at_noise_floor'] else ' **above**'} | {r['rms_over_true']:.3f} | {r['seconds']:.0f} |")
    n_right = sum(r["right"] for r in results)
    n_floor = sum(r["at_noise_floor"] for r in results)
    n_true = sum(r["rms_over_true"] <= 1.03 for r in results)
    lines.append("")
    lines.append(f"{n_right}/{len(results)} verdicts right, {n_floor}/{len(results)} final models at the noise floor, "
                 f"{n_true}/{len(results)} within 3 % of the true model's held-out RMS on each angle "
                 f"(generated by `benchmarks/diagnose_accuracy.py --seeds {' '.join(sorted({str(r['seed']) for r in results}))}`).")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[301])
    ap.add_argument("--only", help="comma-separated scenario names (default: all)")
    ap.add_argument("--no-write", action="store_true", help="print the table, leave docs/diagnose.md alone")
    ap.add_argument("--raw", type=Path, default=ROOT / "benchmarks" / "diagnose_accuracy.json",
                    help="raw results file (rewritten after every scenario, so a partial run keeps what it measured)")
    ap.add_argument("--table-from", type=Path, nargs="+", help="rebuild the table from raw results files instead of running")
    args = ap.parse_args(argv)
    todo = scenarios()
    if args.table_from:
        # later files replace earlier rows of the same scenario and seed (a re-run after a change)
        rows = {(r["scenario"], r["seed"]): r for f in args.table_from for r in json.loads(f.read_text())}
        order = {n: i for i, n in enumerate(todo)}
        return _write(sorted(rows.values(), key=lambda r: (r["seed"], order.get(r["scenario"], len(order)))), args)
    if args.only:
        names = [n.strip() for n in args.only.split(",")]
        bad = [n for n in names if n not in todo]
        if bad:
            print(f"--only: unknown scenario(s) {bad}; valid: {', '.join(todo)}", file=sys.stderr)
            return 2
        todo = {n: todo[n] for n in names}
    results = []
    for seed in args.seeds:
        for name, sc in todo.items():
            r = run(name, sc, seed)
            results.append(r)
            args.raw.write_text(json.dumps(results, indent=1) + "\n")
            print(f"{name:45s} seed {seed}: expect {r['expect']:30s} got {r['cause']:40s} right={r['right']} floor={r['at_noise_floor']} "
                  f"worst={r['worst_rel_error']:.1%} final/true={r['rms_over_true']:.3f} {r['parameters']} {r['terms']} ({r['seconds']:.0f} s)", flush=True)
    return _write(results, args)


def _write(results: list[dict], args) -> int:
    text = table(results)
    print(text)
    if not args.no_write:
        doc = ROOT / "docs" / "diagnose.md"
        s = doc.read_text()
        a, b = s.index("<!-- accuracy:begin -->"), s.index("<!-- accuracy:end -->")
        doc.write_text(s[: a + len("<!-- accuracy:begin -->")] + "\n" + text + "\n" + s[b:])
        print(f"updated {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
