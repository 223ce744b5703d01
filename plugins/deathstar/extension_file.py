"""The model-extension file: a corrected Death Star model as one self-describing JSON file.

`platform diagnose --extension-out EXT.json` writes it (the final model:
named, compound or discovered); `platform simulate --extension EXT.json`
and `platform replay --extension EXT.json` read it and simulate the
corrected model (docs/spec/cli.md). One reader and one writer, here::

    correction = load("EXT.json")            # BadInput naming file and field on a bad file
    params = correction.apply(StarParams())  # MeasuredParams: .star (physics), .observation
    save("EXT.json", "coulomb_friction", {"tau_c1": 0.4, "tau_c2": 0.3})

Format (version 1)::

    {
      "format": "motorlab-model-extension", "version": 1, "target": "deathstar",
      "cause": "coulomb_friction+plate_departure",       # or "discovered", "none", one name
      "parameters": {"tau_c1": {"value": 0.41, "unit": "N m"}, ...},   # the named causes' own
      "terms": [{"form": "quadratic_drag", "coordinate": "theta1", "coefficient": 0.58, "unit": "N m s^2"}],
      "fitted_on": {...}                                  # optional provenance, not applied
    }

Parameters and terms are defined in docs/spec/measured-data.md; the
named causes live in :mod:`deathstar.extensions`, the terms in
:mod:`deathstar.terms`. Force terms change the equations of motion,
observation terms (angle and time offsets) what a camera would see.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Sequence

from motorlab.cliargs import read_json_file
from motorlab.errors import BadInput

from . import extensions, terms
from .dynamics import StarParams
from .measured import MeasuredParams

FORMAT = "motorlab-model-extension"
VERSION = 1
NAMED = {e.name: e for e in extensions.ALL}


@dataclass(frozen=True)
class ModelCorrection:
    """A corrected model: named causes with their parameter values, plus library terms."""

    cause: str
    parameters: dict[str, float] = field(default_factory=dict)
    terms: tuple[tuple[terms.Term, float], ...] = ()
    fitted_on: dict = field(default_factory=dict)

    @property
    def causes(self) -> list[str]:
        return [c for c in self.cause.split("+") if c not in ("none", "discovered", "unexplained")]

    def apply(self, base: StarParams | MeasuredParams) -> MeasuredParams:
        """``base`` (the nominal model) with every named cause and term applied."""
        p = base if isinstance(base, MeasuredParams) else MeasuredParams(base)
        for name in self.causes:
            ext = NAMED[name]
            p = ext.apply(p, {q.name: self.parameters[q.name] for q in ext.parameters})
        for term, c in self.terms:
            p = term.apply(p, {term.name: c})
        return p

    def describe(self) -> str:
        parts = [f"{k} = {v:.4g}" for k, v in self.parameters.items()] + [f"{t.name} = {c:.4g} {t.unit}" for t, c in self.terms]
        return f"{self.cause}" + (f" ({', '.join(parts)})" if parts else "")

    def as_dict(self) -> dict:
        units = {q.name: q.unit for name in self.causes for q in NAMED[name].parameters}
        out = {
            "format": FORMAT,
            "version": VERSION,
            "target": terms.TARGET,
            "cause": self.cause,
            "parameters": {k: {"value": float(v), "unit": units.get(k, "")} for k, v in self.parameters.items()},
            "terms": [t.as_dict(float(c)) for t, c in self.terms],
        }
        if self.fitted_on:
            out["fitted_on"] = self.fitted_on
        return out


def correction(cause: str, parameters: Mapping[str, float] | None = None, term_values: Sequence[tuple[str, str | None, float]] = (),
               fitted_on: Mapping[str, Any] | None = None, where: str = "model extension") -> ModelCorrection:
    """Build and check a ModelCorrection; ``term_values`` are (form, coordinate, coefficient)."""
    parameters = dict(parameters or {})
    causes = [c for c in cause.split("+") if c] if cause else []
    special = {"none", "discovered", "unexplained"}
    valid_causes = sorted(NAMED) + ["discovered", "unexplained", "<name>+<name>"]
    if not causes or any(c not in NAMED and c not in special for c in causes) or (len(causes) > 1 and special & set(causes)):
        raise BadInput(f"{where}: field 'cause' is {cause!r}; valid: {', '.join(valid_causes)}")
    expected = {q.name for c in causes if c in NAMED for q in NAMED[c].parameters}
    missing, unknown = sorted(expected - set(parameters)), sorted(set(parameters) - expected)
    if missing or unknown:
        raise BadInput(f"{where}: field 'parameters' for cause {cause!r} must hold exactly {sorted(expected) or 'nothing'}"
                       + (f"; missing {missing}" if missing else "") + (f"; unknown {unknown}" if unknown else ""))
    for k, v in parameters.items():
        if not (isinstance(v, (int, float)) and math.isfinite(v)):
            raise BadInput(f"{where}: parameters.{k} is {v!r}; valid: a finite number")
    chosen = []
    valid_terms = ", ".join(t.name for t in terms.LIBRARY)
    for i, (form, coord, c) in enumerate(term_values):
        term = terms.find(form, coord)
        if term is None:
            raise BadInput(f"{where}: terms[{i}] has form {form!r}, coordinate {coord!r}; valid: {valid_terms}")
        if not (isinstance(c, (int, float)) and math.isfinite(c)):
            raise BadInput(f"{where}: terms[{i}].coefficient is {c!r}; valid: a finite number in {term.unit}")
        chosen.append((term, float(c)))
    return ModelCorrection(cause, {k: float(v) for k, v in parameters.items()}, tuple(chosen), dict(fitted_on or {}))


def save(path: str | Path, cause: str, parameters: Mapping[str, float] | None = None,
         term_values: Sequence[tuple[str, str | None, float]] = (), fitted_on: Mapping[str, Any] | None = None) -> Path:
    """Write a model-extension file (checked first, so a file that is written can be read back)."""
    path = Path(path)
    doc = correction(cause, parameters, term_values, fitted_on, where=str(path)).as_dict()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(doc, indent=2) + "\n")
        tmp.replace(path)
    except OSError as exc:
        raise BadInput(f"{path}: cannot write the model-extension file ({exc.strerror or exc}); choose a writable path") from None
    return path


def load(path: str | Path) -> ModelCorrection:
    """Read and check a model-extension file; a bad file is BadInput naming it, the field and the valid values."""
    path = Path(path)
    doc = read_json_file(path, "model-extension file", fix=f"write one with `platform diagnose ... --extension-out {path.name}`")
    if not isinstance(doc, dict):
        raise BadInput(f"{path}: a model-extension file is a JSON object with the fields format, version, target, cause, parameters, terms")
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise BadInput(f"{path}: fields format/version are {doc.get('format')!r}/{doc.get('version')!r}; valid: {FORMAT!r}/{VERSION}")
    if doc.get("target") != terms.TARGET:
        raise BadInput(f"{path}: field 'target' is {doc.get('target')!r}; valid: {terms.TARGET!r}")
    params = doc.get("parameters", {})
    if not isinstance(params, dict) or not all(isinstance(v, dict) and "value" in v for v in params.values()):
        raise BadInput(f"{path}: field 'parameters' must map each name to {{\"value\": number, \"unit\": text}}")
    raw_terms = doc.get("terms", [])
    if not isinstance(raw_terms, list) or not all(isinstance(t, dict) for t in raw_terms):
        raise BadInput(f"{path}: field 'terms' must be a list of objects with form, coordinate, coefficient, unit")
    term_values = [(t.get("form"), t.get("coordinate"), t.get("coefficient")) for t in raw_terms]
    return correction(str(doc.get("cause", "")), {k: v["value"] for k, v in params.items()}, term_values, doc.get("fitted_on"), where=str(path))
