"""Regenerate the accuracy tables of docs/diagnose.md from seeds.

Every scenario hides an effect in datasets written by the independent test
generator (tests/diagnose/hidden_effects.py: its own equations, DOP853), runs
`diagnose` on the folder, and scores the verdict against the truth. The
seeds here (default 101, 102) are not the tests' seeds, so the tables are
a check on data the tests never saw.

    .venv/bin/python benchmarks/diagnose_accuracy.py                 # all scenarios, seeds 101 102, rewrites the docs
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


def scenarios() -> dict[str, dict]:
    out = {}
    for name, eff in NAMED.items():
        out[name] = dict(STANDARD, effects=eff, expect=name)
    for a, b in combinations(sorted(NAMED), 2):
        out[f"{a}+{b}"] = dict(STANDARD, effects={**NAMED[a], **NAMED[b]}, expect=f"{a}+{b}")
    terms = {
        "quadratic_drag(theta1)": ("quadratic_drag", "theta1", 0.04),
        "quadratic_drag(theta2)": ("quadratic_drag", "theta2", 1.5),
        "bearing_viscous": ("bearing_viscous", "bearing", 0.8),
        "bearing_coulomb": ("bearing_coulomb", "bearing", 0.3),
    }
    for label, (form, coord, c) in terms.items():
        out[label] = dict(STANDARD, effects={(form, coord): c}, expect="discovered", expect_terms={(form, coord): c})
    tilt = {("angle_offset", "theta1"): 0.03, ("angle_offset", "theta2"): -0.02}
    out["tilt"] = dict(STANDARD, effects=tilt, expect="discovered", expect_terms=tilt)
    out["null_standard"] = dict(STANDARD, effects={}, expect="none")
    out["null_scarce"] = dict(n_trials=3, duration=6.0, fps=24000 / 1001, noise=0.01, effects={}, expect="none")
    out["null_precise"] = dict(n_trials=3, duration=5.0, fps=240.0, noise=0.002, jitter_s=0.001, effects={}, expect="none")
    return out


def run(name: str, sc: dict, seed: int) -> dict:
    from hidden_effects import make_dataset
    from motorlab_analysis.diagnose import diagnose

    opts = {k: v for k, v in sc.items() if k not in ("expect", "expect_terms")}
    with tempfile.TemporaryDirectory() as tmp:
        make_dataset(Path(tmp) / "ds", seed=seed, **opts)
        t0 = time.perf_counter()
        rep = diagnose(Path(tmp) / "ds").report
        seconds = time.perf_counter() - t0
    truth = {k: v for k, v in sc["effects"].items() if isinstance(k, str)}
    errs = {k: rep["parameters"][k] / v - 1 for k, v in truth.items() if k in rep["parameters"] and v}
    got_terms = {(t["form"], t["coordinate"] or ""): t["coefficient"] for t in rep["terms"]}
    want_terms = {(f, c or ""): v for (f, c), v in sc.get("expect_terms", {}).items()}
    term_errs = {f"{f}({c})": got_terms[(f, c)] / v - 1 for (f, c), v in want_terms.items() if (f, c) in got_terms}
    right = rep["cause"] == sc["expect"] and (set(got_terms) == set(want_terms))
    return {
        "scenario": name, "seed": seed, "expect": sc["expect"], "cause": rep["cause"], "right": right,
        "parameters": rep["parameters"], "terms": rep["terms"], "truth": {str(k): v for k, v in sc["effects"].items()},
        "worst_rel_error": max([abs(e) for e in list(errs.values()) + list(term_errs.values())], default=0.0),
        "errors": {**errs, **term_errs}, "at_noise_floor": rep["at_noise_floor"],
        "rms_over_noise": max(rep["extended_rms_rad"][k] / rep["noise_rms_rad"][k] for k in rep["noise_rms_rad"]),
        "seconds": round(seconds, 1),
    }


def table(results: list[dict]) -> str:
    lines = [
        "| scenario | seed | verdict | right | worst parameter error | RMS / noise | at floor | s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        errs = ", ".join(f"{k} {v:+.1%}" for k, v in r["errors"].items()) or "-"
        lines.append(f"| {r['scenario']} | {r['seed']} | {r['cause']} | {'yes' if r['right'] else '**no**'} | {errs} | "
                     f"{r['rms_over_noise']:.3f} | {'yes' if r['at_noise_floor'] else '**no**'} | {r['seconds']:.0f} |")
    n_right = sum(r["right"] for r in results)
    n_floor = sum(r["at_noise_floor"] for r in results)
    lines.append("")
    lines.append(f"{n_right}/{len(results)} verdicts right, {n_floor}/{len(results)} final models at the noise floor "
                 f"(generated by `benchmarks/diagnose_accuracy.py --seeds {' '.join(sorted({str(r['seed']) for r in results}))}`).")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[101, 102])
    ap.add_argument("--only", help="comma-separated scenario names (default: all)")
    ap.add_argument("--no-write", action="store_true", help="print the table, leave docs/diagnose.md alone")
    args = ap.parse_args(argv)
    todo = scenarios()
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
            print(f"{name:45s} seed {seed}: {r['cause']:40s} right={r['right']} floor={r['at_noise_floor']} "
                  f"worst={r['worst_rel_error']:.1%} ({r['seconds']:.0f} s)", flush=True)
    text = table(results)
    print(text)
    if not args.no_write:
        (ROOT / "benchmarks" / "diagnose_accuracy.json").write_text(json.dumps(results, indent=1) + "\n")
        doc = ROOT / "docs" / "diagnose.md"
        s = doc.read_text()
        a, b = s.index("<!-- accuracy:begin -->"), s.index("<!-- accuracy:end -->")
        doc.write_text(s[: a + len("<!-- accuracy:begin -->")] + "\n" + text + "\n" + s[b:])
        print(f"updated {doc}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
