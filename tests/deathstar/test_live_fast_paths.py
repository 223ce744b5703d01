"""The live integrator's cheap per-frame forms give the same floats as the general ones they stand for."""

import numpy as np
import pytest

from deathstar import dynamics
from deathstar.compiled import step_c, step_live
from deathstar.live import LiveStar
from deathstar.params import param_vector, star_consts
from deathstar.schedule import PlateSchedule


@pytest.mark.parametrize("ramp", [0.0, 0.05])
def test_masses_at_equals_the_schedule_array_rule_bit_for_bit(ramp):
    rng = np.random.default_rng(5)
    live = LiveStar(dynamics.StarParams(departure_time=ramp, m_plate=2.5))
    deps = [0.3, np.inf, 0.0, 1.1, 0.7]
    for plate, d in enumerate(deps, start=1):
        if np.isfinite(d):
            live.schedule_departure(plate, d)
    # on each departure and ramp end exactly, just either side of them, and random times
    edges = np.array([d + e for d in deps if np.isfinite(d) for e in (0.0, ramp)])
    times = np.concatenate([edges, np.nextafter(edges, -np.inf), np.nextafter(edges, np.inf), rng.uniform(0, 2, 200)])
    sched = PlateSchedule(np.array([deps], dtype=float), np.array([ramp]))
    for t in times:
        want = sched.masses(np.array([2.5]), np.array([t]), np.array([t]))[0]
        got = live.masses_at(t)
        assert got.tobytes() == want.tobytes(), (t, got, want)


@pytest.mark.parametrize("method", ["rk4", "heun"])
@pytest.mark.parametrize("extras", [{}, {"tau_c1": 0.4, "drag2": 0.3, "bearing_b": 0.2, "arm_mass": 1.5}])
def test_step_live_equals_step_c_bit_for_bit(method, extras):
    p = dynamics.StarParams(**extras)
    prm = param_vector(p)
    deps = np.array([[0.0, np.inf, 0.2, np.inf, 0.05]])
    rng = np.random.default_rng(1)
    code = dynamics.METHOD_CODES[method]
    for _ in range(20):
        x = tuple(float(v) for v in rng.normal(0, 1, 4))
        t, h = float(rng.uniform(0, 0.3)), 1 / 240
        want, _ = step_c(x, t, h, deps, 0.02, star_consts(prm), code)
        got = step_live(*x, t, h, deps, 0.02, np.ascontiguousarray(prm.reshape(-1, 1)), code)
        assert got == want
