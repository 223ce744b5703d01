"""The diagnosis figure: every axis says its unit, residual panels included."""

from __future__ import annotations

from unittest import mock

import matplotlib.figure

from hidden_effects import make_dataset
from motorlab_analysis.diagnose import diagnose
from motorlab_analysis.diagnose.figure import plot


def test_every_axis_of_the_diagnosis_figure_has_a_unit(tmp_path):
    make_dataset(tmp_path / "ds", n_trials=3, duration=4.0, fps=60.0, seed=31)
    d = diagnose(tmp_path / "ds")
    seen = []
    real = matplotlib.figure.Figure.savefig

    def keep(fig, *args, **kwargs):
        seen.append([(ax.get_ylabel(), ax.get_xlabel()) for ax in fig.axes])
        return real(fig, *args, **kwargs)

    with mock.patch.object(matplotlib.figure.Figure, "savefig", keep):
        path = plot(d, tmp_path / "fig.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    (labels,) = seen
    ylabels = [y for y, _ in labels]
    assert len(ylabels) == 2 * len(d.outputs)
    assert all(y.endswith("(rad)") for y in ylabels), ylabels
    assert [y for y in ylabels if "residual" in y] == [f"{name} residual,\nmeasured - model (rad)" for name in d.outputs]
    assert labels[-1][1] == "t (s)"
