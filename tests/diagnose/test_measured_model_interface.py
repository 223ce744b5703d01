"""The measured-trial model diagnose uses is an interface declared in motorlab.api, checked at load."""

import pytest

from motorlab.api import MeasuredModel, missing_members
from motorlab.errors import PluginError
from motorlab_analysis.diagnose.targets import measured_model


def test_the_death_star_model_implements_the_declared_interface():
    model = measured_model("deathstar")
    assert isinstance(model, MeasuredModel) and missing_members(model, MeasuredModel) == []


def test_a_model_lacking_members_is_refused_naming_the_module_and_what_is_missing(tmp_path, monkeypatch):
    pkg = tmp_path / "halfstar"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "measured.py").write_text("class M:\n    outputs = ('a',)\n    def simulate(self, *a, **k):\n        return None\nMODEL = M()\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(PluginError) as exc:
        measured_model("halfstar")
    msg = str(exc.value)
    assert "halfstar.measured.MODEL" in msg and "periods, parameter_names, base_params" in msg and "MeasuredModel" in msg
    assert "simulate" not in msg.split("lacks")[1].split(";")[0]
