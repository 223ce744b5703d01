"""Physical parameters of the Death Star: the paper's Table 1 and the spec's extensions.

:class:`StarParams` is what every caller passes around (any field a float or
an (N,) array). Compiled code cannot take a dataclass, so it gets the same
fields as a :class:`StarConsts` named tuple of floats (one trial; a value,
not an object, so it costs nothing in a compiled loop) or, for a batch, as
rows of a (K, N) matrix in :data:`PARAM_VECTOR` order (one row per field,
see :func:`param_vector`).
"""

from __future__ import annotations

from collections import namedtuple
from dataclasses import dataclass, fields, replace
from typing import Any, Mapping

import numpy as np

# Paper Table 1 plus the shot-to-departure delay of Section 3.
TABLE1 = {
    "L1": 0.73,
    "L2": 0.80,
    "b1": 1.03,
    "b2": 1.03,
    "m_st": 24.45,
    "m_plate": 2.50,
    "J_st": 1.26,
    "g": 9.81,
    "shot_to_departure_s": 0.1,
}


@dataclass(frozen=True)
class StarParams:
    """Physical parameters. Any field may be a float or an array of shape (N,).

    tau_c1 .. departure_time are the spec's named model extensions, drag1 ..
    bearing_drag its library terms; their zero values give the paper's
    baseline model.
    """

    L1: Any = TABLE1["L1"]  # m, star arm length
    L2: Any = TABLE1["L2"]  # m, hinge arm length
    b1: Any = TABLE1["b1"]  # N m s, star bearing damping
    b2: Any = TABLE1["b2"]  # N m s, hinge bearing damping
    m_st: Any = TABLE1["m_st"]  # kg, star mass
    m_plate: Any = TABLE1["m_plate"]  # kg, each plate
    J_st: Any = TABLE1["J_st"]  # kg m^2, star inertia about its centre
    g: Any = TABLE1["g"]  # m/s^2
    shot_to_departure_s: Any = TABLE1["shot_to_departure_s"]  # s
    tau_c1: Any = 0.0  # N m, Coulomb friction, star bearing
    tau_c2: Any = 0.0  # N m, Coulomb friction, hinge bearing
    arm_mass: Any = 0.0  # kg, hinge arm as a uniform rod
    departure_time: Any = 0.0  # s, linear mass ramp length (0 = instant)
    # Terms of the library `platform diagnose` may discover (docs/spec/measured-data.md, "Beyond the named list")
    drag1: Any = 0.0  # N m s^2, quadratic drag on theta1: Q1 -= drag1 th1' |th1'|
    drag2: Any = 0.0  # N m s^2, quadratic drag on theta2: Q2 -= drag2 th2' |th2'|
    bearing_b: Any = 0.0  # N m s, star bearing, viscous in w = th1' - th2': Q1 -= c w, Q2 += c w
    bearing_tau_c: Any = 0.0  # N m, star bearing, Coulomb in w: c tanh(w / 0.01)
    bearing_drag: Any = 0.0  # N m s^2, star bearing, quadratic in w: c w |w|

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None = None, **overrides: Any) -> "StarParams":
        merged = dict(values or {})
        merged.update(overrides)
        unknown = set(merged) - set(cls.names())
        if unknown:
            raise KeyError(f"unknown Death Star parameter(s) {sorted(unknown)}; valid: {list(cls.names())}")
        return cls(**merged)

    def with_(self, **changes: Any) -> "StarParams":
        return replace(self, **changes)

    def as_dict(self) -> dict[str, Any]:
        return {n: getattr(self, n) for n in self.names()}

    def broadcast(self, n: int) -> "StarParams":
        """Every field as a float array of shape (n,)."""
        return StarParams(**{k: np.broadcast_to(np.asarray(v, dtype=float), (n,)).copy() for k, v in self.as_dict().items()})


# The fields the equations of motion read during integration, in the order of
# the compiled layouts (shot_to_departure_s and departure_time shape the plate
# schedule instead; see deathstar.schedule).
PARAM_VECTOR = ("L1", "L2", "b1", "b2", "m_st", "J_st", "g", "tau_c1", "tau_c2", "arm_mass", "m_plate",
                "drag1", "drag2", "bearing_b", "bearing_tau_c", "bearing_drag")
StarConsts = namedtuple("StarConsts", PARAM_VECTOR)
# Row of each field in a param_vector matrix, by name (compiled code reads rows by these).
ROW = StarConsts(*range(len(PARAM_VECTOR)))
# The fields of the torques beyond Eq. 3's viscous ones (eom.extra_torques): all zero, those are skipped.
EXTRA_TORQUE_FIELDS = ("tau_c1", "tau_c2", "drag1", "drag2", "bearing_b", "bearing_tau_c", "bearing_drag")


def param_vector(p: StarParams) -> np.ndarray:
    """Parameters as float array (..., len(PARAM_VECTOR)) in PARAM_VECTOR order, for compiled code."""
    return np.stack(np.broadcast_arrays(*[np.asarray(getattr(p, k), dtype=float) for k in PARAM_VECTOR]), axis=-1)


def star_consts(prm: np.ndarray) -> StarConsts:
    """One trial's parameter vector (len(PARAM_VECTOR),) as named floats."""
    return StarConsts(*(float(v) for v in prm))
