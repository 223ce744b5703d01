"""Benchmark: `diagnose` on a 6-trial dataset, 10 s each at 60 fps, discovery included (goal: <= 120 s on 2 cores).

The default dataset hides an unlisted term (quadratic drag on the star, not
a named cause), so the whole search runs: single causes, pairs, then
discovery. Reported also as a ratio against a baseline measured in the same
run: one single-trial baseline simulation of the same length at the search
step (the cost unit of everything diagnose does), so the number means the
same on a faster or slower machine. Wall time is inflated when other jobs
share the 2 cores; CPU time and per-stage times are printed too.

    .venv/bin/python benchmarks/bench_diagnose.py [drag|tilt|coulomb|none]
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "diagnose"))  # the independent test generator

EFFECTS = {
    "drag": {("quadratic_drag", "theta1"): 0.04},
    "tilt": {("angle_offset", "theta1"): 0.03, ("angle_offset", "theta2"): -0.02},
    "coulomb": {"tau_c1": 0.5, "tau_c2": 0.4},
    "none": {},
}
GOAL_S = 120.0


def main() -> int:
    from deathstar import dynamics
    from hidden_effects import make_dataset
    from motorlab_analysis.diagnose import diagnose
    from motorlab_analysis.diagnose.pipeline import SEARCH_DT

    which = sys.argv[1] if len(sys.argv) > 1 else "drag"
    if which not in EFFECTS:
        print(f"unknown dataset {which!r}; valid: {', '.join(EFFECTS)}", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        make_dataset(Path(tmp) / "ds", effects=EFFECTS[which], n_trials=6, duration=10.0, fps=60.0, seed=7)
        shots = [(-0.1, 4), (0.6, 5), (1.3, 3), (2.0, 2), (2.6, 1)]
        t = np.arange(0, 10.0, 1 / 60)
        dynamics.simulate_events(shots, t, dt=SEARCH_DT)  # warm-up (a compiled path may JIT on first use)
        t0 = time.perf_counter()
        for _ in range(3):
            dynamics.simulate_events(shots, t, dt=SEARCH_DT)
        unit = (time.perf_counter() - t0) / 3
        load_before = os.getloadavg()
        t0, c0 = time.perf_counter(), time.process_time()
        d = diagnose(Path(tmp) / "ds")
        elapsed, cpu = time.perf_counter() - t0, time.process_time() - c0
        load_after = os.getloadavg()
    result = {
        "dataset": f"6 trials x 10 s at 60 fps, hidden {which}: {({str(k): v for k, v in EFFECTS[which].items()})}",
        "found": [d.report["cause"], d.report["parameters"], d.report["terms"]],
        "at_noise_floor": d.report["at_noise_floor"],
        "diagnose_s": round(elapsed, 2),
        "diagnose_cpu_s": round(cpu, 2),
        "stage_s": {k: round(v, 2) for k, v in d.stage_seconds.items()},
        "single_simulation_s": round(unit, 4),
        "ratio_diagnose_over_single_simulation": round(elapsed / unit, 1),
        "trial_simulations": d.n_simulated_rows,
        "load_average_1_5_15_before": [round(x, 2) for x in load_before],  # other jobs on the 2 cores inflate the wall time
        "load_average_1_5_15_after": [round(x, 2) for x in load_after],
        "goal_s": GOAL_S,
        "meets_goal": elapsed <= GOAL_S,
    }
    print(json.dumps(result, indent=2))
    return 0 if result["meets_goal"] else 1


if __name__ == "__main__":
    raise SystemExit(main())
