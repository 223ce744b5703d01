"""Model-extension plugins: registered, well-formed, and mapping onto the spec's StarParams fields."""

import math

import pytest

from motorlab import registry
from motorlab.api import ModelExtension
from deathstar import dynamics
from deathstar.dynamics import StarParams

SPEC = {
    "none": {},
    "coulomb_friction": {"tau_c1": "tau_c1", "tau_c2": "tau_c2"},
    "plate_departure": {"departure_time": "departure_time"},
    "arm_inertia": {"arm_mass": "arm_mass"},
    "shot_delay": {"delay": "shot_to_departure_s"},
    "viscous_damping": {"b1": "b1", "b2": "b2"},
}


@pytest.mark.parametrize("name", sorted(SPEC))
def test_entry_point_loads_and_maps_fields(name):
    ext = registry.load("model_extension", name)
    assert isinstance(ext, ModelExtension) and ext.name == name and ext.target == "deathstar"
    assert [p.name for p in ext.parameters] == list(SPEC[name])
    base = StarParams()
    values = {}
    for p in ext.parameters:
        assert p.low <= p.default <= p.high and math.isfinite(p.high)
        values[p.name] = 0.5 * (p.default + p.high)
    out = ext.apply(base, values)
    for pname, field in SPEC[name].items():
        assert getattr(out, field) == values[pname]
    untouched = set(StarParams.names()) - set(SPEC[name].values())
    for f in untouched:
        assert getattr(out, f) == getattr(base, f)


def test_shot_delay_keeps_plate_4_at_zero():
    from deathstar.measured import MODEL
    import numpy as np

    shots = [(-0.1, 4), (0.6, 5), (1.2, 1)]
    ext = registry.load("model_extension", "shot_delay")
    dep = dynamics.departure_times(shots, ext.apply(StarParams(), {"delay": 0.25}).shot_to_departure_s)
    assert dep[3] == 0.0 and dep[4] == pytest.approx(0.85) and dep[0] == pytest.approx(1.45)
    # and the measured model applies it per row
    t = np.linspace(0, 2, 21)
    y = MODEL.simulate([shots, shots], [StarParams(), ext.apply(StarParams(), {"delay": 0.25})], t, dt=1 / 120)
    assert np.allclose(y[0, t <= 0.7], y[1, t <= 0.7]) and not np.allclose(y[0, -1], y[1, -1])


def test_an_extension_parameter_without_a_starparams_field_is_refused_when_declared():
    from motorlab.api import Param

    from deathstar.extensions import _star_extension

    with pytest.raises(ValueError, match=r"'typo': no StarParams field \['tau_x'\]; valid: L1, "):
        _star_extension("typo", "a misspelt field", Param("tau_x", 0.1, "N m", 0.0, 5.0))
    with pytest.raises(ValueError, match=r"no StarParams field \['delay'\]"):
        _star_extension("typo", "an unmapped name", Param("delay", 0.1, "s", 0.0, 0.5))
