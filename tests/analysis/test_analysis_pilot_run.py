"""On a real run of the platform: a pilot-like protocol, shortened, run headless by `platform run`.

The truth here is independent of the analysis code: mcap's own seeking
reader for the logged values, and the scheduler's per-trial outcome (which it
computes live from the same hits) for the summary.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader

from motorlab_analysis import load_session
from motorlab_analysis.report import write_report
from motorlab_analysis.summary import trial_summary



@pytest.fixture(scope="module")
def pilot_log(short_pilot_log):
    """One participant, two short main-block trials in two conditions, everything else as in pilot.yaml."""
    return short_pilot_log[0]


def _reference_messages(path: Path) -> dict[str, list[tuple[int, dict]]]:
    """Every message as mcap's seeking reader decodes it (the file is complete, so it can)."""
    out: dict[str, list] = {}
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(log_time_order=False):
            out.setdefault(channel.topic, []).append((message.log_time, json.loads(message.data)))
    return out


def test_loader_reads_what_the_platform_logged(pilot_log):
    data = load_session(pilot_log)
    ref = _reference_messages(pilot_log)
    assert not data.sessions.iloc[0]["torn"]
    for topic, messages in ref.items():
        if topic == "/target/shapes":
            assert len(data[topic]) == sum(len(m["shapes"]) for _, m in messages)
        else:
            assert len(data[topic]) == len(messages), topic
    hits = data.hits.sort_values(["log_time_ns", "t_ns"], kind="stable")
    want = sorted(ref["/hits"], key=lambda tm: (tm[0], tm[1]["t_ns"]))
    assert list(hits["t_ns"]) == [m["t_ns"] for _, m in want]
    assert [v if isinstance(v, str) else None for v in hits["target_id"]] == [m["target_id"] for _, m in want]
    np.testing.assert_array_equal(hits["x"], [m["x"] for _, m in want])
    state = data.state
    logged = sorted(ref["/target/state"], key=lambda tm: tm[0])
    np.testing.assert_array_equal(state["theta1"], [m["state"]["theta1"] for _, m in logged])
    np.testing.assert_array_equal(state["masses_4"], [m["state"]["masses"][3] for _, m in logged])
    np.testing.assert_array_equal(state["t_trial"], [m["t"] for _, m in logged])
    np.testing.assert_allclose(state["t"], [t / 1e9 for t, _ in logged], rtol=0, atol=1e-12)  # session clock
    assert [list(v) for v in state["plates_down"]] == [m["state"]["plates_down"] for _, m in logged]  # variable length
    assert data.sessions.iloc[0]["participant"] == "P01"
    assert data.sessions.iloc[0]["protocol"] == "pilot"


def test_summary_agrees_with_the_schedulers_own_outcome(pilot_log):
    summary = trial_summary(load_session(pilot_log))
    assert len(summary) == 2 and set(summary["condition"]) == {"short-delay", "high-damping"}
    # On a starved machine the scheduler may abort a trial (a camera stall); then it must say why.
    for row in summary[summary["status"] == "aborted"].itertuples(index=False):
        assert isinstance(row.abort_reason, str) and row.abort_reason
    completed = summary[summary["status"] == "completed"]
    assert len(completed) >= 1, f"no trial completed: {list(summary['abort_reason'])}"
    for row in completed.itertuples(index=False):
        assert row.n_hits == row.outcome_hits
        assert row.n_misses == row.outcome_misses
        # The scheduler's first hit is on a plate; ours is the first shot, which may be a miss.
        first_plate = next(getattr(row, f"shot{k}_t") for k in range(1, row.n_shots + 1)
                           if getattr(row, f"shot{k}_target") != "miss")
        assert first_plate == pytest.approx(row.outcome_first_hit_s, abs=1e-9)
        order = [f"plate{p}" for p in row.plate_order.split("-")]
        assert order == list(row.outcome_elements_down)
        # Same trial end seen twice: the scheduler's duration at its last frame, ours from the end event's
        # t_ns; they differ by the time between the two (a few ms, more on a loaded machine).
        assert row.duration_s == pytest.approx(row.outcome_duration_s, abs=0.05)
        assert row.activator_delay_s == pytest.approx(row.param_activator_delay_s, abs=0.03)  # one frame at 60 Hz


def test_report_on_the_pilot_log(pilot_log, tmp_path):
    written = write_report([pilot_log], tmp_path / "report")
    assert {p.name for p in written} >= {"trials.csv", "aggregates.csv", "hit_offsets.png", "splits_by_condition.png"}
    assert any(p.name.startswith("angles_") for p in written)


def test_plate_centred_offsets_agree_with_the_hit_resolver(pilot_log):
    """Offsets rebuilt from the drawn frames (/target/shapes, interpolated to each shot's trial time)
    give the distance to the plate edge that the platform's hit resolver logged, independently."""
    from motorlab_analysis.summary import hit_offsets

    offsets = hit_offsets(load_session(pilot_log))
    assert len(offsets) >= 5
    edge = offsets["r_px"] - offsets["radius"]
    np.testing.assert_allclose(edge, offsets["miss_distance_px"], atol=0.5)
    hits = offsets[offsets["hit"]]
    assert (hits["r_over_radius"] <= 1.0).all()


def test_model_with_the_applied_departures_reproduces_the_run(pilot_log):
    """The target logs when each plate really left (departures_1..5); the analysis model fed those
    times and the logged parameters must reproduce the motion the platform ran."""
    from motorlab_analysis import figures

    data = load_session(pilot_log)
    session, trial = figures.pick_trial(data)
    state = data.state[(data.state["session"] == session) & (data.state["trial_index"] == trial)]
    departures = state[[f"departures_{i}" for i in range(1, 6)]].iloc[-1].fillna(np.inf).to_numpy(float)
    assert np.isfinite(departures).sum() >= 2
    x = figures.deathstar_model(data, session, trial, state["t_trial"].to_numpy(float), departures=departures)
    np.testing.assert_allclose(x[:, 0], state["theta1"], atol=1e-8)  # measured: ~1e-11 rad
    np.testing.assert_allclose(x[:, 2], state["theta2"], atol=1e-8)
