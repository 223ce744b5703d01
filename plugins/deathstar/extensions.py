"""The Death Star's model extensions: the causes `platform diagnose` can name.

Each object is registered under the ``motorlab.model_extensions`` entry-point
group (pyproject.toml). Definitions are fixed by docs/spec/measured-data.md;
the physics of every one already lives in :mod:`deathstar.dynamics` as a
``StarParams`` field, so ``apply`` only sets fields and never touches the EOM.

``Param.default`` is the fit's starting value and ``low``/``high`` its bounds.
Bounds are wide enough for any plausible real target, narrow enough that a
chaotic fit cannot wander to absurd values.
"""

from __future__ import annotations

from typing import Mapping

from motorlab.api import ModelExtension, Param

from .dynamics import StarParams

TARGET = "deathstar"


def _setter(**field_for_param: str):
    """apply(base, values): copy ``base`` with StarParams fields set from values."""

    def apply(base: StarParams, values: Mapping[str, float]) -> StarParams:
        return base.with_(**{field: values[name] for name, field in field_for_param.items()})

    return apply


def _unchanged(base: StarParams, values: Mapping[str, float]) -> StarParams:
    return base


def _star_extension(name: str, description: str, *parameters: Param, fields: Mapping[str, str] | None = None) -> ModelExtension:
    """An extension whose every parameter sets the StarParams field of its own name (or ``fields[name]``)."""
    field_for = {p.name: (fields or {}).get(p.name, p.name) for p in parameters}
    unknown = sorted(set(field_for.values()) - set(StarParams.names()))
    if unknown:  # caught at import, not at the first fit
        raise ValueError(f"deathstar extension {name!r}: no StarParams field {unknown}; valid: {', '.join(StarParams.names())}")
    return ModelExtension(name=name, target=TARGET, parameters=parameters, description=description, apply=_setter(**field_for))


NONE = ModelExtension(
    name="none",
    target=TARGET,
    parameters=(),
    description="the paper's baseline model (Table 1, viscous damping, instant plate departure)",
    apply=_unchanged,
)

COULOMB_FRICTION = _star_extension(
    "coulomb_friction", "Q1 -= tau_c1 tanh(theta1'/0.01); Q2 -= tau_c2 tanh(theta2'/0.01)",
    Param("tau_c1", 0.1, "N m", 0.0, 5.0, doc="Coulomb friction torque, star bearing"),
    Param("tau_c2", 0.1, "N m", 0.0, 5.0, doc="Coulomb friction torque, hinge bearing"),
)
PLATE_DEPARTURE = _star_extension(
    "plate_departure", "a plate's mass falls linearly to 0 over [t_shot + delay, t_shot + delay + departure_time]",
    Param("departure_time", 0.02, "s", 0.0, 0.4, doc="length of the linear mass ramp of a leaving plate"),
)
ARM_INERTIA = _star_extension(
    "arm_inertia", "T += (arm_mass L2^2/3) theta2'^2/2, V += -arm_mass g (L2/2) sin(theta2)",
    Param("arm_mass", 1.0, "kg", 0.0, 30.0, doc="mass of the hinge arm as a uniform rod, pivot to star centre"),
)
SHOT_DELAY = _star_extension(
    "shot_delay", "the shot-to-departure delay is `delay` instead of shot_to_departure_s (plate 4 still leaves at t = 0)",
    Param("delay", 0.1, "s", 0.0, 0.5, doc="delay from the shot heard to the plate leaving"),
    fields={"delay": "shot_to_departure_s"},
)
VISCOUS_DAMPING = _star_extension(
    "viscous_damping", "the damping coefficients b1, b2 differ from the nominal ones (Q1 = -b1 theta1', Q2 = -(b1+b2) theta2')",
    Param("b1", 1.03, "N m s", 0.0, 20.0, doc="star bearing damping (acts on theta1 and, with b2, on theta2)"),
    Param("b2", 1.03, "N m s", 0.0, 20.0, doc="hinge bearing damping (only b1 + b2 acts on theta2)"),
)

ALL = (NONE, COULOMB_FRICTION, PLATE_DEPARTURE, ARM_INERTIA, SHOT_DELAY, VISCOUS_DAMPING)
