"""The Death Star as a real-time target plugin (``motorlab.targets: deathstar``).

Physics: :mod:`deathstar.dynamics` (the one EOM), stepped by
:class:`deathstar.live.LiveStar` on the same grid as offline simulation, so
a recorded trial can be re-simulated exactly from its logged departures.
Geometry: world metres (hinge pivot at the origin, y up) map to projector
pixels by ``px = origin + px_per_m * (x, -y)``. Drawing: :mod:`deathstar.render`.

Trial time (from the host): 0 is the start of motion, i.e. the activator hit
plus the activator delay. Before motion the star is held still (hanging, or
raised by ``initial_hinge_deg`` and released at 0); the ``activator``
element is hittable only until the host registers its hit. A hit on a plate
at time t_hit makes that plate leave the star at ``t_hit +
shot_to_departure_s`` (at 0 if that is earlier: a plate shot during the
activator delay leaves the held star, which is released without it): in a
laser simulator the camera sees the hit ~0.1 s late, which is about the
physical shot-to-departure delay, so the departure is usually still in the
future when the hit arrives. When it is not (a slow camera, a long queue),
the plate leaves at ``max(t_hit + delay, now)``, with ``now`` the first
display frame not yet shown when the hit arrived (the host steps the target
there before applying the hit); ``apply_hit`` returns ``departure_s`` and
``late_by_s`` (0 when ``t_hit + delay`` wins), logged with the hit on
``/hits`` (``late_departures`` keeps the late ones).
With ``activator: false`` the paper's own simulator is reproduced: the
colored plate 4 is the activator, the host starts the trial on it, and it
leaves the star at t = 0 (the measured-data convention).
"""

from __future__ import annotations

import logging
import math
from typing import Any

import numpy as np

from motorlab.api import HitResult, Param, Shape, Target, resolve

from . import dynamics
from .live import LiveStar

log = logging.getLogger(__name__)

PLATE_IDS = tuple(f"plate{i}" for i in range(1, dynamics.N_PLATES + 1))
ACTIVATOR_ID = "activator"
COLORED_PLATE = 4  # bottom right at rest; the 3-Gun rule engages it first

_T1 = dynamics.TABLE1
PARAMETERS: tuple[Param, ...] = (
    # Physics (paper Table 1, SI units) and the shot-to-departure delay.
    Param("L1", _T1["L1"], "m", 0.05, 5.0, doc="star arm length (centre to plate)"),
    Param("L2", _T1["L2"], "m", 0.05, 5.0, doc="hinge arm length (pivot to star centre)"),
    Param("b1", _T1["b1"], "N m s", 0.0, 100.0, doc="star bearing viscous damping"),
    Param("b2", _T1["b2"], "N m s", 0.0, 100.0, doc="hinge bearing viscous damping (the hinge sees b1 + b2, paper Eq. 3)"),
    Param("m_st", _T1["m_st"], "kg", 0.1, 1000.0, doc="star mass"),
    Param("m_plate", _T1["m_plate"], "kg", 0.0, 100.0, doc="mass of each plate"),
    Param("J_st", _T1["J_st"], "kg m^2", 0.0, 100.0, doc="star rotational inertia about its centre"),
    Param("g", _T1["g"], "m/s^2", 0.0, 30.0, doc="gravitational acceleration"),
    Param("shot_to_departure_s", _T1["shot_to_departure_s"], "s", 0.0, 2.0, doc="delay from a plate's hit to its leaving the star"),
    # Named model extensions (docs/spec/measured-data.md); 0 = the paper's model.
    Param("tau_c1", 0.0, "N m", 0.0, 50.0, doc="Coulomb friction, star bearing"),
    Param("tau_c2", 0.0, "N m", 0.0, 50.0, doc="Coulomb friction, hinge bearing"),
    Param("arm_mass", 0.0, "kg", 0.0, 100.0, doc="hinge arm as a uniform rod of this mass"),
    Param("departure_time", 0.0, "s", 0.0, 2.0, doc="a plate's mass ramps to 0 over this time (0 = instantly)"),
    # Library terms `platform diagnose` may discover (docs/spec/measured-data.md); 0 = the paper's model.
    Param("drag1", 0.0, "N m s^2", 0.0, 50.0, doc="quadratic drag on the star angle: Q1 -= c theta1' |theta1'|"),
    Param("drag2", 0.0, "N m s^2", 0.0, 50.0, doc="quadratic drag on the hinge angle: Q2 -= c theta2' |theta2'|"),
    Param("bearing_b", 0.0, "N m s", 0.0, 100.0, doc="star bearing, viscous in w = theta1' - theta2' (Q1 -= c w, Q2 += c w)"),
    Param("bearing_tau_c", 0.0, "N m", 0.0, 50.0, doc="star bearing, Coulomb in w: c tanh(w / 0.01)"),
    Param("bearing_drag", 0.0, "N m s^2", 0.0, 50.0, doc="star bearing, quadratic in w: c w |w|"),
    # Start pose and integration.
    Param("initial_hinge_deg", 0.0, "deg", -80.0, 80.0, doc="hinge arm released this far from hanging (positive: star to the right)"),
    Param("initial_star_deg", 0.0, "deg", -180.0, 180.0, doc="star angle theta1 at the start"),
    Param("integrator", dynamics.DEFAULT_INTEGRATOR, kind="choice", choices=tuple(sorted(dynamics.METHOD_CODES)), doc="rk4, or heun (paper Eq. 17)"),
    Param("dt_s", 0.0, "s", 0.0, 0.1, doc="integration step; 0 = the method's default (rk4 1/240 s, heun 1/60 s)"),
    Param("history_s", 5.0, "s", 0.5, 60.0, doc="how far back hits can be tested against the past"),
    # Geometry in projector pixels.
    Param("plate_radius_m", 0.10, "m", 0.01, 1.0, doc="hit radius of a plate"),
    Param("px_per_m", 300.0, "px/m", 1.0, 10000.0, doc="world-to-projector scale"),
    Param("origin_x_px", 640.0, "px", -100000.0, 100000.0, doc="projector x of the hinge pivot"),
    Param("origin_y_px", 120.0, "px", -100000.0, 100000.0, doc="projector y of the hinge pivot (y grows downwards)"),
    Param("activator", True, kind="bool", doc="show a separate activator target; false: the colored plate 4 starts the trial"),
    Param("activator_x_px", 1100.0, "px", -100000.0, 100000.0, doc="activator centre x"),
    Param("activator_y_px", 560.0, "px", -100000.0, 100000.0, doc="activator centre y"),
    Param("activator_radius_px", 40.0, "px", 1.0, 10000.0, doc="activator hit radius"),
    # Protocol rule.
    Param("require_plate4_first", False, kind="bool", doc="3-Gun rule: the other plates can be hit only after the colored plate 4"),
    # Display.
    Param("show_reset_target", True, kind="bool", doc="draw the reset target beside the elapsed time (drawn only, never hit-tested)"),
    Param("color_background", "#000000", kind="color", doc="#rrggbb"),
    Param("color_star", "#b4b4b4", kind="color", doc="#rrggbb, star arms, hub and hinge arm"),
    Param("color_plate", "#ffffff", kind="color", doc="#rrggbb"),
    Param("color_plate4", "#ff7a00", kind="color", doc="#rrggbb, the colored plate 4"),
    Param("color_activator", "#ffd400", kind="color", doc="#rrggbb"),
    Param("color_text", "#ffffff", kind="color", doc="#rrggbb, elapsed time and reset target"),
)
_BY_NAME = {p.name: p for p in PARAMETERS}
_PHYSICS = tuple(n for n in dynamics.StarParams.names())


def _hex_to_rgb(value: str) -> tuple[int, int, int]:
    return int(value[1:3], 16), int(value[3:5], 16), int(value[5:7], 16)


def resolve_params(params: dict[str, Any] | None) -> dict[str, Any]:
    """Defaults overridden by ``params`` (``motorlab.api.resolve``); every error names the field and what is valid."""
    return resolve(PARAMETERS, params or {}, "target deathstar", "parameter")


class DeathStarTarget(Target):
    name = "deathstar"
    version = "1.0.0"
    parameters = PARAMETERS
    state_schema = {
        "type": "object",
        "properties": {
            "t": {"type": "number", "description": "trial time, s"},
            "theta1": {"type": "number", "description": "star angle from vertical, rad"},
            "omega1": {"type": "number", "description": "d theta1/dt, rad/s"},
            "theta2": {"type": "number", "description": "hinge angle from the left-pointing horizontal, rad (rest pi/2)"},
            "omega2": {"type": "number", "description": "d theta2/dt, rad/s"},
            "masses": {"type": "array", "items": {"type": "number"}, "minItems": 5, "maxItems": 5, "description": "plate masses, kg"},
            "plates_down": {"type": "array", "items": {"type": "integer"}, "description": "plates (1..5) that have left the star"},
            "plates_hit": {"type": "array", "items": {"type": "integer"}, "description": "plates (1..5) hit so far"},
            "departures": {"type": "array", "items": {"type": ["number", "null"]}, "description": "departure start time of each plate, s (null: still on)"},
            "moving": {"type": "boolean", "description": "motion phase started"},
        },
        "required": ["t", "theta1", "omega1", "theta2", "omega2", "masses", "plates_down"],
    }

    def __init__(self) -> None:
        self.reset({}, 0)

    # -- life cycle ------------------------------------------------------------
    def reset(self, params: dict[str, Any], seed: int) -> None:
        # np_random is seeded but nothing draws from it: the Death Star's model is deterministic (the
        # paper's EOM); a session's randomness is the shooter's and the camera's, in the sensors.
        super().reset(params, seed)
        self.p = resolve_params(params)
        self.seed = int(seed)
        self.star_params = dynamics.StarParams(**{k: float(self.p[k]) for k in _PHYSICS})
        x0 = dynamics.start_state(self.p["initial_star_deg"], self.p["initial_hinge_deg"])
        dt = float(self.p["dt_s"]) or None
        self.live = LiveStar(self.star_params, x0=x0, method=self.p["integrator"], dt=dt, history_s=float(self.p["history_s"]))
        self.hit_times: dict[int, float] = {}
        self.late_departures: list[dict[str, float]] = []
        self.moving = False
        self.activator_down = False  # the host registered the activator hit: it leaves the screen
        self.colors = {k: _hex_to_rgb(v) for k, v in self.p.items() if k.startswith("color_")}
        if not self.p["activator"]:
            # The paper's simulator: the colored plate is the activator and leaves at t = 0.
            self.hit_times[COLORED_PLATE] = 0.0
            self.live.schedule_departure(COLORED_PLATE, 0.0)

    def step(self, t: float) -> None:
        t = max(0.0, float(t))
        if t > 0.0:
            self.moving = True
        self.live.advance(t)

    def apply_hit(self, target_id: str, t: float) -> dict[str, Any] | None:
        """The plate leaves at max(t + shot_to_departure_s, now); returns when, and how late.

        ``now`` is the latest time stepped: the host steps the target to the
        first display frame not yet shown when the hit arrived (or the
        earliest it can still change) before applying it.
        """
        if target_id == ACTIVATOR_ID:
            self.activator_down = True  # the host starts the motion phase; nothing moves before it
            return None
        if target_id not in PLATE_IDS:
            raise ValueError(f"deathstar: unknown element {target_id!r}; valid: {[ACTIVATOR_ID, *PLATE_IDS]}")
        plate = PLATE_IDS.index(target_id) + 1
        if plate in self.hit_times:
            return None
        if self.p["require_plate4_first"] and plate != COLORED_PLATE and COLORED_PLATE not in self.hit_times:
            log.warning("deathstar: hit on %s at t=%.4f ignored: plate 4 must be engaged first", target_id, t)
            return None
        t = float(t)
        self.hit_times[plate] = t
        # A plate shot while the star is still held (t < 0, the activator delay) leaves the
        # held star; a star that cannot move before 0 sees any departure <= 0 as one at 0.
        wanted = max(t + float(self.p["shot_to_departure_s"]), 0.0)
        applied = self.live.schedule_departure(plate, wanted)
        late_by = max(applied - wanted, 0.0)
        if late_by > 1e-12:
            self.late_departures.append({"plate": plate, "t_hit": t, "wanted": wanted, "applied": applied})
            # INFO, not WARNING: with camera latency above the delay this is most hits (the simulated
            # rig's arrive ~0.12 s after their time); the applied times are logged with each hit.
            log.info(
                "deathstar: %s hit at t=%.4f s should leave at %.4f s, already past; it leaves now (t=%.4f s)",
                target_id, t, wanted, applied,
            )
        else:
            late_by = 0.0
        return {"departure_s": float(applied), "late_by_s": float(late_by)}

    def finished(self) -> bool:
        return len(self.hit_times) == dynamics.N_PLATES

    def activator_shown(self) -> bool:
        """Until the host registers its hit (the shooter's feedback), and never once moving."""
        return bool(self.p["activator"]) and not self.moving and not self.activator_down

    # -- views -------------------------------------------------------------------
    def state(self) -> dict[str, Any]:
        t = self.live.t_shown
        x = self.live.state_at(t)
        m = self.live.masses_at(t)
        dep = self.live.departures
        return {
            "t": t,
            "theta1": float(x[0]),
            "omega1": float(x[1]),
            "theta2": float(x[2]),
            "omega2": float(x[3]),
            "masses": [float(v) for v in m],
            "plates_down": [i + 1 for i in range(dynamics.N_PLATES) if m[i] <= 0.0],
            "plates_hit": sorted(self.hit_times),
            "departures": [float(v) if math.isfinite(v) else None for v in dep],
            "moving": self.moving,
        }

    def to_px(self, x_m, y_m):
        """World metres (y up) -> projector pixels (y down)."""
        s = float(self.p["px_per_m"])
        return self.p["origin_x_px"] + s * np.asarray(x_m), self.p["origin_y_px"] - s * np.asarray(y_m)

    def geometry_at(self, t: float) -> dict[str, Any]:
        """Pivot, star centre and plate centres (projector px) and masses at time t."""
        x = self.live.state_at(t)
        centre, plates = self._centres_px(x)
        return {
            "state": x,
            "pivot": (float(self.p["origin_x_px"]), float(self.p["origin_y_px"])),
            "centre": centre,
            "plates": plates,
            "masses": self.live.masses_at(t),
        }

    def _centres_px(self, x: np.ndarray) -> tuple[tuple[float, float], list[tuple[float, float]]]:
        """Star centre and plate centres (projector px) of state x."""
        (xs, ys), (xp, yp) = dynamics.positions(x[0], x[2], self.star_params.L1, self.star_params.L2)
        cx, cy = self.to_px(xs, ys)
        px, py = self.to_px(xp, yp)
        return (float(cx), float(cy)), [(float(a), float(b)) for a, b in zip(px.tolist(), py.tolist())]

    def _plate_active(self, plate: int, t: float) -> bool:
        if not self.p["activator"] and not self.moving:
            return plate == COLORED_PLATE  # paper mode: plate 4 is the activator
        hit = self.hit_times.get(plate)
        if hit is not None and hit <= t:
            return False
        if self.p["require_plate4_first"] and plate != COLORED_PLATE:
            first = self.hit_times.get(COLORED_PLATE)
            return first is not None and first <= t
        return True

    def shapes(self, t: float | None = None) -> list[Shape]:
        t = self.live.t_shown if t is None else float(t)
        _, plates = self._centres_px(self.live.state_at(t))  # no geometry_at: shapes need no masses (a frame calls this twice)
        r = float(self.p["plate_radius_m"]) * float(self.p["px_per_m"])
        out = []
        if self.p["activator"]:
            out.append(Shape(ACTIVATOR_ID, float(self.p["activator_x_px"]), float(self.p["activator_y_px"]), float(self.p["activator_radius_px"]), self.activator_shown()))
        for i, (x, y) in enumerate(plates):
            out.append(Shape(PLATE_IDS[i], x, y, r, self._plate_active(i + 1, t)))
        return out

    def hit_test(self, x: float, y: float, t: float) -> HitResult:
        t = float(t)
        if t < self.live.oldest_t - 1e-9:
            log.warning("deathstar: hit test at t=%.4f s is older than the kept history (from %.4f s)", t, self.live.oldest_t)
        return super().hit_test(x, y, t)  # the nearest active plate (or activator) circle

    def render(self, surface: Any, t: float) -> None:
        from .render import draw_target

        draw_target(self, surface, max(0.0, float(t)))
