"""Short seeded sessions of the real scheduler with the simulated rig, on a virtual clock.

The scheduler (``motorlab.scheduler.SessionRunner``), the Death Star target
and the simulated rig (shooter, camera, detection) run exactly as in
``platform run``, but the frame loop's waits jump a
``motorlab.clock.VirtualClock`` instead of sleeping, so a session takes the
time to compute it (a second or two). The camera can be made to miss shots
(``drop_rate``: lost frames; ``lapse_rate``: flinches). A session that does
not end within its own upper bound (``SessionPlan.estimated_duration_s``,
what ``platform validate`` prints) counts as a hang. Used by the tests and
``benchmarks/bench_sessions_end.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from motorlab.clock import VirtualClock, VirtualTimeExceeded
from motorlab.logging.reader import salvage, trial_events
from motorlab.protocol import load_protocol_bytes, plan_session
from motorlab.protocol.seeds import derive_seed
from motorlab.scheduler import SessionConfig, SessionRunner

MARGIN_S = 5.0  # over the plan's upper bound before a session counts as hung


def short_protocol(seed: int, drop_rate: float = 0.3, lapse_rate: float = 0.2, trials: int = 3,
                   activator_timeout_s: float = 10.0, activator_repeats: int = 1,
                   settings: dict[str, Any] | None = None) -> dict[str, Any]:
    """A small protocol: ``trials`` trials of the Death Star, a camera that misses shots
    (``settings``: more simulated_rig settings)."""
    return {
        "study": "missed-shots",
        "seed": int(seed),
        "output": "{participant}.mcap",
        "display": {"projector_size": [1280, 720], "fps": 60},
        "target": {"plugin": "deathstar"},
        "sensors": [{"plugin": "simulated_rig", "settings": {"drop_rate": drop_rate, "lapse_rate": lapse_rate, **(settings or {})}}],
        "participants": {"ids": ["P01"]},
        "trial": {"activator_delay_s": 0.2, "activator_timeout_s": activator_timeout_s,
                  "activator_repeats": activator_repeats, "timeout_s": 3.0, "iti_s": 0.2, "end_condition": "all_down"},
        "blocks": [{"name": "main", "repetitions": trials}],
    }


def short_pilot(pilot: dict[str, Any], repetitions: int = 1, conditions: tuple[str, ...] | None = None,
                iti_s: float = 0.7, timeout_s: float = 6.0) -> dict[str, Any]:
    """protocols/pilot.yaml (as loaded) cut to one participant and its main block
    (``repetitions`` x ``conditions``, default all), screens 0.1 s; everything else as shipped."""
    protocol = dict(pilot, participants={"count": 1, "prefix": "P"})
    protocol["trial"] = {**pilot["trial"], "iti_s": iti_s, "timeout_s": timeout_s}
    protocol["screens"] = {k: {**v, "duration_s": 0.1} for k, v in (pilot.get("screens") or {}).items()}
    main = dict(next(b for b in pilot["blocks"] if b["name"] == "main"), repetitions=int(repetitions))
    if conditions is not None:
        main["conditions"] = [c for c in main["conditions"] if c["name"] in conditions]
    protocol["blocks"] = [main]
    return protocol


@dataclass
class SessionOutcome:
    seed: int
    status: str  # completed | hung | error: ...
    session_s: float  # session time when it ended (virtual)
    bound_s: float  # the plan's upper bound
    trials: list[dict[str, Any]] = field(default_factory=list)  # per attempt: index, status, end_reason, reason
    lost_activator_hits: int = 0  # pulses inside the activator ring that the host never registered
    log: Path | None = None

    @property
    def hung(self) -> bool:
        return self.status == "hung"

    def not_started(self) -> int:
        return sum(t["status"] == "not_started" for t in self.trials)


def run_short_session(out_dir: str | Path, seed: int, **protocol_overrides: Any) -> SessionOutcome:
    """Plan and run one short session through the real scheduler on a virtual clock."""
    return run_protocol(short_protocol(seed, **protocol_overrides), out_dir, f"short session {seed}",
                        log_name=f"session-{seed}.mcap")


def run_protocol(protocol: dict[str, Any], out_dir: str | Path, label: str = "protocol",
                 participant: str = "P01", log_name: str = "session.mcap") -> SessionOutcome:
    """Run ``participant``'s first session of a protocol (a dict, as a YAML file would load)
    through the real scheduler on a virtual clock, with the seeds ``platform run`` gives it;
    the log is ``out_dir/log_name`` (``SessionOutcome.log``)."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    proto = load_protocol_bytes(yaml.safe_dump(protocol).encode(), label=label, base_dir=out_dir)
    plan = plan_session(proto, participant, out_dir / "ledger.json")
    bound = plan.estimated_duration_s()
    clock = VirtualClock(limit_ns=int((bound + MARGIN_S) * 1e9))
    cfg = SessionConfig(
        study=proto.study, participant=participant, items=list(plan.items), out_path=out_dir / log_name,
        seed=derive_seed(int(proto.seed), participant, 1, "sensors"), projector_size=tuple(proto.display.projector_size),
        frame_rate_hz=float(proto.display.fps), headless=True, realtime=False, clock=clock,
    )
    try:
        result = SessionRunner(cfg).run()
        status = result.status
        attempts = result.trials
    except VirtualTimeExceeded:
        status, attempts = "hung", []
    rows = [{"index": r.index, "status": r.status, "end_reason": r.outcome.get("end_reason"), "reason": r.reason}
            for r in attempts]
    seed = int(proto.seed)
    return SessionOutcome(seed, status, clock.now_s(), bound, rows, lost_activator_hits(cfg.out_path), cfg.out_path)


def lost_activator_hits(log_path: Path) -> int:
    """Activator pulses that truly hit the ring (ground truth) but did not start the trial:
    each would have ended the activator phase for a shooter that trusted ground truth (the
    hang of issue 11); here the shooter sees the activator still shown and shoots again."""
    s = salvage(log_path)
    windows: list[tuple[int, int, float, float, float]] = []  # (from, to, x, y, r) of each activator wait
    start = geo = None
    for ev in trial_events(s):
        if ev["event"] == "prepare":
            p = ev["params"]["target_params"]
            geo = (float(p["activator_x_px"]), float(p["activator_y_px"]), float(p["activator_radius_px"]))
        elif ev["event"] == "activator_shown":
            start = int(ev["t_ns"])
        elif ev["event"] in ("activator_hit", "not_started") and start is not None and geo is not None:
            windows.append((start, int(ev["t_ns"]), *geo))
            start = None
    lost = 0
    for _, _, truth in s.decoded("/sensor/simulated_rig/truth"):
        d, t = truth["data"], int(truth["t_ns"])
        for t0, t1, x, y, r in windows:
            # strictly before the registered hit's own time: that pulse is the one that counted
            if t0 <= t < t1 and d["intended"] == "activator" and math.hypot(d["x"] - x, d["y"] - y) <= r:
                lost += 1
    return lost
