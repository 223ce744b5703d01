"""A single plate swinging on a damped pendulum: the smallest useful motorlab target.

Equation of motion: theta'' = -(g / L) sin(theta) - c theta', released from
rest at +-amplitude at trial time 0 (the sign comes from the seed). Knocking
the plate down ends the trial. Before motion an "activator" disk is shown
beside the pivot; hitting it starts the trial (the host does that).

Everything a target needs is here: declared parameters, reset/step/state,
shapes at past times (from a stored history; the Target base class hit-tests
them), apply_hit, finished and render.
"""

from __future__ import annotations

import bisect
import math
from typing import Any

from motorlab.api import Param, Shape, Target, resolve

_MAX_SUBSTEP_S = 1.0 / 480.0


class SwingingPlate(Target):
    name = "swinging_plate"
    version = "0.1.0"
    parameters = (
        Param("length_m", 1.0, "m", 0.1, 5.0, doc="pendulum length, pivot to plate centre"),
        Param("amplitude_deg", 40.0, "deg", 0.0, 80.0, doc="release angle from vertical"),
        Param("damping_per_s", 0.1, "1/s", 0.0, 10.0, doc="viscous damping rate c"),
        Param("g", 9.81, "m/s^2", 0.1, 30.0),
        Param("plate_radius_px", 40.0, "px", 5.0, 300.0),
        Param("px_per_m", 250.0, "px/m", 10.0, 2000.0, doc="projector scale"),
        Param("pivot_x_px", 640.0, "px", 0.0, 8000.0),
        Param("pivot_y_px", 100.0, "px", 0.0, 8000.0),
    )
    state_schema = {
        "type": "object",
        "properties": {"theta": {"type": "number"}, "omega": {"type": "number"}, "down": {"type": "boolean"}},
        "required": ["theta", "omega", "down"],
    }

    def __init__(self) -> None:
        self._p: dict[str, Any] = {}
        self._ts: list[float] = []
        self._thetas: list[float] = []
        self._t = 0.0
        self._theta = 0.0
        self._omega = 0.0
        self._down_at: float | None = None

    # -- life cycle ----------------------------------------------------------
    def reset(self, params: dict[str, Any], seed: int) -> None:
        super().reset(params, seed)  # seeds self.np_random
        p = self._p = resolve(self.parameters, params, "target swinging_plate", "parameter")
        sign = 1.0 if self.np_random.random() < 0.5 else -1.0
        self._theta = sign * math.radians(p["amplitude_deg"])
        self._omega = 0.0
        self._t = 0.0
        self._ts, self._thetas = [0.0], [self._theta]
        self._down_at = None

    def _deriv(self, th: float, om: float) -> tuple[float, float]:
        return om, -(self._p["g"] / self._p["length_m"]) * math.sin(th) - self._p["damping_per_s"] * om

    def step(self, t: float) -> None:
        if t < self._t:
            raise ValueError(f"swinging_plate: step({t}) goes back in time (now {self._t})")
        span = t - self._t
        n = max(1, math.ceil(span / _MAX_SUBSTEP_S)) if span > 0 else 0
        th, om = self._theta, self._omega
        for _ in range(n):  # classic RK4
            h = span / n
            k1 = self._deriv(th, om)
            k2 = self._deriv(th + 0.5 * h * k1[0], om + 0.5 * h * k1[1])
            k3 = self._deriv(th + 0.5 * h * k2[0], om + 0.5 * h * k2[1])
            k4 = self._deriv(th + h * k3[0], om + h * k3[1])
            th += h / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            om += h / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        self._theta, self._omega, self._t = th, om, t
        if n:
            self._ts.append(t)
            self._thetas.append(th)

    def state(self) -> dict[str, Any]:
        return {"theta": self._theta, "omega": self._omega, "down": self._down_at is not None}

    # -- geometry ------------------------------------------------------------
    def _theta_at(self, t: float) -> float:
        """Angle at a past trial time, linearly interpolated in the stored history."""
        if t >= self._ts[-1]:
            return self._thetas[-1]
        if t <= self._ts[0]:
            return self._thetas[0]
        i = bisect.bisect_right(self._ts, t)
        t0, t1 = self._ts[i - 1], self._ts[i]
        w = (t - t0) / (t1 - t0)
        return self._thetas[i - 1] * (1 - w) + self._thetas[i] * w

    def shapes(self, t: float | None = None) -> list[Shape]:
        t = self._t if t is None else t
        p = self._p
        th = self._theta_at(t)
        r = p["length_m"] * p["px_per_m"]
        x = p["pivot_x_px"] + r * math.sin(th)
        y = p["pivot_y_px"] + r * math.cos(th)  # screen y points down
        down = self._down_at is not None and t >= self._down_at
        activator_on = t <= 0.0
        return [
            Shape("plate", x, y, p["plate_radius_px"], active=not down),
            Shape("activator", p["pivot_x_px"] + 3 * p["plate_radius_px"], p["pivot_y_px"], p["plate_radius_px"] * 0.75, active=activator_on),
        ]

    def apply_hit(self, target_id: str, t: float) -> None:
        if target_id == "plate" and self._down_at is None:
            self._down_at = t

    def finished(self) -> bool:
        return self._down_at is not None

    # -- drawing -------------------------------------------------------------
    def render(self, surface: Any, t: float) -> None:
        import pygame

        p = self._p
        pivot = (int(p["pivot_x_px"]), int(p["pivot_y_px"]))
        for s in self.shapes(t):
            if s.id == "plate":
                if s.active:
                    pygame.draw.line(surface, (120, 120, 120), pivot, (int(s.x), int(s.y)), 3)
                    pygame.draw.circle(surface, (235, 235, 235), (int(s.x), int(s.y)), int(s.radius))
            elif s.active:
                pygame.draw.circle(surface, (230, 120, 20), (int(s.x), int(s.y)), int(s.radius))
