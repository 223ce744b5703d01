"""What the Target base class gives every target: a hit test from shapes() and a generator seeded
by reset (Gymnasium's np_random); and the one parameter resolution (motorlab.api.resolve)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from motorlab.api import Param, Shape, Target, resolve
from motorlab.errors import BadInput


class Dots(Target):
    """Two fixed circles and one inactive one; the second's centre drawn from np_random."""

    name = "dots"
    version = "1"
    parameters = ()

    def reset(self, params, seed):
        super().reset(params, seed)
        self.jitter = float(self.np_random.uniform(-5, 5))

    def step(self, t):
        pass

    def state(self):
        return {"jitter": self.jitter}

    def shapes(self, t=None):
        return [Shape("a", 100.0, 100.0, 10.0), Shape("b", 200.0 + self.jitter, 100.0, 20.0),
                Shape("gone", 100.0, 100.0, 50.0, active=False)]

    def apply_hit(self, target_id, t):
        return None

    def finished(self):
        return False

    def render(self, surface, t):
        pass


def test_default_hit_test_is_the_nearest_active_circle():
    d = Dots()
    d.reset({}, 1)
    bx = 200.0 + d.jitter
    inside_a = d.hit_test(102.0, 100.0, 0.0)  # inside the inactive big circle too: it does not count
    assert (inside_a.target_id, inside_a.nearest_id) == ("a", "a") and inside_a.miss_distance_px == pytest.approx(2.0 - 10.0)
    between = d.hit_test(bx - 25.0, 100.0, 0.0)  # outside both: 5 px from b's edge, further from a's
    assert between.target_id is None and between.nearest_id == "b" and between.miss_distance_px == pytest.approx(5.0)
    far = d.hit_test(bx, 300.0, 0.0)
    assert far.nearest_id == "b" and far.miss_distance_px == pytest.approx(200.0 - 20.0)


def test_no_active_shape_is_a_miss_at_infinity():
    class Empty(Dots):
        def shapes(self, t=None):
            return [Shape("x", 0.0, 0.0, 5.0, active=False)]

    e = Empty()
    e.reset({}, 0)
    r = e.hit_test(0.0, 0.0, 0.5)
    assert r.target_id is None and r.nearest_id is None and math.isinf(r.miss_distance_px) and r.t == 0.5


def test_np_random_is_seeded_by_reset():
    a, b = Dots(), Dots()
    a.reset({}, 7)
    first = a.jitter
    a.reset({}, 8)
    b.reset({}, 7)
    assert b.jitter == first and a.jitter != first
    assert first == np.random.default_rng(7).uniform(-5, 5)  # the seed itself, nothing else


def test_np_random_before_reset_is_refused():
    class Lazy(Dots):
        def __init__(self):
            self.np_random.random()

    with pytest.raises(RuntimeError, match="Lazy.np_random used before reset"):
        Lazy()


PARAMS = (Param("rate", 1.0, "Hz", 0.0, 10.0), Param("count", 2, kind="int", low=0), Param("xs", [0.5], kind="floats"),
          Param("colour", "#000000", kind="color"))


def test_resolve_coerces_to_the_declared_kind():
    out = resolve(PARAMS, {"rate": 3, "count": 4.0, "xs": (1, 2)}, "sensor demo")
    assert out == {"rate": 3.0, "count": 4, "xs": [1.0, 2.0], "colour": "#000000"}
    assert type(out["rate"]) is float and type(out["count"]) is int


def test_resolve_reports_every_problem_at_once():
    with pytest.raises(BadInput) as exc:
        resolve(PARAMS, {"rat": 1.0, "count": 1.5, "colour": "black"}, "sensor demo")
    msg = str(exc.value)
    assert msg.startswith("sensor demo: unknown setting(s) rat; valid: rate, count, xs, colour; rat (did you mean 'rate'?)")
    assert "setting count=1.5 is not an integer" in msg and "setting colour='black' is not a #rrggbb colour" in msg


def test_protocol_values_resolve_through_the_same_path():
    from motorlab.protocol.plugins import Declared, resolve_values

    decl = Declared("sensor", "demo", None, {p.name: p for p in PARAMS})
    assert resolve_values(decl, {"rate": 2}, {"count": 3.0}) == {"rate": 2.0, "count": 3, "xs": [0.5], "colour": "#000000"}
