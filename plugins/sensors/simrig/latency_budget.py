"""Where a hit's time goes, per hit, from a session log of the simulated rig.

A plate leaves at max(hit time + ``shot_to_departure_s``, the first display
frame not yet shown when the hit arrived), so with the rig's hits

    late_by = (arrival - hit time) - shot_to_departure_s + (first frame - arrival)

``arrival - hit time`` is the same for every hit of a rig (the hit time is
the onset frame's arrival minus half the exposure minus the measured
latency); it is the display lag + the wait for the end of the exposure that
saw the pulse + the camera's delay, less the hit's own timing error. The
last term is the host's part: detection, the wait for the next poll and the
display frame grid. Everything is read back from the log: the rig's
ground-truth pulses (``truth``), its hits (with the onset exposure's end,
``t_exposure_end_ns``), the resolved ``/hits`` and ``/trial`` events.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

NS = 1_000_000_000
MAX_PX = 30.0  # a hit farther than this from every pulse is not paired
MAX_DT_S = 0.06  # ... or farther in time than this from the target time the shooter saw


def read_topics(log: str | Path, prefix: str = "/sensor/simulated_rig/") -> dict[str, list[tuple[int, dict]]]:
    """(log time ns, decoded JSON) per topic, for the topics this module reads."""
    from mcap.reader import make_reader

    wanted = ("/hits", "/trial", "/render/frames")
    topics: dict[str, list[tuple[int, dict]]] = defaultdict(list)
    with open(log, "rb") as fh:
        for _, ch, m in make_reader(fh).iter_messages(log_time_order=False):
            if ch.topic in wanted or ch.topic.startswith(prefix):
                topics[ch.topic].append((m.log_time, json.loads(m.data)))
    return topics


def budget_rows(topics: dict[str, list[tuple[int, dict]]], sensor: str = "simulated_rig") -> list[dict[str, Any]]:
    """One row per motion hit that the target applied (``late_by_s`` logged), in seconds
    (hits while the star is still held, phase "delay", leave it at motion start at the latest)."""
    t0 = {m["trial_index"]: m["t_ns"] for _, m in topics["/trial"] if m["event"] == "motion_start"}
    delay = {m["trial_index"]: m["params"]["target_params"].get("shot_to_departure_s")
             for _, m in topics["/trial"] if m["event"] == "prepare"}
    events = {m["t_ns"]: m for _, m in topics[f"/sensor/{sensor}/hit"]}
    truths = [m["data"] for _, m in topics[f"/sensor/{sensor}/truth"]]
    rows = []
    for log_ns, h in topics["/hits"]:
        if h.get("phase") != "motion" or h.get("late_by_s") is None or h["t_ns"] not in events:
            continue
        ev = events[h["t_ns"]]
        d, i = ev["data"], h["trial_index"]
        near = [t for t in truths if np.hypot(t["x"] - h["x"], t["y"] - h["y"]) <= MAX_PX
                and abs(t["t_target_ns"] - h["t_ns"]) <= MAX_DT_S * NS]
        pulse = min(near, key=lambda t: abs(t["t_target_ns"] - h["t_ns"])) if near else None
        arrival = ev["t_arrival_ns"]
        first_frame = t0[i] + round(h["first_frame_s"] * NS)
        row = {
            "trial_index": i, "late_by_s": h["late_by_s"], "delay_s": delay[i],
            "arrival_minus_hit_s": (arrival - h["t_ns"]) / NS,
            "camera_s": (arrival - d["t_exposure_end_ns"]) / NS,  # readout + transport (+ jitter)
            "host_s": (log_ns - arrival) / NS,  # detection + the wait for the host's poll
            "frame_wait_s": (first_frame - arrival) / NS,  # arrival -> the frame the departure is due at
        }
        if pulse is not None:
            row.update({
                "display_lag_s": (pulse["t_true_ns"] - pulse["t_target_ns"]) / NS,
                "phase_s": (d["t_exposure_end_ns"] - pulse["t_true_ns"]) / NS,  # pulse -> end of its first exposure
                "hit_error_s": (h["t_ns"] - pulse["t_target_ns"]) / NS,  # hit time - the target time it estimates
            })
        rows.append(row)
    return rows


def display_period_s(topics: dict[str, list[tuple[int, dict]]]) -> float:
    return float(np.median([m["interval_ns"] for _, m in topics["/render/frames"] if m["interval_ns"]])) / NS


def describe(rows: list[dict[str, Any]], period_s: float) -> list[str]:
    """Percentile lines (ms) per component, and late_by_s in display frames."""
    def line(name: str, key: str) -> str:
        a = np.array([r[key] for r in rows if key in r], float) * 1e3
        if not a.size:
            return f"{name:34s} (none)"
        se = a.std(ddof=1) / np.sqrt(a.size) if a.size > 1 else float("nan")
        return (f"{name:34s} mean {a.mean():7.2f} (SE {se:4.2f})  p5 {np.percentile(a, 5):7.2f}  median "
                f"{np.median(a):7.2f}  p95 {np.percentile(a, 95):7.2f} ms (n {a.size})")

    late = np.array([r["late_by_s"] for r in rows], float)
    out = [line("display lag (pulse - target time)", "display_lag_s"),
           line("pulse -> end of its first exposure", "phase_s"),
           line("exposure end -> arrival (camera)", "camera_s"),
           line("arrival - hit time", "arrival_minus_hit_s"),
           line("hit time - target time (error)", "hit_error_s"),
           line("arrival -> host has it", "host_s"),
           line("arrival -> departure's frame", "frame_wait_s"),
           line("late_by_s", "late_by_s")]
    if late.size:
        out.append(f"late_by_s median {np.median(late) / period_s:.2f} display frames ({period_s * 1e3:.2f} ms); "
                   f"{int(np.sum(late == 0))} of {late.size} on time; max {late.max() / period_s:.2f} frames")
    return out
