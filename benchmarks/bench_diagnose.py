"""Benchmark: diagnose a 6-trial dataset (goal: <= 60 s on 2 cores).

Reported as a ratio against a baseline measured in the same run: one
single-trial baseline simulation of the same length at the search step (the
cost unit of everything diagnose does), so the number means the same on a
faster or slower machine. Run:  .venv/bin/python benchmarks/bench_diagnose.py
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> int:
    from deathstar import dynamics
    from motorlab_analysis.diagnose import diagnose
    from motorlab_analysis.diagnose.pipeline import SEARCH_DT
    from motorlab_analysis.synthetic_datasets import make_dataset

    cause = sys.argv[1] if len(sys.argv) > 1 else "coulomb_friction"
    with tempfile.TemporaryDirectory() as tmp:
        truth = make_dataset(Path(tmp) / "ds", cause=cause, n_trials=6, duration_s=8.0, fps=60, outlier_fraction=0.015, gap_fraction=0.02, seed=7)
        shots = [(-0.1, 4), (0.6, 5), (1.3, 3), (2.0, 2), (2.6, 1)]
        t = np.arange(0, 8.0, 1 / 60)
        dynamics.simulate_events(shots, t, dt=SEARCH_DT)  # warm-up (a compiled path may JIT on first use)
        t0 = time.perf_counter()
        for _ in range(3):
            dynamics.simulate_events(shots, t, dt=SEARCH_DT)
        unit = (time.perf_counter() - t0) / 3
        t0, c0 = time.perf_counter(), time.process_time()
        d = diagnose(Path(tmp) / "ds")
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
    result = {
        "dataset": "6 trials x 8 s at 60 fps, hidden " + cause,
        "truth": truth["values"],
        "found": [d.report["cause"], d.report["parameters"]],
        "diagnose_s": round(elapsed, 2),
        "diagnose_cpu_s": round(cpu, 2),  # wall time is inflated when other jobs share the 2 cores
        "single_simulation_s": round(unit, 4),
        "ratio_diagnose_over_single_simulation": round(elapsed / unit, 1),
        "trial_simulations": d.n_simulated_rows,
        "goal_s": 60.0,
        "meets_goal": elapsed <= 60.0,
    }
    print(json.dumps(result, indent=2))
    return 0 if result["meets_goal"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
