"""plan_session: deterministic, seeded, counterbalanced, and stable through the ledger."""

from __future__ import annotations

import itertools
import json
from collections import Counter

import pytest

from motorlab.errors import BadInput
from motorlab.protocol import (Screen, TrialSpec, ledger_path, load_protocol, load_protocol_bytes, output_path,
                               participants, plan_session, williams_square)

from test_protocol_support import PILOT, TABLE1, FakeRig, fake_resolver


def pilot():
    return load_protocol(PILOT, resolver=fake_resolver)


def protocol_from(text: str):
    return load_protocol_bytes(text.encode(), label="t.yaml", base_dir=PILOT.parent, resolver=fake_resolver)


def design(n_blocks: int, method: str = "latin_square", ids=None, count=None, extra_block="") -> str:
    people = f"  ids: [{', '.join(ids)}]" if ids is not None else f"  count: {count}"
    blocks = "".join(f"  - name: b{i}\n    repetitions: 1\n" for i in range(n_blocks))
    return (f"study: cb\nseed: 7\ntarget: {{plugin: deathstar}}\nsensors: [{{plugin: simulated_rig}}]\n"
            f"participants:\n{people}\ncounterbalance: {{method: {method}}}\n"
            f"blocks:\n  - name: warmup\n    practice: true\n{blocks}{extra_block}")


# -- the pilot plan -----------------------------------------------------------------------

def test_pilot_plan_matches_the_protocol(tmp_path):
    p = pilot()
    assert participants(p) == ["P01", "P02"]
    plan = plan_session(p, "P01", tmp_path / "ledger.json")
    trials = plan.trials
    # practice: 1 default condition x 2 repetitions; main: 3 conditions x weight 1 x 2 repetitions
    assert [t.block for t in trials] == ["practice"] * 2 + ["main"] * 6
    assert [t.index for t in trials] == list(range(8))
    assert all(t.practice for t in trials[:2]) and not any(t.practice for t in trials[2:])
    assert [t.block_index for t in trials] == [0, 0] + [1] * 6
    for rep in (1, 2):  # each repetition holds every condition exactly once
        conds = sorted(t.condition for t in trials if t.block == "main" and t.repetition == rep)
        assert conds == ["high-damping", "long-delay", "short-delay"]
    assert len({t.key for t in trials}) == 8
    assert trials[2].key.startswith("P01/main/r1/c-") and trials[2].key.endswith("/t001")
    kinds = [i.kind for i in plan.items if isinstance(i, Screen)]
    assert kinds == ["welcome", "break", "end"]
    brk = next(i for i in plan.items if isinstance(i, Screen) and i.kind == "break")
    assert brk.text == "Short break. Next: main (1 of 2 blocks done)."
    assert isinstance(plan.items[0], Screen) and isinstance(plan.items[-1], Screen)
    assert plan.items.index(brk) == 3  # after the two practice trials
    # upper bound: one attempt not started (activator_repeats 1: the 10 s activator wait + ITI),
    # then the activator wait, delay, motion to its timeout and ITI; plus the screen durations
    assert {(t.activator_timeout_s, t.activator_repeats) for t in trials} == {(10.0, 1)}
    expected = sum((10.0 + 1.0) + 10.0 + t.activator_delay_s + 8.0 + 1.0 for t in trials) + 3 * 1.0
    assert plan.estimated_duration_s() == pytest.approx(expected)


def test_trial_settings_and_params_resolve_in_layers(tmp_path):
    text = PILOT.read_text().replace("    initial_hinge_deg: 25.0\n", "    initial_hinge_deg: 25.0\n    b1: 2.0\n    L1: 0.8\n")
    assert "b1: 2.0" in text
    text = text.replace("    order: fixed\n", "    order: fixed\n    trial: {timeout_s: 12, end_condition: timeout}\n", 1)
    plan = plan_session(protocol_from(text), "P02", tmp_path / "l.json")
    by_cond = {t.condition: t for t in plan.trials}
    base = by_cond["default"]
    assert base.target == "deathstar"
    # plugin defaults < protocol target.params < condition params
    assert base.target_params["b1"] == 2.0 and base.target_params["L1"] == 0.8
    assert base.target_params["L2"] == TABLE1["L2"] and base.target_params["plate_radius_px"] == 40
    hd = by_cond["high-damping"].target_params
    assert hd["b1"] == 3.0 and hd["b2"] == 3.0 and hd["L1"] == 0.8
    assert by_cond["short-delay"].target_params["b1"] == 2.0
    # block trial overrides < condition activator delay
    assert base.timeout_s == 12.0 and base.end_condition == "timeout" and base.activator_delay_s == 0.5
    assert by_cond["short-delay"].activator_delay_s == 0.3 and by_cond["long-delay"].activator_delay_s == 1.0
    assert by_cond["short-delay"].timeout_s == 8.0 and by_cond["short-delay"].end_condition == "all_down"
    assert base.iti_s == 1.0
    # sensors: every declared setting resolved to its default
    assert base.sensors == [("simulated_rig", {p.name: p.default for p in FakeRig.settings})]
    assert isinstance(base.target_params["b1"], float) and isinstance(base.target_params["plate_radius_px"], int)
    json.dumps(base.to_dict())  # a TrialSpec is JSON-ready for the log


def test_same_protocol_and_participant_give_an_identical_plan(tmp_path):
    a = plan_session(pilot(), "P01", tmp_path / "a.json")
    b = plan_session(pilot(), "P01", tmp_path / "b.json")  # fresh load, fresh ledger
    assert a == b
    c = plan_session(pilot(), "P02", tmp_path / "a.json")
    assert [t.seed for t in a.trials] != [t.seed for t in c.trials]
    assert len({t.seed for t in a.trials + c.trials}) == 16  # no repeated seed


def test_seeds_depend_on_study_seed_and_key_only(tmp_path):
    p1 = plan_session(pilot(), "P01", tmp_path / "1.json")
    other = protocol_from(PILOT.read_text().replace("seed: 20160614", "seed: 1"))
    p2 = plan_session(other, "P01", tmp_path / "2.json")
    assert not set(t.seed for t in p1.trials) & set(t.seed for t in p2.trials)
    # Adding a block at the end changes nothing about the existing trials' seeds
    grown = protocol_from(PILOT.read_text() + "\n  - name: extra\n    repetitions: 3\n")
    p3 = plan_session(grown, "P01", tmp_path / "3.json")
    seeds1 = {t.key: t.seed for t in p1.trials}
    assert all(seeds1[t.key] == t.seed for t in p3.trials if t.key in seeds1)
    assert len(p3.trials) == len(p1.trials) + 3
    assert all(0 <= t.seed < 2**53 for t in p3.trials)  # exact as JSON numbers in JavaScript readers


def test_random_condition_order_is_seeded_and_varies(tmp_path):
    text = design(0, "fixed", count=12, extra_block=(
        "  - name: main\n    repetitions: 6\n    order: random\n    conditions:\n"
        + "".join(f"      - {{name: c{i}}}\n" for i in range(4))))
    p = protocol_from(text)
    seqs = set()
    for pid in participants(p):
        plan = plan_session(p, pid, tmp_path / "l.json")
        for rep in range(1, 7):
            seq = tuple(t.condition for t in plan.trials if t.block == "main" and t.repetition == rep)
            assert sorted(seq) == ["c0", "c1", "c2", "c3"]
            seqs.add(seq)
    # 72 shuffles of 4 conditions: far more than one order appears (all 24 equally likely)
    assert len(seqs) > 10
    fixed = protocol_from(text.replace("order: random", "order: fixed"))
    plan = plan_session(fixed, "P01", tmp_path / "l2.json")
    assert [t.condition for t in plan.trials if t.block == "main"] == ["c0", "c1", "c2", "c3"] * 6


def test_weights_set_relative_frequency_within_each_repetition(tmp_path):
    text = design(0, "fixed", count=1, extra_block=(
        "  - name: main\n    repetitions: 5\n    order: random\n    conditions:\n"
        "      - {name: common, weight: 3}\n      - {name: rare}\n      - {name: double, weight: 2}\n"))
    plan = plan_session(protocol_from(text), "P01", tmp_path / "l.json")
    main = [t for t in plan.trials if t.block == "main"]
    assert len(main) == 5 * 6
    for rep in range(1, 6):
        assert Counter(t.condition for t in main if t.repetition == rep) == {"common": 3, "rare": 1, "double": 2}
    assert len({t.key for t in main}) == 30


def test_unknown_participant_and_bad_session_are_bad_input(tmp_path):
    with pytest.raises(BadInput, match=r"'P1' is not in the protocol.*did you mean 'P01'"):
        plan_session(pilot(), "P1", tmp_path / "l.json")
    with pytest.raises(BadInput, match="positive integer"):
        plan_session(pilot(), "P01", tmp_path / "l.json", session=0)


def test_output_and_ledger_paths(tmp_path):
    p = pilot()
    assert str(output_path(p, "P02", 3)) == "runs/pilot/P02/session-3.mcap"
    assert output_path(p, "P02", 1, tmp_path) == tmp_path / "runs/pilot/P02/session-1.mcap"
    assert ledger_path(p, tmp_path) == tmp_path / "runs/pilot/counterbalancing-ledger.json"


# -- counterbalancing -------------------------------------------------------------------------

@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_williams_square_is_latin_and_balances_first_order_carryover(n):
    rows = williams_square(n)
    assert len(rows) == (n if n % 2 == 0 else 2 * n)
    for row in rows:
        assert sorted(row) == list(range(n))
    for pos in range(n):  # every block in every position equally often
        assert Counter(r[pos] for r in rows) == {b: len(rows) // n for b in range(n)}
    pairs = Counter((r[i], r[i + 1]) for r in rows for i in range(n - 1))
    expected = {(a, b) for a, b in itertools.permutations(range(n), 2)}
    assert set(pairs) == expected and len(set(pairs.values())) == 1  # every ordered pair equally often


@pytest.mark.parametrize("n_blocks,n_people", [(2, 4), (3, 12), (4, 8)])
def test_latin_square_orders_are_balanced_across_participants(tmp_path, n_blocks, n_people):
    p = protocol_from(design(n_blocks, count=n_people))
    ledger = tmp_path / "ledger.json"
    orders = [tuple(plan_session(p, pid, ledger).block_order) for pid in participants(p)]
    n_orders = n_blocks if n_blocks % 2 == 0 else 2 * n_blocks
    counts = Counter(orders)
    assert len(counts) == n_orders and set(counts.values()) == {n_people // n_orders}
    assert all(o[0] == "warmup" for o in orders)  # practice block stays where it is
    for pos in range(1, n_blocks + 1):
        assert set(Counter(o[pos] for o in orders).values()) == {n_people // n_blocks}


def test_ledger_keeps_assignments_when_the_participant_list_grows_and_reorders(tmp_path):
    ledger = tmp_path / "ledger.json"
    ids = [f"S{i:02d}" for i in range(1, 9)]
    first = protocol_from(design(3, ids=ids))
    before = {pid: plan_session(first, pid, ledger).block_order for pid in ids}
    stored = json.loads(ledger.read_text())
    assert set(stored["assignments"]) == set(ids)
    grown_ids = ["S20", "S07"] + list(reversed(ids)) [:-2] + ["S01", "S21", "S02"]
    grown_ids = list(dict.fromkeys(grown_ids))
    grown = protocol_from(design(3, ids=grown_ids))
    for pid in ids:
        assert plan_session(grown, pid, ledger).block_order == before[pid], pid
    # newcomers fill the design's free slots instead of colliding with taken ones
    slots = json.loads(ledger.read_text())["assignments"]
    for new in ("S20", "S21"):
        plan_session(grown, new, ledger)
    slots = {k: v["slot"] for k, v in json.loads(ledger.read_text())["assignments"].items()}
    assert len(set(slots.values())) == len(slots) == 10
    # a whole rerun gives the very same plans
    assert all(plan_session(grown, pid, ledger) == plan_session(first, pid, ledger) for pid in ids)


def test_ledger_balances_even_when_participants_arrive_out_of_order(tmp_path):
    p = protocol_from(design(2, count=8))
    ledger = tmp_path / "ledger.json"
    people = participants(p)
    arrival = people[::-1]
    orders = Counter(tuple(plan_session(p, pid, ledger).block_order) for pid in arrival)
    assert set(orders.values()) == {4}


def test_changing_the_design_mid_study_is_refused_with_the_ledger_named(tmp_path):
    ledger = tmp_path / "ledger.json"
    plan_session(protocol_from(design(3, count=6)), "P01", ledger)
    with pytest.raises(BadInput, match=r"ledger\.json.*blocks"):
        plan_session(protocol_from(design(4, count=6)), "P01", ledger)
    broken = json.loads(ledger.read_text())
    broken["assignments"]["P01"]["slot"] = "zero"
    ledger.write_text(json.dumps(broken))
    with pytest.raises(BadInput, match=r"assignments\.P01 must be"):
        plan_session(protocol_from(design(3, count=6)), "P02", ledger)
    ledger.write_text("{not json")
    with pytest.raises(BadInput, match="not readable JSON"):
        plan_session(protocol_from(design(3, count=6)), "P01", ledger)


def test_random_block_orders_are_seeded_recorded_and_stable(tmp_path):
    p = protocol_from(design(4, "random", count=24))
    ledger = tmp_path / "ledger.json"
    first = {pid: plan_session(p, pid, ledger).block_order for pid in participants(p)}
    assert len({tuple(o) for o in first.values()}) > 5  # 24 draws of 24 orders
    again = {pid: plan_session(p, pid, tmp_path / "other.json").block_order for pid in participants(p)}
    assert again == first  # seeded: no ledger needed to reproduce, and the ledger agrees
    stored = json.loads(ledger.read_text())["assignments"]
    assert all(["warmup"] + stored[pid]["order"] == first[pid] for pid in first)


def test_fixed_design_writes_no_ledger(tmp_path):
    plan = plan_session(pilot(), "P01", tmp_path / "ledger.json")
    assert plan.block_order == ["practice", "main"] and plan.counterbalance_slot is None
    assert not (tmp_path / "ledger.json").exists()


def test_pilot_with_the_installed_plugins_resolves_their_declared_defaults(tmp_path):
    """Integration with the real deathstar and simulated_rig declarations (no fakes)."""
    from motorlab import registry

    p = load_protocol(PILOT)
    star = registry.load("target", "deathstar")
    rig = registry.load("sensor", "simulated_rig")
    plan = plan_session(p, "P01", tmp_path / "l.json")
    by_cond = {t.condition: t for t in plan.trials}
    want = {q.name: q.default for q in star.parameters}
    assert set(by_cond["default"].target_params) == set(want)
    for name in ("L1", "L2", "m_st", "J_st", "g"):
        assert by_cond["high-damping"].target_params[name] == pytest.approx(TABLE1[name])
    assert by_cond["high-damping"].target_params["b1"] == 3.0 and by_cond["default"].target_params["b1"] == TABLE1["b1"]
    assert by_cond["default"].sensors == [("simulated_rig", {q.name: q.default for q in rig.settings})]
