"""The plugin API: what a target, a sensor and a model extension must provide.

A plugin is a class (or, for model extensions, an object) registered under an
entry-point group (see ``motorlab.registry``). The host knows plugins only
through the interfaces in this module. ``motorlab.checks`` holds the
conformance checkers (`check_target`, `check_sensor`) a third party runs on
its own plugin.

Times handed to plugins are seconds (float) on the *trial clock*: 0 at the
start of the trial's motion phase, derived from the session clock by the
scheduler. Sensor events carry integer session-clock nanoseconds.
"""

from __future__ import annotations

import collections
import math
import re
import threading
from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Mapping, Sequence


# ---------------------------------------------------------------------------
# Declared parameters
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Param:
    """One declared parameter of a plugin: the host validates protocols against it.

    ``kind`` is one of "float", "int", "bool", "str", "choice", "path",
    "floats" (a list of numbers), "color" (a "#rrggbb" string). ``low``/``high``
    are inclusive bounds for numbers; ``choices`` the valid values for "choice".
    """

    name: str
    default: Any
    unit: str = ""
    low: float | None = None
    high: float | None = None
    kind: str = "float"
    choices: tuple[Any, ...] = ()
    doc: str = ""

    def describe_valid(self) -> str:
        """Human-readable statement of the valid values, for error messages."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool":
            return "true or false"
        if self.kind == "color":
            return "a #rrggbb colour"
        if self.kind in ("str", "path"):
            return "a string" + (" naming an existing file" if self.kind == "path" else "")
        rng = []
        if self.low is not None:
            rng.append(f">= {self.low:g}")
        if self.high is not None:
            rng.append(f"<= {self.high:g}")
        what = "an integer" if self.kind == "int" else "a finite number"
        if self.kind == "floats":
            what = "a list of finite numbers"
        unit = f" ({self.unit})" if self.unit else ""
        return what + (" " + " and ".join(rng) if rng else "") + unit

    def check(self, value: Any) -> str | None:
        """Return None if ``value`` is valid, else a short reason."""
        k = self.kind
        if k == "bool":
            return None if isinstance(value, bool) else "not a boolean"
        if k in ("str", "path"):
            return None if isinstance(value, str) else "not a string"
        if k == "color":
            return None if isinstance(value, str) and _COLOR_RE.match(value) else "not a #rrggbb colour"
        if k == "choice":
            return None if value in self.choices else "not a valid choice"
        if k == "floats":
            if not isinstance(value, (list, tuple)):
                return "not a list"
            for v in value:
                r = _check_number(v, self.low, self.high, integer=False)
                if r:
                    return r
            return None
        return _check_number(value, self.low, self.high, integer=(k == "int"))

    def coerce(self, value: Any) -> Any:
        """A valid value as its declared kind: 1 for a float is 1.0, 2.0 for an int is 2, a tuple of floats a list."""
        k = self.kind
        if k == "float" and isinstance(value, int) and not isinstance(value, bool):
            return float(value)
        if k == "int" and isinstance(value, float) and math.isfinite(value):
            return int(value)
        if k == "floats" and isinstance(value, (list, tuple)):
            return [float(x) for x in value]
        return value


_COLOR_RE = re.compile(r"^#[0-9a-fA-F]{6}$")


def _check_number(value: Any, low: float | None, high: float | None, integer: bool) -> str | None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return "not a number"
    if integer and not (isinstance(value, int) or float(value).is_integer()):
        return "not an integer"
    if not math.isfinite(value):
        return "not finite"
    if low is not None and value < low:
        return "below the minimum"
    if high is not None and value > high:
        return "above the maximum"
    return None


def defaults(params: Sequence[Param]) -> dict[str, Any]:
    return {p.name: p.default for p in params}


def resolve(params: Sequence[Param], given: Mapping[str, Any], owner: str, what: str = "setting",
            check: bool = True) -> dict[str, Any]:
    """The declared defaults overridden by ``given``, each value coerced to its declared kind.

    The one resolution path: a plugin's ``configure``/``reset``, the protocol's
    planner (``motorlab.protocol.plugins.resolve_values``, which has reported every
    problem with its file:line already and passes ``check=False``) and the tools
    that rebuild a target's parameters. Every unknown name and invalid value is
    reported together in one BadInput naming ``owner`` (e.g. "sensor
    simulated_rig"), the field and what would be valid.
    """
    from .errors import BadInput
    from .registry import did_you_mean

    declared = {p.name: p for p in params}
    problems = []
    unknown = sorted(set(given) - set(declared))
    if unknown:
        hints = [f"{n}{did_you_mean(n, list(declared))}" for n in unknown if did_you_mean(n, list(declared))]
        problems.append(f"unknown {what}(s) {', '.join(unknown)}; valid: {', '.join(declared)}"
                        + (f"; {', '.join(hints)}" if hints else ""))
    merged = {**defaults(params), **{k: v for k, v in given.items() if k in declared}}
    for name, value in merged.items():
        why = declared[name].check(value) if check else None
        if why:
            problems.append(f"{what} {name}={value!r} is {why}; valid: {declared[name].describe_valid()}")
        else:
            merged[name] = declared[name].coerce(value)
    if problems:
        raise BadInput(f"{owner}: " + "; ".join(problems))
    return merged


# ---------------------------------------------------------------------------
# Targets
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class Shape:
    """A hittable element of a target, in projector pixels.

    ``id`` is the element's name ("plate1".."plate5", "activator", ...),
    ``x, y`` its centre, ``radius`` its hit radius.
    """

    id: str
    x: float
    y: float
    radius: float
    active: bool = True


@dataclass(frozen=True)
class HitResult:
    """Result of testing a point against a target at a (possibly past) time."""

    target_id: str | None  # which element was hit, None for a miss
    miss_distance_px: float  # distance to the nearest active element's edge (<= 0 inside)
    nearest_id: str | None  # nearest active element, hit or not
    t: float  # the trial time the test was made against


class Target(ABC):
    """A simulated, reactive target.

    Life cycle per trial: ``reset(params, seed)`` -> ``step(t)`` at each frame
    with increasing trial times -> ``apply_hit`` for resolved hits ->
    ``finished()`` tells when every element is down.
    """

    name: ClassVar[str]
    version: ClassVar[str]
    parameters: ClassVar[tuple[Param, ...]]
    # Message topics the target logs through ``state()`` and their JSON Schemas.
    state_schema: ClassVar[dict[str, Any]] = {"type": "object"}

    @abstractmethod
    def reset(self, params: dict[str, Any], seed: int) -> None:
        """Start a new trial at rest with the given (validated) parameters.

        Implementations call ``super().reset(params, seed)`` first, as in Gymnasium:
        it seeds ``np_random`` with the trial's seed.
        """
        import numpy as np  # here, not at the top: the CLI imports this module at start-up

        self._np_random = np.random.default_rng(int(seed))

    @property
    def np_random(self) -> Any:
        """The target's own generator (numpy.random.Generator), seeded by ``reset`` (Gymnasium's
        ``np_random``): a target draws all its randomness here, so the seed alone fixes a trial."""
        rng = getattr(self, "_np_random", None)
        if rng is None:
            raise RuntimeError(f"{type(self).__name__}.np_random used before reset(params, seed) seeded it")
        return rng

    @abstractmethod
    def step(self, t: float) -> None:
        """Advance the simulation to trial time ``t`` (seconds, non-decreasing)."""

    @abstractmethod
    def state(self) -> dict[str, Any]:
        """A JSON-serialisable snapshot of the current state (logged every step)."""

    @abstractmethod
    def shapes(self, t: float | None = None) -> list[Shape]:
        """Hittable elements in projector pixels, now or at a past trial time."""

    def hit_test(self, x: float, y: float, t: float) -> HitResult:
        """Test a point (projector px) against the target as it was at time ``t``.

        By default: the nearest active circle of ``shapes(t)``, hit when the point
        lies inside it; override for elements that are not circles.
        """
        best_id, best_d = None, math.inf
        for s in self.shapes(t):
            if s.active:
                d = math.hypot(x - s.x, y - s.y) - s.radius
                if d < best_d:
                    best_id, best_d = s.id, d
        return HitResult(best_id if best_d <= 0.0 else None, best_d, best_id, t)

    @abstractmethod
    def apply_hit(self, target_id: str, t: float) -> Mapping[str, Any] | None:
        """Register a hit on ``target_id`` that happened at trial time ``t``.

        The host calls it with the target stepped to the first frame it can
        still change (the latest time given to ``step``): whatever the hit
        sets off can start no earlier than that. A target may return fields
        logged with the hit on ``/hits`` (the Death Star: ``departure_s``,
        when the plate leaves, and ``late_by_s``, how much later than its
        rule wanted because that time had already been shown).

        The host calls ``apply_hit("activator", 0.0)`` when it registers the
        activator hit, before motion: the activator should leave the screen.
        During the activator delay (before any ``step(t > 0)``) the target is
        held in its pose at 0 and hits on its elements are applied with their
        own, negative, trial times.
        """

    @abstractmethod
    def finished(self) -> bool:
        """True when the end condition "all elements down" holds."""

    @abstractmethod
    def render(self, surface: Any, t: float) -> None:
        """Draw the target at time ``t`` on a pygame surface (projector pixels)."""


# ---------------------------------------------------------------------------
# Sensors
# ---------------------------------------------------------------------------


@dataclass
class SensorEvent:
    """One event from a sensor.

    ``kind`` is e.g. "hit", "spot", "frame", "truth", "status". ``t_ns`` is the
    event's time on the session clock (for a hit: its estimated occurrence,
    latency-compensated), ``t_device_ns`` the device's own timestamp when it
    has one, ``t_arrival_ns`` when the host received it.

    ``topic``: an event that has a topic of its own in the log's contract
    (``/lsl/<stream>``: ``motorlab.logging.schemas``) is logged there as
    ``data`` plus ``t_ns``, ``t_arrival_ns`` and ``trial_index`` at the top
    level, instead of on ``/sensor/<name>/<kind>``.
    """

    kind: str
    t_ns: int
    data: dict[str, Any] = field(default_factory=dict)
    t_device_ns: int | None = None
    t_arrival_ns: int | None = None
    topic: str | None = None


class EventBuffer:
    """Events a sensor's own thread produces and ``Sensor.poll`` hands over.

    The thread pushes, the host's frame loop drains; one lock guards the
    queue so no event is lost or handed over twice.
    """

    def __init__(self) -> None:
        self._events: collections.deque[SensorEvent] = collections.deque()
        self._lock = threading.Lock()

    def push(self, *events: SensorEvent) -> None:
        with self._lock:
            self._events.extend(events)

    def drain(self) -> list[SensorEvent]:
        with self._lock:
            out = list(self._events)
            self._events.clear()
        return out


@dataclass
class SensorHealth:
    ok: bool
    reason: str = ""
    last_frame_ns: int | None = None  # session time of the newest frame, for stall detection
    stats: dict[str, Any] = field(default_factory=dict)


@dataclass
class SensorContext:
    """What the host tells a sensor about the rig.

    ``target_view(t_s)`` returns the target's shapes at a trial time; only
    simulated sensors (the synthetic shooter) may use it.
    ``trial_time_s(t_ns)`` converts session ns to trial seconds.
    ``calibration`` is the content (a JSON object) of the calibration file the
    protocol names for this sensor (``sensors[i].calibration``), or None.
    """

    clock: Any  # motorlab.clock.SessionClock
    projector_size: tuple[int, int] = (1280, 720)
    seed: int = 0
    target_view: Any = None
    trial_time_s: Any = None
    calibration: dict[str, Any] | None = None


class Sensor(ABC):
    """A source of timestamped events (hits, spots, frames...).

    Sensors run in their own thread(s) between ``start`` and ``stop``;
    ``poll`` is called from the main loop and must not block.
    """

    name: ClassVar[str]
    version: ClassVar[str]
    settings: ClassVar[tuple[Param, ...]]

    @abstractmethod
    def configure(self, settings: dict[str, Any], context: SensorContext) -> None: ...

    @abstractmethod
    def start(self) -> None: ...

    @abstractmethod
    def stop(self) -> None: ...

    @abstractmethod
    def poll(self) -> list[SensorEvent]:
        """Events since the last poll, oldest first. Never blocks."""

    @abstractmethod
    def health(self) -> SensorHealth: ...

    def begin_trial(self, trial_index: int, t0_ns: int) -> None:  # optional hook
        """Called when a trial's motion phase starts at session time ``t0_ns``."""

    def end_trial(self) -> None:  # optional hook
        """Called when a trial ends."""


# ---------------------------------------------------------------------------
# Model extensions (causes of model/data mismatch that `platform diagnose` can name)
# ---------------------------------------------------------------------------


@dataclass(frozen=True)
class ModelExtension:
    """A named, parameterised change to a target's model.

    ``apply(base, values)`` returns the target's model parameters with the
    extension's parameter ``values`` (by name) applied; for the Death Star,
    ``base`` and the result are ``deathstar.dynamics.StarParams``. Each
    ``Param`` gives bounds (``low``/``high``) and a starting value
    (``default``) for fitting. The generic fitting machinery knows no target
    by name: it asks the extension's ``target`` for how to simulate a trial.
    """

    name: str
    target: str
    parameters: tuple[Param, ...]
    description: str
    apply: Any  # Callable[[base, dict[str, float]], base]
    version: str = "1"


# ---------------------------------------------------------------------------
# Measured-trial model (what `platform diagnose` simulates recorded trials with)
# ---------------------------------------------------------------------------


class MeasuredModel(ABC):
    """A target's model of recorded trials, found as the object ``MODEL`` of the module
    ``<target's top-level package>.measured`` (the Death Star's: ``deathstar.measured.MODEL``).

    Rows pair one trial with one parameter set, so a whole fit iteration is one
    vectorised call; ``base_params`` builds a row's parameters from a dataset's
    nominal values, and model extensions change them (``ModelExtension.apply``).
    """

    outputs: ClassVar[tuple[str, ...]]  # names of the measured quantities, e.g. ("theta1", "theta2")
    periods: ClassVar[tuple[float | None, ...]]  # per output: residuals compared modulo this (None: not periodic)
    parameter_names: ClassVar[tuple[str, ...]]  # what a dataset's ``parameters`` block may set

    @abstractmethod
    def base_params(self, nominal: Mapping[str, float], shot_to_departure_s: float, where: str = "dataset.yaml") -> Any:
        """Parameters of one row from nominal values (BadInput naming ``where`` for unknown names)."""

    @abstractmethod
    def simulate(self, shots: Sequence[Sequence[tuple[float, int]]], params: Sequence[Any], t_out: Any,
                 method: str = "rk4", dt: float | None = None) -> Any:
        """Row i: trial ``shots[i]`` under ``params[i]``, sampled at ``t_out`` -> (N, M, len(outputs)); NaN rows
        where an integration blows up."""


def missing_members(obj: Any, interface: type) -> list[str]:
    """Names an interface declares (annotated attributes, abstract methods) that ``obj`` lacks."""
    declared = [n for n in getattr(interface, "__annotations__", {}) if not n.startswith("_")]
    declared += sorted(getattr(interface, "__abstractmethods__", ()))
    return [n for n in declared if not hasattr(obj, n)]


# Re-exported here, beside the other plugin interfaces (defined in its own module, which builds on Sensor).
from .sensor_thread import ThreadedSensor  # noqa: E402, F401
