"""Do sessions end? 200 seeded short sessions with a camera that misses shots.

Usage: python benchmarks/bench_sessions_end.py [--sessions 200] [--drop-rate 0.3] [--lapse-rate 0.2] [--json OUT.json]

Each session (3 Death Star trials, simulated rig, activator_timeout_s 10 s,
1 repeat) runs through the real scheduler on a virtual clock
(``sensors.simrig.virtual_sessions``): the frame loop's waits jump the clock
instead of sleeping. A session still running past its own upper bound
(``SessionPlan.estimated_duration_s`` + 5 s, what ``platform validate``
prints) is a hang. Goal: 0 hangs, 0 trials not started.

Also reported: activator pulses that truly hit the ring but were lost by
the camera (each one stopped the shooter for good before issue 11, which
left the host waiting forever) and how many sessions had one; and speed as
session seconds per wall second (a ratio on this machine, this run).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from collections import Counter

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

from sensors.simrig.virtual_sessions import run_short_session  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sessions", type=int, default=200)
    ap.add_argument("--drop-rate", type=float, default=0.3, help="fraction of camera frames lost")
    ap.add_argument("--lapse-rate", type=float, default=0.2, help="fraction of shots that are flinches")
    ap.add_argument("--json", metavar="OUT.json", help="also write the results here")
    args = ap.parse_args(argv)
    tmp = tempfile.mkdtemp(prefix="bench_sessions_end_")
    outcomes = []
    wall0 = time.perf_counter()
    try:
        for seed in range(args.sessions):
            o = run_short_session(os.path.join(tmp, str(seed)), seed, drop_rate=args.drop_rate, lapse_rate=args.lapse_rate)
            shutil.rmtree(os.path.join(tmp, str(seed)), ignore_errors=True)
            outcomes.append(o)
            if (seed + 1) % 10 == 0 or o.status != "completed":
                hangs = sum(x.hung for x in outcomes)
                print(f"  {seed + 1}/{args.sessions} sessions, {hangs} hung"
                      + ("" if o.status == "completed" else f"; seed {seed}: {o.status}"), file=sys.stderr, flush=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    wall = time.perf_counter() - wall0
    statuses = Counter(o.status for o in outcomes)
    attempts = [t for o in outcomes for t in o.trials]
    ends = Counter(t["end_reason"] for t in attempts if t["status"] == "end")
    result = {
        "sessions": len(outcomes), "drop_rate": args.drop_rate, "lapse_rate": args.lapse_rate,
        "hangs": sum(o.hung for o in outcomes), "statuses": dict(statuses),
        "hung_seeds": [o.seed for o in outcomes if o.hung],
        "trials_not_started": sum(o.not_started() for o in outcomes),
        "trial_end_reasons": dict(ends),
        "lost_activator_hits": sum(o.lost_activator_hits for o in outcomes),
        "sessions_with_a_lost_activator_hit": sum(o.lost_activator_hits > 0 for o in outcomes),
        "longest_session_s": max(o.session_s for o in outcomes), "bound_s": outcomes[0].bound_s,
        "session_s_per_wall_s": sum(o.session_s for o in outcomes) / wall, "wall_s": wall,
    }
    print(f"sessions: {result['sessions']} (drop rate {args.drop_rate:g}, flinch rate {args.lapse_rate:g})")
    print(f"hangs: {result['hangs']} (goal 0){'  seeds ' + str(result['hung_seeds']) if result['hung_seeds'] else ''}")
    print(f"session statuses: {dict(statuses)}")
    print(f"trials not started (activator timeout): {result['trials_not_started']}; trial ends: {dict(ends)}")
    print(f"activator hits lost by the camera: {result['lost_activator_hits']}, in "
          f"{result['sessions_with_a_lost_activator_hit']} sessions (each hung before issue 11)")
    print(f"longest session {result['longest_session_s']:.1f} s of session time (bound {result['bound_s']:.1f} s); "
          f"{result['session_s_per_wall_s']:.1f} session s per wall s, {wall:.0f} s in all")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(result, fh, indent=1)
    return 0 if result["hangs"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
