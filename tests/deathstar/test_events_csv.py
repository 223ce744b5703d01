"""The one reader of the `t,plate` events CSV (docs/spec/measured-data.md), used by simulate and diagnose."""

import pytest

from deathstar.events_csv import read_events
from motorlab.errors import BadInput


def _write(tmp_path, text):
    p = tmp_path / "trial.events.csv"
    p.write_text(text)
    return p


def test_reads_shots_in_file_order_any_header_case_and_extra_columns(tmp_path):
    p = _write(tmp_path, "Plate, T ,note\n4,-0.1,first\n\n1, 0.5 ,x\n2.0,0.25,late row\n")
    assert read_events(p) == [(-0.1, 4), (0.5, 1), (0.25, 2)]
    # header only: no shots is a valid simulate input (the star stays at rest)
    assert read_events(_write(tmp_path, "t,plate\n")) == []


@pytest.mark.parametrize(
    "text,strict,fragments",
    [
        ("t,plate\n-0.1,4\n\n0.3,6\n", False, ["line 4, column plate: '6'", "valid: 1..5"]),  # blank line still counted
        ("t,plate\n-0.1,4\n0.3,2.5\n", False, ["line 3, column plate", "1..5"]),
        ("t,plate\n-0.1,4\n,1\n", False, ["line 3, column t", "empty"]),
        ("t,plate\n-0.1,4\nnan,1\n", False, ["line 3, column t", "not finite"]),
        ("t,plate\n-0.1,4\n0.3\n", False, ["line 3", "1 fields, expected 2"]),
        ("t,plate\n-0.1,4\n0.3,1\n0.6,1\n", False, ["line 4", "plate 1 is shot again", "first on line 3", "twice"]),
        ("", False, ["empty", "t,plate"]),
        ("t,plate\n", True, ["no shots", "plate 4"]),
        ("t,plate\n-0.1,2\n0.5,4\n", True, ["line 2", "plate 2", "must be plate 4"]),
        ("t,plate\n-0.1,4\n0.9,1\n0.5,2\n", True, ["line 4", "t = 0.5", "earlier", "time order"]),
    ],
)
def test_errors_name_file_line_column_and_valid_values(tmp_path, text, strict, fragments):
    p = _write(tmp_path, text)
    with pytest.raises(BadInput) as e:
        read_events(p, strict=strict)
    msg = str(e.value)
    assert str(p) in msg
    for frag in fragments:
        assert frag in msg, msg


def test_strict_checks_are_off_for_simulate(tmp_path):
    # simulate accepts any order and a first shot other than plate 4 (it only warns)
    p = _write(tmp_path, "t,plate\n0.9,1\n-0.1,2\n")
    assert read_events(p) == [(0.9, 1), (-0.1, 2)]


def test_missing_file_is_bad_input(tmp_path):
    with pytest.raises(BadInput, match="no such file"):
        read_events(tmp_path / "nope.csv")


def test_simulate_and_dataset_reader_share_it(tmp_path):
    from deathstar.commands import simulate
    from motorlab_analysis.measured_data import read_trial

    assert simulate.read_events is read_events
    (tmp_path / "tr.csv").write_text("t,theta1,theta2\n0,0,1.5707963\n0.1,0.01,1.57\n")
    (tmp_path / "tr.events.csv").write_text("t,plate\n-0.1,4\n0.4,1\n")
    assert read_trial(tmp_path, "tr").shots == read_events(tmp_path / "tr.events.csv", strict=True) == [(-0.1, 4), (0.4, 1)]
    (tmp_path / "tr.events.csv").write_text("t,plate\n-0.1,4\n0.4,1\n0.2,2\n")
    with pytest.raises(BadInput, match="time order"):
        read_trial(tmp_path, "tr")
