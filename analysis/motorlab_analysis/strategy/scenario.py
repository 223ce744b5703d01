"""What a strategy study simulates: one target configuration and one shooter model.

Both come from a protocol, as `platform run` would resolve them: the Death
Star's parameters (``target.params``, through the target plugin's own
validation) and the simulated rig's shooter settings (the first
``simulated_rig`` sensor's ``settings``, through the rig's own
``build_configs``). Without a protocol the defaults of both plugins are used.

This module sits in the analysis layer because it needs both plugins: the
target (plugins/deathstar) and the shooter model (plugins/sensors), which
must not import each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from deathstar import dynamics
from deathstar.target import resolve_params
from motorlab.errors import BadInput
from sensors.simrig.session import SETTINGS as RIG_SETTINGS
from sensors.simrig.session import build_configs
from sensors.simrig.shooter import ShooterConfig

DEFAULT_TIMEOUT_S = 8.0  # protocols/pilot.yaml
DEFAULT_PROJECTOR = (1280, 720)


@dataclass(frozen=True)
class Scenario:
    star: dynamics.StarParams
    shooter: ShooterConfig
    display_lag_s: float  # the shooter sees the target this late
    timeout_s: float
    integrator: str
    dt: float
    x0: tuple[float, float, float, float]
    plate_radius_px: float
    px_per_m: float
    origin_px: tuple[float, float]  # hinge pivot on the projector
    start_aim_px: tuple[float, float]  # where the gun points when motion starts
    require_plate4_first: bool
    plate4_at_zero: bool  # activator: false: plate 4 is the activator and leaves at t = 0
    target_params: dict[str, Any] = field(default_factory=dict)
    rig_settings: dict[str, Any] = field(default_factory=dict)

    @property
    def delay_s(self) -> float:
        return float(self.star.shot_to_departure_s)


def scenario(target_params: dict[str, Any] | None = None, rig_settings: dict[str, Any] | None = None,
             timeout_s: float = DEFAULT_TIMEOUT_S, projector_size: tuple[int, int] = DEFAULT_PROJECTOR,
             extension: str | None = None) -> Scenario:
    """A scenario from target parameters and simulated-rig settings (both validated by their plugins).

    ``extension``: a model-extension file (`platform diagnose --extension-out`) whose physics
    corrects the target's (observation terms, a camera's offsets, do not apply to a shooter).
    """
    from motorlab.api import resolve

    p = resolve_params(target_params or {})
    s = resolve(RIG_SETTINGS, rig_settings or {}, "sensor simulated_rig")
    configs = build_configs(s, projector_size)  # (shooter, camera, view, display_lag_s)
    shooter, lag = configs[0], configs[3]
    star = dynamics.StarParams(**{k: float(p[k]) for k in dynamics.StarParams.names()})
    if extension:
        from deathstar.extension_file import load

        star = load(extension).apply(star).star
    method = str(p["integrator"])
    dt = float(p["dt_s"]) or dynamics.DEFAULT_DT[method]
    x0 = tuple(dynamics.start_state(p["initial_star_deg"], p["initial_hinge_deg"]))
    pw, ph = projector_size
    # The gun is where the last shot left it: on the activator, or at rest when plate 4 starts the trial.
    aim = (float(p["activator_x_px"]), float(p["activator_y_px"])) if p["activator"] else (pw / 2, ph * 0.85)
    return Scenario(
        star=star, shooter=shooter, display_lag_s=float(lag), timeout_s=float(timeout_s), integrator=method, dt=dt,
        x0=x0, plate_radius_px=float(p["plate_radius_m"]) * float(p["px_per_m"]), px_per_m=float(p["px_per_m"]),
        origin_px=(float(p["origin_x_px"]), float(p["origin_y_px"])), start_aim_px=aim,
        require_plate4_first=bool(p["require_plate4_first"]), plate4_at_zero=not p["activator"],
        target_params=dict(target_params or {}), rig_settings=dict(rig_settings or {}),
    )


def from_protocol(path: str, condition: str | None = None, extension: str | None = None) -> Scenario:
    """The scenario of a protocol: its target parameters (a condition's overrides if named), its
    simulated rig's shooter, its trial timeout and projector size."""
    from motorlab.protocol import load_protocol

    proto = load_protocol(path)
    params = dict(proto.target.params or {})
    if proto.target.plugin != "deathstar":
        raise BadInput(f"{path}: target.plugin is {proto.target.plugin!r}; `platform strategy` studies the deathstar target")
    if condition is not None:
        found = [c for b in proto.blocks for c in (b.conditions or []) if c.name == condition]
        if not found:
            names = sorted({c.name for b in proto.blocks for c in (b.conditions or [])})
            raise BadInput(f"--condition {condition!r}: {path} has no such condition; valid: {', '.join(names) or '(none)'}")
        params.update(found[0].params or {})
    rigs = [s for s in proto.sensors if s.plugin == "simulated_rig"]
    settings = dict(rigs[0].settings or {}) if rigs else {}
    return scenario(params, settings, float(proto.trial.timeout_s), tuple(proto.display.projector_size), extension)


def plate_px(sc: Scenario, theta1: np.ndarray, theta2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Plate centres on the projector (x (...,5), y (...,5)), as the target plugin maps them."""
    _, (xp, yp) = dynamics.positions(theta1, theta2, sc.star.L1, sc.star.L2)
    return sc.origin_px[0] + sc.px_per_m * xp, sc.origin_px[1] - sc.px_per_m * yp
