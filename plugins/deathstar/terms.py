"""The Death Star's library of model terms: what `platform diagnose` may discover beyond the named causes.

Each term is one coefficient added to the baseline, in a form fixed by
docs/spec/measured-data.md ("Beyond the named list"). Force terms act
through :class:`deathstar.params.StarParams` fields (the one set of
equations, deathstar.eom: ``generalised_forces``, ``extra_torques``); observation terms through
:class:`deathstar.measured.Observation` (the measurement, not the physics).
A term behaves like a one-parameter model extension (``name``, ``target``,
``parameters``, ``apply``), so the generic fitting machinery fits it the same way.

Viscous and Coulomb terms per coordinate are exact re-expressions of the
named ``viscous_damping`` and ``coulomb_friction`` extensions (see
:func:`as_named`): the star bearing's b1 also damps the hinge (Eq. 3), so a
viscous term on theta1 alone is b1 + c with b2 - c.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from motorlab.api import Param

TARGET = "deathstar"


@dataclass(frozen=True)
class Term:
    form: str
    coordinate: str  # "theta1", "theta2", "bearing" or "" (time_offset)
    unit: str
    low: float
    high: float
    add: Callable[[Any, float], Any]  # (MeasuredParams, coefficient) -> MeasuredParams
    definition: str
    target: str = TARGET

    @property
    def name(self) -> str:
        return f"{self.form}({self.coordinate})" if self.coordinate else self.form

    @property
    def parameters(self) -> tuple[Param, ...]:
        return (Param(self.name, 0.0, self.unit, self.low, self.high, doc=self.definition),)

    def apply(self, base: Any, values: Mapping[str, float]) -> Any:
        return self.add(base, float(values[self.name]))

    def as_dict(self, coefficient: float) -> dict:
        """The term as the report and the extension file write it (spec's `terms` entries)."""
        return {"form": self.form, "coordinate": self.coordinate or None, "coefficient": coefficient, "unit": self.unit}


def _plus(**field_sign: float):
    """add(base, c): every named field increased by sign * c."""

    def add(base, c):
        return base.with_(**{f: getattr(base, f) + s * c for f, s in field_sign.items()})

    return add


LIBRARY: tuple[Term, ...] = (
    Term("viscous", "theta1", "N m s", 0.0, 10.0, _plus(b1=1.0, b2=-1.0), "Q1 -= c theta1'"),
    Term("viscous", "theta2", "N m s", 0.0, 10.0, _plus(b2=1.0), "Q2 -= c theta2'"),
    Term("coulomb", "theta1", "N m", 0.0, 5.0, _plus(tau_c1=1.0), "Q1 -= c tanh(theta1' / 0.01)"),
    Term("coulomb", "theta2", "N m", 0.0, 5.0, _plus(tau_c2=1.0), "Q2 -= c tanh(theta2' / 0.01)"),
    Term("quadratic_drag", "theta1", "N m s^2", 0.0, 2.0, _plus(drag1=1.0), "Q1 -= c theta1' |theta1'|"),
    Term("quadratic_drag", "theta2", "N m s^2", 0.0, 20.0, _plus(drag2=1.0), "Q2 -= c theta2' |theta2'|"),
    Term("bearing_viscous", "bearing", "N m s", 0.0, 10.0, _plus(bearing_b=1.0), "Q1 -= c w, Q2 += c w; w = theta1' - theta2'"),
    Term("bearing_coulomb", "bearing", "N m", 0.0, 5.0, _plus(bearing_tau_c=1.0), "Q1 -= c tanh(w / 0.01), Q2 += the same"),
    Term("bearing_quadratic_drag", "bearing", "N m s^2", 0.0, 2.0, _plus(bearing_drag=1.0), "Q1 -= c w |w|, Q2 += c w |w|"),
    Term("angle_offset", "theta1", "rad", -0.2, 0.2, _plus(angle_offset1=1.0), "measured theta1 = theta1 + c"),
    Term("angle_offset", "theta2", "rad", -0.2, 0.2, _plus(angle_offset2=1.0), "measured theta2 = theta2 + c"),
    Term("time_offset", "", "s", -0.05, 0.05, _plus(time_offset=1.0), "measured theta(t) = model theta(t - c)"),
)
BY_KEY = {(t.form, t.coordinate): t for t in LIBRARY}
FORMS = sorted({t.form for t in LIBRARY})


def find(form: str, coordinate: str | None) -> Term | None:
    return BY_KEY.get((form, coordinate or ""))


# Named causes a set of terms is an exact re-expression of: {form: cause}.
NAMED_EQUIVALENT = {"coulomb": "coulomb_friction", "viscous": "viscous_damping"}


def as_named(coefficients: Mapping[str, float], nominal_b1: float, nominal_b2: float) -> tuple[str, dict[str, float]] | None:
    """If every selected term is a viscous or Coulomb one, the named cause (or the pair of both) with its parameters."""
    forms = {name.split("(")[0] for name in coefficients}
    if not forms or not forms <= set(NAMED_EQUIVALENT):
        return None
    values: dict[str, float] = {}
    if "coulomb" in forms:
        values.update(tau_c1=coefficients.get("coulomb(theta1)", 0.0), tau_c2=coefficients.get("coulomb(theta2)", 0.0))
    if "viscous" in forms:
        c1, c2 = coefficients.get("viscous(theta1)", 0.0), coefficients.get("viscous(theta2)", 0.0)
        values.update(b1=nominal_b1 + c1, b2=nominal_b2 - c1 + c2)  # Q1 = -(b1 + c1) w1, Q2 = -(b1 + b2 + c2) w2
    return "+".join(sorted(NAMED_EQUIVALENT[f] for f in forms)), values
