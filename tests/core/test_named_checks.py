"""Each named conformance check fails on a plugin broken in its way, all failures are reported
together, an instance is checked as itself, the checks leave os.environ as they found it, and a
plugin that lacks part of its interface is refused when it is loaded, naming it and what is missing."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import threading
from importlib.metadata import EntryPoint

import pytest

from motorlab import registry
from motorlab.api import HitResult, Param, SensorEvent
from motorlab.checks import SENSOR_CHECKS, TARGET_CHECKS, PluginCheckError, check_sensor, check_target
from motorlab.errors import PluginError
from motorlab.testing import ScriptedHitSensor


def _plate(**overrides):
    from swinging_plate.target import SwingingPlate

    return type("Broken", (SwingingPlate,), {"name": "broken_plate", **overrides})


def _needs_an_argument(self, size):
    super(type(self), self).__init__()


def _keeps_last_trials_hit(self, params, seed):
    down = getattr(self, "_down_at", None)
    type(self).__mro__[1].reset(self, params, seed)
    self._down_at = down  # the bug: reset forgets to clear what the last trial knocked down


_noise = iter(range(10**9))


def _unseeded_step(self, t):
    type(self).__mro__[1].step(self, t)
    self._omega += next(_noise) * 1e-9  # as if drawn from an unseeded generator


def _nan_state(self):
    return {"theta": math.nan, "omega": 0.0, "down": False}


def _no_history(self, t=None):
    return type(self).__mro__[1].shapes(self, None)  # ignores t: always the present


def _negative_radius(self, t=None):
    from motorlab.api import Shape

    return [Shape(s.id, s.x, s.y, -s.radius, s.active) for s in type(self).__mro__[1].shapes(self, t)]


def _always_miss(self, x, y, t):
    return HitResult(None, math.inf, None, t)


def _render_fails(self, surface, t):
    raise RuntimeError("no font")


BROKEN_TARGETS = {
    "declaration": {"version": ""},
    "params": {"parameters": (Param("x", 1.0), Param("x", 2.0))},
    "construct": {"__init__": _needs_an_argument},
    "state": {"state": _nan_state},
    "seed_determinism": {"reset": _keeps_last_trials_hit},
    "step_determinism": {"step": _unseeded_step},
    "state_schema": {"state_schema": {"type": "object", "required": ["phase"]}},
    "shapes": {"shapes": _negative_radius},
    "history": {"shapes": _no_history},
    "hit_test": {"hit_test": _always_miss},
    "finish": {"finished": lambda self: False},
    "render": {"render": _render_fails},
}


def test_every_named_target_check_has_a_broken_case():
    assert set(BROKEN_TARGETS) == {c.name for c in TARGET_CHECKS}


@pytest.mark.parametrize("check", sorted(BROKEN_TARGETS))
def test_each_target_check_fails_on_its_broken_plugin(example_plugin, check):
    rep = check_target(_plate(**BROKEN_TARGETS[check]), seconds=1.0, raise_on_failure=False)
    assert rep.status[check] == "failed", rep.summary()
    with pytest.raises(PluginCheckError) as exc:
        check_target(_plate(**BROKEN_TARGETS[check]), seconds=1.0)
    assert f"[{check}]" in str(exc.value) and "'broken_plate'" in str(exc.value)


def test_seed_determinism_alone_catches_a_reset_that_leaks(example_plugin):
    rep = check_target(_plate(reset=_keeps_last_trials_hit), seconds=1.0, raise_on_failure=False)
    assert [name for name, _ in rep.failures] == ["seed_determinism"]
    assert "reset must clear everything" in rep.failures[0][1]


def test_all_target_failures_reported_together(example_plugin):
    broken = _plate(state=_nan_state, hit_test=_always_miss, render=_render_fails)
    with pytest.raises(PluginCheckError) as exc:
        check_target(broken, seconds=1.0)
    rep = exc.value.report
    assert {"state", "hit_test", "render"} <= {name for name, _ in rep.failures}
    for name in ("state", "hit_test", "render"):
        assert f"[{name}]" in str(exc.value)
    assert rep.status["history"] == "passed" and rep.status["shapes"] == "passed"  # the rest still ran


def test_unconstructible_target_skips_what_needs_an_instance(example_plugin):
    rep = check_target(_plate(__init__=_needs_an_argument), raise_on_failure=False)
    assert rep.status["construct"] == "failed" and rep.status["render"] == "skipped"
    assert ("render", "needs construct") in rep.skipped


def test_an_instance_is_checked_as_itself(example_plugin):
    from swinging_plate.target import SwingingPlate

    built = []

    class CountingPlate(SwingingPlate):
        def __init__(self):
            built.append(self)
            super().__init__()

    inst = CountingPlate()
    rep = check_target(inst, seconds=1.0)
    assert rep.status and all(v == "passed" for v in rep.status.values())
    assert built == [inst]  # no other instance was made


def test_check_target_leaves_os_environ_as_found(example_plugin, monkeypatch):
    monkeypatch.delenv("PYGAME_HIDE_SUPPORT_PROMPT", raising=False)
    monkeypatch.delenv("SDL_VIDEODRIVER", raising=False)
    before = dict(os.environ)
    check_target(_plate(), seconds=0.5)
    assert dict(os.environ) == before


def test_check_target_prints_no_pygame_banner(example_plugin):
    env = {k: v for k, v in os.environ.items() if k not in ("PYGAME_HIDE_SUPPORT_PROMPT", "SDL_VIDEODRIVER")}
    code = ("import os; from motorlab.checks import check_target; from swinging_plate.target import SwingingPlate; "
            "check_target(SwingingPlate, seconds=0.5); print('env', os.environ.get('SDL_VIDEODRIVER'))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    assert "pygame" not in r.stdout.lower() and r.stdout.strip() == "env None"


# -- sensors --------------------------------------------------------------------------------------

class _Sensor(ScriptedHitSensor):
    name = "broken_sensor"


def _sensor(**overrides):
    return type("BrokenSensor", (_Sensor,), overrides)


def _start_fails(self):
    raise OSError("no camera")


def _poll_tuple(self):
    return tuple(ScriptedHitSensor.poll(self))


def _poll_raw_clock(self):
    import time

    return [SensorEvent("spot", time.perf_counter_ns(), {})]


def _poll_backwards(self):
    self._first_ns = getattr(self, "_first_ns", None) or self._ctx.clock.now_ns()
    self._polled = getattr(self, "_polled", 0) + 1
    return [SensorEvent("spot", self._first_ns - 1000 * self._polled, {})]  # each one older than the last


def _poll_unloggable(self):
    return [SensorEvent("spot", self._ctx.clock.now_ns(), {"value": math.nan})]


def _poll_blocks(self):
    import time

    time.sleep(0.02)
    return []


def _health_dict(self):
    return {"ok": True}


def _stop_late(self):
    threading.Timer(0.5, ScriptedHitSensor.stop, (self,)).start()  # the thread outlives stop()


def _stuck_health(self):
    from motorlab.api import SensorHealth

    return SensorHealth(ok=True, last_frame_ns=0)


BROKEN_SENSORS = {
    "declaration": {"version": None},
    "settings": {"settings": (Param("rate_hz", -1.0, "Hz", 0.0, 10.0),)},
    "session": {"start": _start_fails},
    "events": {"poll": _poll_tuple},
    "timestamps": {"poll": _poll_raw_clock},
    "order": {"poll": _poll_backwards},
    "event_data": {"poll": _poll_unloggable},
    "poll_nonblocking": {"poll": _poll_blocks},
    "health": {"health": _health_dict},
    "stop": {"stop": _stop_late},
    "stall_detection": {"health": _stuck_health},
}


def test_every_named_sensor_check_has_a_broken_case():
    assert set(BROKEN_SENSORS) == {c.name for c in SENSOR_CHECKS}


@pytest.mark.parametrize("check", sorted(BROKEN_SENSORS))
def test_each_sensor_check_fails_on_its_broken_plugin(check):
    with pytest.raises(PluginCheckError) as exc:
        check_sensor(_sensor(**BROKEN_SENSORS[check]), seconds=0.6)
    assert exc.value.report.status[check] == "failed", str(exc.value)
    assert f"[{check}]" in str(exc.value) and "'broken_sensor'" in str(exc.value)


def test_all_sensor_failures_reported_together():
    with pytest.raises(PluginCheckError) as exc:
        check_sensor(_sensor(poll=_poll_raw_clock, health=_stuck_health), seconds=0.6)
    failed = {name for name, _ in exc.value.report.failures}
    assert {"timestamps", "stall_detection"} <= failed
    assert exc.value.report.status["stop"] == "passed"


def test_a_sensor_instance_is_checked_as_itself():
    inst = _Sensor()
    rep = check_sensor(inst, seconds=0.6)
    assert inst._s and "health().last_frame_ns advances while running" in rep.passed  # configured: the one given


# -- the declared interface, at load time ----------------------------------------------------------

class SensorAsTarget(ScriptedHitSensor):  # a sensor registered as a target
    name = "wrong_kind"


class Partial:  # duck-typed, most of the interface missing
    name = "partial"
    version = "1"
    settings = ()

    def poll(self):
        return []


def _registered(monkeypatch, group: str, name: str, attr: str):
    ep = EntryPoint(name=name, value=f"{__name__}:{attr}", group=group)
    real = registry.entry_points
    monkeypatch.setattr(registry, "entry_points", lambda group=None: [ep] if group == ep.group else real(group=group))


@pytest.mark.parametrize("kind, group, attr, expected", [
    ("target", "motorlab.targets", "SensorAsTarget", r"does not subclass motorlab.api.Target; missing parameters"),
    ("sensor", "motorlab.sensors", "Partial", r"does not subclass motorlab.api.Sensor; missing configure, health, start, stop"),
    ("sensor", "motorlab.sensors", "_poll_tuple", r"is not a class"),
    ("model_extension", "motorlab.model_extensions", "Partial", r"missing target, parameters, description, apply"),
])
def test_load_refuses_a_plugin_lacking_its_interface(monkeypatch, kind, group, attr, expected):
    _registered(monkeypatch, group, "shoddy", attr)
    with pytest.raises(PluginError, match=rf"{kind.replace('_', ' ')} plugin 'shoddy' \({__name__}:{attr}\) does not provide "
                                          rf"the {kind.replace('_', ' ')} interface: .*{expected}"):
        registry.load(kind, "shoddy")


def test_load_accepts_every_installed_plugin():
    # In a fresh interpreter: what the entry points load, not what other tests imported already.
    code = ("from motorlab import registry\n"
            "for kind in ('target', 'sensor', 'model_extension'):\n"
            "    for name in registry.available(kind):\n"
            "        registry.load(kind, name); print(kind, name)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    assert {"target deathstar", "sensor simulated_rig", "model_extension coulomb_friction"} <= set(r.stdout.splitlines())
