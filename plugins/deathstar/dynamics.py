"""The Death Star's dynamics under one name, for callers (and other plugins) that import it.

No logic lives here: each name is re-exported from the module that owns it.

- deathstar.eom       the equations of motion (start here to check them against the paper)
- deathstar.params    StarParams (Table 1 + extensions) and its compiled layouts
- deathstar.schedule  plate departures and mass fractions
- deathstar.stepping  integration schemes, defaults, Hermite interpolation
- deathstar.integrate simulate(): numpy reference loop and dispatch
- deathstar.compiled  the numba paths (real-time step, lockstep batch)
"""

from .compiled import HAVE_NUMBA, substep
from .eom import (
    ALPHA,
    COULOMB_EPS,
    N_PLATES,
    REST_STATE,
    accelerations,
    derivative,
    energy,
    generalised_forces,
    plate_phases,
    positions,
    start_state,
)
from .integrate import simulate, simulate_events
from .params import PARAM_VECTOR, TABLE1, StarParams, param_vector
from .schedule import PlateSchedule, departure_times
from .stepping import DEFAULT_DT, DEFAULT_INTEGRATOR, INTEGRATORS, METHOD_CODES, Diverged

__all__ = [
    "ALPHA", "COULOMB_EPS", "DEFAULT_DT", "DEFAULT_INTEGRATOR", "Diverged", "HAVE_NUMBA", "INTEGRATORS",
    "METHOD_CODES", "N_PLATES", "PARAM_VECTOR", "PlateSchedule", "REST_STATE", "StarParams", "TABLE1",
    "accelerations", "departure_times", "derivative", "energy", "generalised_forces", "param_vector",
    "plate_phases", "positions", "simulate", "simulate_events", "start_state", "substep",
]
