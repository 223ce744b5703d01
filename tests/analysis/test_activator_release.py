"""The shipped pilot's activator releases the star: its delay conditions face different stars.

protocols/pilot.yaml holds the star raised and releases it at the end of the
activator delay. Here its main block's two delay conditions run through the
real scheduler, Death Star and simulated rig (shooter, camera, detection) on
a virtual clock. Independent truth: the logged /hits and /target/state, the
target's departure rule, and the pilot file's own parameters.
"""

from __future__ import annotations

import os
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import yaml  # noqa: E402

from motorlab.clock import VirtualClock  # noqa: E402
from motorlab.protocol import load_protocol_bytes, plan_session  # noqa: E402
from motorlab.protocol.seeds import derive_seed  # noqa: E402
from motorlab.scheduler import SessionConfig, SessionRunner  # noqa: E402
from motorlab_analysis import load_session  # noqa: E402
from motorlab_analysis.star_state import star_at_shots  # noqa: E402
from motorlab_analysis.summary import trial_summary  # noqa: E402

PILOT = Path(__file__).resolve().parents[2] / "protocols" / "pilot.yaml"
DELAYS = ("short-delay", "long-delay")


@pytest.fixture(scope="module")
def delay_run(tmp_path_factory):
    """The pilot's main block, its two delay conditions x 3 repetitions, one participant."""
    doc = yaml.safe_load(PILOT.read_text())
    main = next(b for b in doc["blocks"] if b["name"] == "main")
    main["conditions"] = [c for c in main["conditions"] if c["name"] in DELAYS]
    main["repetitions"] = 3
    doc["blocks"] = [main]
    out = tmp_path_factory.mktemp("pilot_delays")
    proto = load_protocol_bytes(yaml.safe_dump(doc).encode(), label="pilot (delays)", base_dir=out)
    plan = plan_session(proto, "P01", out / "ledger.json")
    clock = VirtualClock(limit_ns=int((plan.estimated_duration_s() + 5) * 1e9))
    log = out / "P01.mcap"
    cfg = SessionConfig(study=proto.study, participant="P01", items=list(plan.items), out_path=log,
                        seed=derive_seed(int(proto.seed), "P01", 1, "sensors"), projector_size=(1280, 720),
                        headless=True, realtime=False, clock=clock)
    result = SessionRunner(cfg).run()
    return doc, result, load_session(log)


def test_the_pilot_holds_the_star_raised_until_the_release():
    doc = yaml.safe_load(PILOT.read_text())
    assert doc["target"]["params"]["initial_hinge_deg"] >= 10.0  # a release that moves the star
    delays = {c["name"]: c.get("activator_delay_s") for b in doc["blocks"] for c in b.get("conditions", [])}
    assert delays["short-delay"] < 0.5 < delays["long-delay"]


def test_every_trial_ends_with_every_plate_down_at_a_sane_hit_rate(delay_run):
    _, result, data = delay_run
    assert result.status == "completed"
    assert [t.status for t in result.trials] == ["end"] * 6
    trials = trial_summary(data)
    assert (trials["outcome_end_reason"] == "all_down").all()
    hit_rate = trials["n_hits"].sum() / trials["n_shots"].sum()
    assert 0.6 <= hit_rate <= 1.0, hit_rate


def test_the_delay_conditions_face_different_stars_at_the_first_shot(delay_run):
    doc, _, data = delay_run
    raised = float(doc["target"]["params"]["initial_hinge_deg"])
    faced = star_at_shots(data)
    short, long_ = (faced[faced["condition"] == name] for name in DELAYS)
    assert len(short) == len(long_) == 3
    # long delay: the first shot (plate 4) comes while the star is still held raised and still
    assert long_["first_shot_held"].all() and (long_["first_shot_t"] < 0).all()
    assert np.allclose(long_["first_shot_hinge_deg"], raised) and (long_["first_shot_hinge_rate_dps"] == 0).all()
    # short delay: after the release, at a swinging star far from where it was held
    assert not short["first_shot_held"].any() and (short["first_shot_t"] > 0).all()
    assert (short["first_shot_hinge_rate_dps"].abs() > 20).all()
    assert (short["first_shot_hinge_deg"] < raised - 5).all()
    # the logged state at the first frame is the held pose: what the analysis takes before 0
    first = data.state.sort_values("t").groupby("trial_index").first()
    assert np.allclose(np.degrees(first["theta2"] - np.pi / 2), raised, atol=0.5)


def test_plates_shot_in_the_delay_leave_the_held_star_by_the_targets_rule(delay_run):
    _, _, data = delay_run
    hits = data.hits
    held = hits[(hits["phase"] == "delay") & hits["target_id"].isin([f"plate{i}" for i in range(1, 6)])]
    assert len(held) >= 3  # at least each long-delay trial's plate 4
    assert (held["t_trial"] < 0).all()
    np.testing.assert_allclose(held["departure_s"], np.maximum(held["t_trial"] + 0.1, 0.0), atol=1e-12)
    final = data.state.sort_values("t").groupby("trial_index").last()
    for h in held.itertuples():
        plate = int(h.target_id.removeprefix("plate"))
        assert final.loc[h.trial_index, f"departures_{plate}"] == pytest.approx(h.departure_s, abs=1e-12)
