"""Selection rules that need no simulation: folds, when a model earns its parameters, combinations."""

import numpy as np
import pytest

from motorlab.errors import BadInput
from motorlab_analysis.diagnose.evaluation import Candidate, Score
from motorlab_analysis.diagnose.fitting import soft_l1, wrap
from motorlab_analysis.diagnose.pipeline import make_folds
from motorlab_analysis.diagnose.selection import REL_MARGIN, beats, every_member_earns, pair_plan, pick, triple_plan


def _cand(name, per_trial, n_params=1):
    per = np.asarray(per_trial, float)
    s = Score(float(np.sqrt(np.mean(per**2))), {}, list(per))
    return Candidate(name, None, n_params, {}, s, s, [])


def test_folds_cover_every_trial_once():
    for n in (2, 3, 10, 11, 23):
        folds, kind = make_folds(n)
        assert sorted(np.concatenate(folds).tolist()) == list(range(n))
        assert kind == ("leave-one-trial-out" if n <= 10 else "5-fold")
    with pytest.raises(BadInput):
        make_folds(1)


def test_one_lucky_chaotic_trial_does_not_earn_parameters():
    base = _cand("none", [0.010, 0.010, 0.010, 0.040], 0)
    lucky = _cand("x", [0.0101, 0.0100, 0.0102, 0.020])  # pooled RMS much better, but only on one trial
    assert lucky.heldout_rms < (1 - REL_MARGIN) * base.heldout_rms
    assert not beats(lucky, base)
    real = _cand("y", [0.008, 0.0085, 0.008, 0.030])
    assert beats(real, base)
    tiny = _cand("z", [0.0099, 0.0099, 0.0099, 0.0396])  # 1 % better everywhere: inside the margin
    assert not beats(tiny, base)


def test_a_combination_is_named_only_when_every_member_earns():
    base = _cand("none", [0.04, 0.04, 0.04], 0)
    a, b, c = _cand("a", [0.02] * 3), _cand("b", [0.03] * 3), _cand("c", [0.039] * 3)
    d = _cand("d", [0.041] * 3)
    # a pair is tried when at least one member earns alone (a, b): the other may be masked; c with d is not tried
    assert pair_plan([a, b, c, d], base) == [("a", "b"), ("a", "c"), ("a", "d"), ("b", "c"), ("b", "d")]
    by = {(): base, ("a",): a, ("b",): b, ("c",): c}
    ab = _cand("a+b", [0.010] * 3, 2)
    passenger = _cand("a+b", [0.0199] * 3, 2)  # no better than a alone: b rides along
    by[("a", "b")] = ab
    assert every_member_earns(ab, by) and not every_member_earns(passenger, by)
    assert pick([base, a, b, ab]) is ab
    # within the tie margin, fewer parameters wins
    assert pick([base, _cand("a", [0.0100] * 3), _cand("a+b", [0.00995] * 3, 2)]).name == "a"
    # triples: the best pair whose members earned, with each other cause fitted alone added
    assert triple_plan([ab], by) == [("a", "b", "c")]
    assert triple_plan([passenger], by) == []  # no pair earned: no triple


def test_residual_wrap_and_loss():
    r = np.array([0.1, 2 * np.pi + 0.1, -2 * np.pi - 0.1, np.pi - 0.01])
    assert np.allclose(wrap(r, 2 * np.pi), [0.1, 0.1, -0.1, np.pi - 0.01])
    s = 0.03
    small, big = soft_l1(np.array([1e-3]), s)[0], soft_l1(np.array([10.0]), s)[0]
    assert small == pytest.approx(1e-6, rel=1e-3)  # quadratic near zero
    assert big == pytest.approx(2 * s * 10.0, rel=0.01)  # linear far out


def _at(name, theta1, theta2, n_params=1):
    """A candidate with given per-angle held-out RMS (equal sample counts: pooled is their quadratic mean)."""
    s = Score(float(np.sqrt((theta1**2 + theta2**2) / 2)), {"theta1": theta1, "theta2": theta2}, [theta1, theta2])
    return Candidate(name, None, n_params, {}, s, s, [])


def test_search_goes_on_while_a_better_model_could_still_earn():
    from motorlab_analysis.diagnose.adequacy import SEARCH_FACTOR, at_floor, beyond_reach

    noise = {"theta1": 0.010, "theta2": 0.010}
    proxy = _at("viscous_damping", 0.0107, 0.0100, 2)  # at the floor's 1.1 x tolerance, yet 7 % above the noise
    assert at_floor(proxy, noise) and not beyond_reach(proxy, noise)
    assert SEARCH_FACTOR == pytest.approx(1 / (1 - REL_MARGIN))
    assert beyond_reach(_at("x", 0.0103, 0.0099), noise)  # within the earning margin of the noise: nothing can earn


def test_discovered_terms_replace_a_named_proxy_only_when_clearly_better():
    from motorlab_analysis.diagnose.discovery import Discovery
    from motorlab_analysis.diagnose.pipeline import _final_model, _Search

    noise = {"theta1": 0.010, "theta2": 0.010}
    base = _at("none", 0.02, 0.02, 0)
    proxy = _at("viscous_damping", 0.0107, 0.0100, 2)
    drag = _at("quadratic_drag(theta1)", 0.00995, 0.0100)
    assert _final_model(_Search(base, [], proxy, Discovery(drag, ["t"])), noise) == (drag, "discovered")
    # within the tie margin (1 %) of the named model, the named cause stays the verdict
    close = _at("quadratic_drag(theta1)", 0.0106, 0.0100)
    assert _final_model(_Search(base, [], proxy, Discovery(close, ["t"])), noise) == (proxy, "named")
    # no named model at the floor: terms at the floor are the verdict even when barely better
    miss = _at("coulomb_friction", 0.0120, 0.0100, 2)
    assert _final_model(_Search(base, [], miss, Discovery(_at("t", 0.0109, 0.0100), ["t"])), noise)[1] == "discovered"
    # neither reaches the floor: unexplained, the closest model kept
    far = _at("t", 0.0115, 0.0100)
    assert _final_model(_Search(base, [], miss, Discovery(far, ["t"])), noise) == (far, "unexplained")
    # no terms selected: the named model decides alone
    assert _final_model(_Search(base, [], proxy, Discovery(base, [])), noise) == (proxy, "named")


def test_terms_beside_a_named_cause_are_reported_in_the_spec_terms():
    """Discovery that started from a named model: the named part's parameters, the terms as terms;
    terms that re-express another named cause make the whole a compound named cause."""
    from deathstar import terms
    from deathstar.measured import MODEL
    from motorlab_analysis.diagnose.evaluation import Joint
    from motorlab_analysis.diagnose.pipeline import _verdict
    from motorlab_analysis.diagnose.targets import load_extensions

    (ramp,) = load_extensions(["plate_departure"])
    base = MODEL.base_params({}, 0.1)
    s = Score(0.01, {}, [0.01])
    bearing = terms.find("bearing_viscous", "bearing")
    mixed = Candidate("x", Joint([ramp, bearing]), 2, {"departure_time": 0.1, bearing.name: 0.8}, s, s, [])
    assert _verdict(mixed, MODEL, base) == ("discovered", {"departure_time": 0.1}, [(bearing, 0.8)])
    c1, c2 = terms.find("coulomb", "theta1"), terms.find("coulomb", "theta2")
    both = Candidate("y", Joint([ramp, c1, c2]), 3, {"departure_time": 0.1, c1.name: 0.5, c2.name: 0.4}, s, s, [])
    assert _verdict(both, MODEL, base) == ("coulomb_friction+plate_departure", {"departure_time": 0.1, "tau_c1": 0.5, "tau_c2": 0.4}, [])


def _per_angle(name, trials_theta1, trials_theta2, n_params=1):
    t1, t2 = np.asarray(trials_theta1, float), np.asarray(trials_theta2, float)
    by_trial = list(np.sqrt((t1**2 + t2**2) / 2))
    s = Score(float(np.sqrt(np.mean((t1**2 + t2**2) / 2))), {"theta1": float(np.sqrt(np.mean(t1**2))), "theta2": float(np.sqrt(np.mean(t2**2)))},
              by_trial, [{"theta1": a, "theta2": b} for a, b in zip(t1, t2)])
    return Candidate(name, None, n_params, {}, s, s, [])


def test_an_effect_on_one_angle_earns_on_that_angle():
    """A hinge parameter cuts theta2 by 8 % and leaves theta1 alone: pooled over both angles that is
    under 5 %, and on some trials under the margin; on theta2 it earns."""
    ref = _per_angle("coulomb_friction", [0.0100] * 4, [0.0110, 0.0112, 0.0108, 0.0111], 2)
    pair = _per_angle("arm_inertia+coulomb_friction", [0.0100] * 4, [0.0101, 0.0102, 0.0100, 0.0101], 3)
    assert beats(pair, ref)
    # the same cut on theta2 bought with a 5 % loss on theta1 does not earn
    trade = _per_angle("x", [0.0105] * 4, [0.0101, 0.0102, 0.0100, 0.0101], 3)
    assert not beats(trade, ref)
    # a 2 % cut on one angle stays inside the margin
    assert not beats(_per_angle("y", [0.0100] * 4, [0.0108, 0.0110, 0.0106, 0.0109], 3), ref)
