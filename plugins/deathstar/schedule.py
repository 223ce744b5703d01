"""When each plate's mass changes: departure times from heard shots, and mass fractions.

A plate starts leaving ``shot_to_departure_s`` after its shot is heard
(paper Section 3) and its mass falls to zero instantly or, with the spec's
``departure_time`` extension, linearly over that ramp. Integrators split
their steps at the :meth:`PlateSchedule.breakpoints`, so a change lands
exactly on its time.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable

import numpy as np

from .eom import N_PLATES


def mass_fraction(t_stage, t_mid, dep, ramp):
    """Fraction of one plate's mass still on the star (scalars; compiled code uses this).

    ``dep`` is the departure start, ``ramp`` the ramp length. Instant drops
    are decided at the sub-step midpoint ``t_mid``, so a sub-step that ends
    exactly on a departure still uses the old mass; a ramp is evaluated at
    the stage time ``t_stage``. :meth:`PlateSchedule.masses` is the same rule
    on arrays.
    """
    if ramp > 0.0:
        return min(max((dep + ramp - t_stage) / ramp, 0.0), 1.0)
    return 1.0 if t_mid < dep else 0.0


@dataclass
class PlateSchedule:
    """Departure start times (N,5) (inf = never) and ramp lengths (N,) in seconds."""

    departures: np.ndarray
    ramp: np.ndarray

    @property
    def n(self) -> int:
        return self.departures.shape[0]

    def masses(self, m_plate: np.ndarray, t_stage: np.ndarray, t_mid: np.ndarray) -> np.ndarray:
        """Plate masses (N,5): :func:`mass_fraction` for every trial and plate at once."""
        ramp = self.ramp[:, None]
        dep = self.departures
        instant = (t_mid[:, None] < dep).astype(float)
        with np.errstate(divide="ignore", invalid="ignore"):
            ramped = np.clip((dep + ramp - t_stage[:, None]) / np.where(ramp > 0, ramp, 1.0), 0.0, 1.0)
        frac = np.where(ramp > 0, ramped, instant)
        return m_plate[:, None] * frac

    def breakpoints(self) -> np.ndarray:
        """Sorted times (N, 10) where the right-hand side changes form; inf-padded."""
        ends = np.where(self.ramp[:, None] > 0, self.departures + self.ramp[:, None], np.inf)
        bps = np.concatenate([self.departures, ends], axis=1)
        return np.sort(bps, axis=1)


def departure_times(shots: Iterable[tuple[float, int]], delay: float, first_at_zero: bool = True) -> np.ndarray:
    """Departure time of each of the 5 plates from heard shots ``(t, plate)``.

    A plate leaves ``delay`` after its shot is heard. By the measured-data
    convention the first shot (plate 4) defines t = 0: it leaves at 0
    whatever the delay. Plates never shot get ``inf``.
    """
    dep = np.full(N_PLATES, np.inf)
    shots = sorted((float(t), int(pl)) for t, pl in shots)
    for k, (t, plate) in enumerate(shots):
        if not 1 <= plate <= N_PLATES:
            raise ValueError(f"plate number {plate} outside 1..{N_PLATES}")
        when = 0.0 if (k == 0 and first_at_zero) else t + delay
        if np.isfinite(dep[plate - 1]):
            raise ValueError(f"plate {plate} is shot twice (at {dep[plate - 1]:.4f} s and again)")
        dep[plate - 1] = when
    return dep
