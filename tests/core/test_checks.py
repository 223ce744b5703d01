"""check_target / check_sensor pass on conforming plugins and name the plugin and problem otherwise."""

from __future__ import annotations

import math
import subprocess
import time

import pytest

from motorlab.api import Param, SensorEvent, SensorHealth
from motorlab.checks import PluginCheckError, check_sensor, check_target
from motorlab.testing import ScriptedHitSensor


def test_example_plugin_is_installed_and_listed(example_plugin, platform_cmd):
    r = subprocess.run(platform_cmd + ["plugins"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0
    line = next(l for l in r.stdout.splitlines() if " swinging_plate " in l)
    assert line.split()[0] == "target" and "motorlab-swinging-plate" in line


def test_example_plugin_passes_check_target(example_plugin):
    from motorlab import registry

    cls = registry.load("target", "swinging_plate")
    rep = check_target(cls)
    assert rep.plugin == "swinging_plate" and len(rep.passed) >= 6 and not rep.warnings


def test_plugins_refuse_unknown_and_invalid_settings_naming_the_field(example_plugin):
    from swinging_plate.target import SwingingPlate

    from motorlab.clock import SessionClock
    from motorlab.api import SensorContext
    from motorlab.errors import BadInput

    ctx = SensorContext(clock=SessionClock())
    with pytest.raises(BadInput, match=r"sensor scripted_hits: unknown setting\(s\) latncy_s; valid: activator_after_s"):
        ScriptedHitSensor().configure({"latncy_s": 0.1}, ctx)
    with pytest.raises(BadInput, match=r"setting latency_s=-1 is below the minimum; valid: a finite number >= 0"):
        ScriptedHitSensor().configure({"latency_s": -1}, ctx)
    with pytest.raises(BadInput, match=r"target swinging_plate: parameter amplitude_deg=90 is above the maximum"):
        SwingingPlate().reset({"amplitude_deg": 90}, seed=0)
    plate = SwingingPlate()
    plate.reset({"amplitude_deg": 30}, seed=0)  # valid values still go through, defaults fill the rest
    assert abs(abs(plate.state()["theta"]) - math.radians(30)) < 1e-12


def _subclass(**overrides):
    from swinging_plate.target import SwingingPlate

    return type("Broken", (SwingingPlate,), {"name": "broken_plate", **overrides})


def _nan_state(self):
    return {"theta": math.nan, "omega": 0.0, "down": False}


def _no_history(self, t=None):
    return type(self).__mro__[1].shapes(self, None)  # ignores t: always the present


_counter = iter(range(10**9))


def _random_state(self):
    return {"theta": float(next(_counter)), "omega": 0.0, "down": False}


def _never_finished(self):
    return False


@pytest.mark.parametrize(
    "overrides, message",
    [
        ({"state": _nan_state}, "NaN"),
        ({"shapes": _no_history}, "past-time queries"),
        ({"state": _random_state}, "not deterministic"),
        ({"finished": _never_finished}, "finished()"),
        ({"parameters": (Param("length_m", 50.0, "m", 0.1, 5.0),)}, "default of 'length_m'"),
        ({"parameters": (Param("x", 1.0), Param("x", 2.0))}, "declared twice"),
    ],
)
def test_check_target_names_the_plugin_and_the_problem(example_plugin, overrides, message):
    with pytest.raises(PluginCheckError) as exc:
        check_target(_subclass(**overrides))
    assert "'broken_plate'" in str(exc.value) and message in str(exc.value)


def test_scripted_sensor_passes_check_sensor():
    rep = check_sensor(ScriptedHitSensor, seconds=0.6)
    assert "health().last_frame_ns advances while running" in rep.passed


class _BadClockSensor(ScriptedHitSensor):
    name = "bad_clock"

    def poll(self):
        return [SensorEvent("spot", time.perf_counter_ns(), {})]  # raw perf_counter, not the session clock


class _BlockingSensor(ScriptedHitSensor):
    name = "blocking"

    def poll(self):
        time.sleep(0.02)
        return []


class _StuckSensor(ScriptedHitSensor):
    name = "stuck"

    def health(self):
        return SensorHealth(ok=True, last_frame_ns=0)


@pytest.mark.parametrize("cls, message", [(_BadClockSensor, "session clock"), (_BlockingSensor, "must not block"), (_StuckSensor, "never advanced")])
def test_check_sensor_names_the_plugin_and_the_problem(cls, message):
    with pytest.raises(PluginCheckError) as exc:
        check_sensor(cls, seconds=0.6)
    assert repr(cls.name) in str(exc.value) and message in str(exc.value)


def _installed_targets():
    from motorlab import registry

    return sorted(registry.available("target"))


@pytest.mark.parametrize("name", _installed_targets())
def test_every_installed_target_passes_check_target(name, example_plugin):
    """Like dm_control's per-task tests: each registered target must honour the API the runtime relies on."""
    from motorlab import registry

    rep = check_target(registry.load("target", name), seconds=1.0)
    assert rep.plugin == name and rep.passed
