"""Session logs whose shooter is known: the rig's SyntheticShooter with chosen parameters against the
real-time target (tests/strategy/bruteforce.py), written in the messages `platform run` logs.

Each trial is a ``/trial`` prepare event (the target's resolved parameters, the simulated rig's
settings as the trial loop logs them) and one ``/hits`` motion message per shot (its time, where it
landed, the plate struck or the nearest, the departure the target's ``apply_hit`` returned).
Nothing here is taken from motorlab_analysis.strategy's fitting; shots are perfectly detected
(no camera), so the fit sees the shooter alone.
"""

from __future__ import annotations

from pathlib import Path

from bruteforce import brute_trial
from deathstar.target import DeathStarTarget, resolve_params
from motorlab.logging.writer import SessionLog
from motorlab_analysis.strategy.scenario import scenario

POLL_HZ = 40.0  # with display_lag_s = 1/40 s the shooter first looks exactly when the plates are seen


def write_log(path: Path, rig_settings: dict, trials: int, seed: int, policy: str = "highest_first",
              target_params: dict | None = None) -> Path:
    sc = scenario(target_params or {}, rig_settings)
    resolved = resolve_params(target_params or {})
    with SessionLog(path) as log:
        log.metadata("session", {"study": "synthetic", "participant": "S01", "software_version": "test",
                                 "projector_size": [1280, 720]})
        t_ns = 0
        for i in range(trials):
            shots: list = []
            brute_trial(sc, policy, seed + i, record=shots, poll_hz=POLL_HZ)
            params = {"target": "deathstar", "target_version": DeathStarTarget.version, "target_params": resolved,
                      "timeout_s": sc.timeout_s, "sensors": [{"name": "simulated_rig", "settings": dict(rig_settings)}]}
            log.write("/trial", {"trial_index": i, "trial_key": f"S01/synthetic/t{i:03d}", "event": "prepare",
                                 "seed": seed + i, "params": params, "t_ns": t_ns}, t_ns)
            for pulse, res, effect in shots:
                t_ns += 1000
                log.write("/hits", {"trial_index": i, "phase": "motion", "t_trial": pulse.t_on_s, "x": pulse.x, "y": pulse.y,
                                    "target_id": res.target_id, "nearest_id": res.nearest_id,
                                    "miss_distance_px": res.miss_distance_px, "sensor": "simulated_rig",
                                    **(effect or {}), "t_ns": t_ns}, t_ns)
            t_ns += 10_000_000
    return path
