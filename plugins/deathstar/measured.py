"""The Death Star's measured-trial model: simulate recorded trials from their heard shots.

This is what the target-agnostic machinery of ``platform diagnose``
(motorlab_analysis.diagnose) calls: it finds this module as
``<target package>.measured`` and uses the object :data:`MODEL`. It hands
over trials as lists of heard shots ``(t, plate)`` (the measured-data
convention: plate 4 first, leaving at t = 0) and one ``StarParams`` per row,
and gets the measured quantities back; every row is one trial under one
parameter set, so a whole fit iteration (all trials x all finite-difference
columns x all candidate models) is one vectorised call to
:func:`deathstar.dynamics.simulate`.

A row's parameters are :class:`MeasuredParams`: the physics
(``StarParams``, the one set of equations) and the measurement
(:class:`Observation`: a tilted camera's angle offsets, a clock offset),
kept apart because an observation term changes what is seen, not how the
target moves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Any, Mapping, Sequence

import numpy as np

from motorlab.api import MeasuredModel
from motorlab.errors import BadInput

from . import dynamics, terms as term_library
from .dynamics import StarParams


TIME_OFFSET_MAX_S = 0.05  # s, the largest clock offset an observation may have (terms.py bounds it the same)


@dataclass(frozen=True)
class Observation:
    """How the measurement departs from the model's angles (zero: seen as simulated)."""

    angle_offset1: Any = 0.0  # rad, added to the measured theta1 (e.g. a tilted camera)
    angle_offset2: Any = 0.0  # rad, added to the measured theta2
    time_offset: Any = 0.0  # s, measured theta(t) = model theta(t - time_offset): > 0 means the measurement lags


_OBSERVATION_FIELDS = tuple(f.name for f in fields(Observation))
_STAR_FIELDS = tuple(f.name for f in fields(StarParams))


@dataclass(frozen=True)
class MeasuredParams:
    """One row of a measured-trial simulation: target physics plus measurement."""

    star: StarParams
    observation: Observation = field(default_factory=Observation)

    def __getattr__(self, name: str) -> Any:
        # extensions read and set fields by name (base.b1, base.with_(b1=...)), whichever part holds them
        if name in _STAR_FIELDS:
            return getattr(self.star, name)
        if name in _OBSERVATION_FIELDS:
            return getattr(self.observation, name)
        raise AttributeError(f"{name!r}: not a Death Star parameter; valid: {list(_STAR_FIELDS + _OBSERVATION_FIELDS)}")

    def with_(self, **changes: Any) -> "MeasuredParams":
        unknown = set(changes) - set(_STAR_FIELDS) - set(_OBSERVATION_FIELDS)
        if unknown:
            raise KeyError(f"unknown Death Star parameter(s) {sorted(unknown)}; valid: {list(_STAR_FIELDS + _OBSERVATION_FIELDS)}")
        star = {k: v for k, v in changes.items() if k in _STAR_FIELDS}
        obs = {k: v for k, v in changes.items() if k in _OBSERVATION_FIELDS}
        return MeasuredParams(self.star.with_(**star) if star else self.star, replace(self.observation, **obs) if obs else self.observation)


class DeathStarMeasuredModel(MeasuredModel):
    """Measured outputs theta1, theta2 (rad) of Death Star trials."""

    outputs = ("theta1", "theta2")
    # Both outputs are angles: residuals are compared modulo a full turn.
    periods = (2.0 * math.pi, 2.0 * math.pi)
    parameter_names = tuple(k for k in dynamics.TABLE1 if k != "shot_to_departure_s")
    terms = term_library.LIBRARY  # what `diagnose` may discover beyond the named causes

    @staticmethod
    def named_equivalent(coefficients: Mapping[str, float], base: "MeasuredParams") -> tuple[str, dict[str, float]] | None:
        """The named cause a set of library-term coefficients re-expresses exactly, if any."""
        return term_library.as_named(coefficients, float(base.b1), float(base.b2))

    @staticmethod
    def write_extension(path, cause: str, parameters: Mapping[str, float], term_values, fitted_on: Mapping[str, Any]):
        """The final model as a model-extension file that `simulate --extension` and `replay --extension` read."""
        from .extension_file import save

        return save(path, cause, parameters, term_values, fitted_on)

    def base_params(self, nominal: Mapping[str, float], shot_to_departure_s: float, where: str = "dataset.yaml") -> MeasuredParams:
        """Nominal parameters from a dataset's ``parameters`` block (Table 1 fills the rest), seen as simulated."""
        unknown = sorted(set(nominal) - set(self.parameter_names))
        if unknown:
            raise BadInput(
                f"{where}: unknown parameter(s) {unknown} under 'parameters'; valid: {list(self.parameter_names)}"
            )
        return MeasuredParams(StarParams(**{k: float(v) for k, v in nominal.items()}, shot_to_departure_s=float(shot_to_departure_s)))

    @staticmethod
    def stack(params: Sequence[StarParams]) -> StarParams:
        """One StarParams whose fields are (N,) arrays, row i from params[i]."""
        return StarParams(**{f: np.array([float(getattr(p, f)) for p in params]) for f in _STAR_FIELDS})

    def simulate(
        self,
        shots: Sequence[Sequence[tuple[float, int]]],
        params: Sequence[MeasuredParams | StarParams],
        t_out: np.ndarray,
        method: str = dynamics.DEFAULT_INTEGRATOR,
        dt: float | None = None,
    ) -> np.ndarray:
        """Row i: trial ``shots[i]`` under ``params[i]``, sampled at ``t_out`` -> (N, M, 2).

        Rows whose integration blows up (an unphysical parameter set during a
        search) come back as NaN instead of aborting the batch.

        A time offset c is exact, not interpolated: the trial starts from rest,
        an equilibrium, so model theta(t - c) is the same trial with every
        departure c later. With any offset in the batch, every row's departures
        move by a common pad plus its own c and the rows are sampled at
        t_out + pad (so a negative c, motion before t = 0, is covered too).
        """
        if len(shots) != len(params):
            raise ValueError(f"{len(shots)} trials but {len(params)} parameter sets; rows pair them one to one")
        rows = [p if isinstance(p, MeasuredParams) else MeasuredParams(p) for p in params]
        stacked = self.stack([p.star for p in rows])
        obs = np.array([[float(getattr(p.observation, f)) for f in _OBSERVATION_FIELDS] for p in rows]).reshape(len(rows), 3)
        if np.any(np.abs(obs[:, 2]) > TIME_OFFSET_MAX_S):
            raise ValueError(f"time_offset beyond +-{TIME_OFFSET_MAX_S} s")
        pad = TIME_OFFSET_MAX_S if np.any(obs[:, 2] != 0.0) else 0.0
        dep = np.stack([dynamics.departure_times(s, d) for s, d in zip(shots, stacked.shot_to_departure_s)])
        dep = dep + (pad + obs[:, 2])[:, None]
        sched = dynamics.PlateSchedule(dep, np.asarray(stacked.departure_time, dtype=float))
        with np.errstate(all="ignore"):
            x = dynamics.simulate(np.asarray(t_out, float) + pad, sched, stacked, method=method, dt=dt, on_diverge="nan")
        return x[..., [0, 2]] + obs[:, None, :2]


MODEL = DeathStarMeasuredModel()
