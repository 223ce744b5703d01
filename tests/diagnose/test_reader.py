"""The dataset reader: accepts what real tracking data looks like, rejects malformed datasets clearly."""

import shutil

import numpy as np
import pytest

from motorlab.errors import BadInput
from motorlab_analysis.measured_data import read_dataset
from deathstar.measured import MODEL

@pytest.fixture
def ds(tmp_path, dataset_coulomb):
    dst = tmp_path / "ds"
    shutil.copytree(dataset_coulomb, dst)
    for f in dst.iterdir():
        f.chmod(0o644)
    return dst


def test_reads_example_with_gaps_as_nan(ds):
    d = read_dataset(ds, known_parameters=MODEL.parameter_names)
    assert d.fps == 60 and d.shot_to_departure_s == pytest.approx(0.1)
    assert [t.name for t in d.trials] == ["trial01", "trial02", "trial03"]
    tr = d.trials[0]
    # the file has empty cells: they must come back as NaN, not be dropped or zero
    raw = (ds / "trial01.csv").read_text().splitlines()[1:]
    n_empty = sum(1 for line in raw if ",," in line or line.endswith(","))
    assert n_empty > 0 and np.isnan(tr.angles).any(axis=1).sum() == n_empty
    assert tr.shots[0] == (-0.1, 4)
    assert np.all(np.diff(tr.t) > 0)


def _expect(ds, fragment_list):
    with pytest.raises(BadInput) as e:
        read_dataset(ds, known_parameters=MODEL.parameter_names)
    msg = str(e.value)
    for frag in fragment_list:
        assert frag in msg, msg
    return msg


def test_missing_yaml(ds):
    (ds / "dataset.yaml").unlink()
    _expect(ds, ["dataset.yaml", "missing"])


def test_unknown_parameter_named_with_valid_choices(ds):
    y = ds / "dataset.yaml"
    y.write_text(y.read_text().replace("m_st:", "m_star:"))
    _expect(ds, ["dataset.yaml", "m_star", "m_st"])


def test_missing_trial_file(ds):
    (ds / "trial02.csv").unlink()
    _expect(ds, ["trial02.csv", "missing"])


def test_events_must_start_with_plate_4(ds):
    (ds / "trial03.events.csv").write_text("t,plate\n-0.1,2\n0.5,4\n")
    _expect(ds, ["trial03.events.csv", "plate 4"])


def test_plate_out_of_range_and_twice(ds):
    (ds / "trial01.events.csv").write_text("t,plate\n-0.1,4\n0.5,7\n")
    _expect(ds, ["trial01.events.csv", "line 3", "1..5"])
    (ds / "trial01.events.csv").write_text("t,plate\n-0.1,4\n0.5,2\n0.9,2\n")
    _expect(ds, ["trial01.events.csv", "twice"])


def test_text_in_angle_column_names_line(ds):
    p = ds / "trial01.csv"
    lines = p.read_text().splitlines()
    lines[5] = lines[5].split(",")[0] + ",abc,1.57"
    p.write_text("\n".join(lines) + "\n")
    _expect(ds, ["trial01.csv", "line 6", "theta1"])


def test_missing_column_and_bad_fps(ds, dataset_coulomb):
    p = ds / "trial01.csv"
    p.write_text(p.read_text().replace("theta2", "th2", 1))
    _expect(ds, ["trial01.csv", "theta2"])
    shutil.copy(dataset_coulomb / "trial01.csv", p)
    y = ds / "dataset.yaml"
    y.write_text(y.read_text().replace("fps: 60", "fps: -3"))
    _expect(ds, ["fps", "> 0"])


def test_time_must_increase(ds):
    p = ds / "trial02.csv"
    lines = p.read_text().splitlines()
    lines[3], lines[4] = lines[4], lines[3]
    p.write_text("\n".join(lines) + "\n")
    _expect(ds, ["trial02.csv", "increase"])
