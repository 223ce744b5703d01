"""Conformance checks a plugin author runs on their own plugin (cf. Gymnasium's ``check_env``).

    from motorlab.checks import check_target, check_sensor
    check_target(MyTarget)            # or an instance: check_target(MyTarget())
    check_sensor(MySensor, seconds=1)

Each is a set of small named checks (``TARGET_CHECKS``, ``SENSOR_CHECKS``)
that all run and report together: the returned ``CheckReport`` says what
passed, with warnings; when any check fails, ``PluginCheckError`` names the
plugin and lists every failed check (``.report`` holds them all). The checks
exercise the plugin the way the runtime does: reset with declared defaults,
step at 60 Hz, query shapes and hits at past times, apply hits, render to a
pygame surface; for sensors, configure/start/poll/stop on a session clock.
"""

from .runner import CheckFailed, CheckReport, PluginCheckError
from .sensor import SENSOR_CHECKS, check_sensor
from .target import TARGET_CHECKS, check_target

__all__ = ["CheckFailed", "CheckReport", "PluginCheckError", "SENSOR_CHECKS", "TARGET_CHECKS", "check_sensor", "check_target"]
