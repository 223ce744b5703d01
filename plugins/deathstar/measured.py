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
"""

from __future__ import annotations

import math
from dataclasses import fields
from typing import Mapping, Sequence

import numpy as np

from motorlab.errors import BadInput

from . import dynamics
from .dynamics import StarParams


class DeathStarMeasuredModel:
    """Measured outputs theta1, theta2 (rad) of Death Star trials."""

    outputs = ("theta1", "theta2")
    # Both outputs are angles: residuals are compared modulo a full turn.
    periods = (2.0 * math.pi, 2.0 * math.pi)
    parameter_names = tuple(k for k in dynamics.TABLE1 if k != "shot_to_departure_s")

    def base_params(self, nominal: Mapping[str, float], shot_to_departure_s: float, where: str = "dataset.yaml") -> StarParams:
        """Nominal StarParams from a dataset's ``parameters`` block (Table 1 fills the rest)."""
        unknown = sorted(set(nominal) - set(self.parameter_names))
        if unknown:
            raise BadInput(
                f"{where}: unknown parameter(s) {unknown} under 'parameters'; valid: {list(self.parameter_names)}"
            )
        return StarParams(**{k: float(v) for k, v in nominal.items()}, shot_to_departure_s=float(shot_to_departure_s))

    @staticmethod
    def stack(params: Sequence[StarParams]) -> StarParams:
        """One StarParams whose fields are (N,) arrays, row i from params[i]."""
        return StarParams(**{f.name: np.array([float(getattr(p, f.name)) for p in params]) for f in fields(StarParams)})

    def simulate(
        self,
        shots: Sequence[Sequence[tuple[float, int]]],
        params: Sequence[StarParams],
        t_out: np.ndarray,
        method: str = dynamics.DEFAULT_INTEGRATOR,
        dt: float | None = None,
    ) -> np.ndarray:
        """Row i: trial ``shots[i]`` under ``params[i]``, sampled at ``t_out`` -> (N, M, 2).

        Rows whose integration blows up (an unphysical parameter set during a
        search) come back as NaN instead of aborting the batch.
        """
        if len(shots) != len(params):
            raise ValueError(f"{len(shots)} trials but {len(params)} parameter sets; rows pair them one to one")
        stacked = self.stack(params)
        dep = np.stack([dynamics.departure_times(s, d) for s, d in zip(shots, stacked.shot_to_departure_s)])
        sched = dynamics.PlateSchedule(dep, np.asarray(stacked.departure_time, dtype=float))
        with np.errstate(all="ignore"):
            x = dynamics.simulate(t_out, sched, stacked, method=method, dt=dt, on_diverge="nan")
        return x[..., [0, 2]]


MODEL = DeathStarMeasuredModel()
