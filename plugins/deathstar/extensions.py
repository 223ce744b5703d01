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


NONE = ModelExtension(
    name="none",
    target=TARGET,
    parameters=(),
    description="the paper's baseline model (Table 1, viscous damping, instant plate departure)",
    apply=_unchanged,
)

COULOMB_FRICTION = ModelExtension(
    name="coulomb_friction",
    target=TARGET,
    parameters=(
        Param("tau_c1", 0.1, "N m", 0.0, 5.0, doc="Coulomb friction torque, star bearing"),
        Param("tau_c2", 0.1, "N m", 0.0, 5.0, doc="Coulomb friction torque, hinge bearing"),
    ),
    description="Q1 -= tau_c1 tanh(theta1'/0.01); Q2 -= tau_c2 tanh(theta2'/0.01)",
    apply=_setter(tau_c1="tau_c1", tau_c2="tau_c2"),
)

PLATE_DEPARTURE = ModelExtension(
    name="plate_departure",
    target=TARGET,
    parameters=(Param("departure_time", 0.02, "s", 0.0, 0.4, doc="length of the linear mass ramp of a leaving plate"),),
    description="a plate's mass falls linearly to 0 over [t_shot + delay, t_shot + delay + departure_time]",
    apply=_setter(departure_time="departure_time"),
)

ARM_INERTIA = ModelExtension(
    name="arm_inertia",
    target=TARGET,
    parameters=(Param("arm_mass", 1.0, "kg", 0.0, 30.0, doc="mass of the hinge arm as a uniform rod, pivot to star centre"),),
    description="T += (arm_mass L2^2/3) theta2'^2/2, V += -arm_mass g (L2/2) sin(theta2)",
    apply=_setter(arm_mass="arm_mass"),
)

SHOT_DELAY = ModelExtension(
    name="shot_delay",
    target=TARGET,
    parameters=(Param("delay", 0.1, "s", 0.0, 0.5, doc="delay from the shot heard to the plate leaving"),),
    description="the shot-to-departure delay is `delay` instead of shot_to_departure_s (plate 4 still leaves at t = 0)",
    apply=_setter(delay="shot_to_departure_s"),
)

VISCOUS_DAMPING = ModelExtension(
    name="viscous_damping",
    target=TARGET,
    parameters=(
        Param("b1", 1.03, "N m s", 0.0, 20.0, doc="star bearing damping (acts on theta1 and, with b2, on theta2)"),
        Param("b2", 1.03, "N m s", 0.0, 20.0, doc="hinge bearing damping (only b1 + b2 acts on theta2)"),
    ),
    description="the damping coefficients b1, b2 differ from the nominal ones (Q1 = -b1 theta1', Q2 = -(b1+b2) theta2')",
    apply=_setter(b1="b1", b2="b2"),
)

ALL = (NONE, COULOMB_FRICTION, PLATE_DEPARTURE, ARM_INERTIA, SHOT_DELAY, VISCOUS_DAMPING)
