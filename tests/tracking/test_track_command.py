"""`platform track` end to end on a rendered video: files in the measured-data format, bad input -> exit 2."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import yaml

from motorlab.cli import main as platform


@pytest.fixture(scope="module")
def tracked_dir(video_24, shots, tmp_path_factory):
    folder = tmp_path_factory.mktemp("ds")
    order = ",".join(str(p) for _, p in shots)
    rc = platform(["track", str(video_24.path), "-o", str(folder / "trial01.csv"), "--order", order, "--start-dataset",
                   "--preview", str(folder / "preview.png")])
    assert rc == 0
    return folder


def test_files_follow_the_measured_data_spec(tracked_dir, video_24, shots):
    angles = pd.read_csv(tracked_dir / "trial01.csv")
    assert list(angles.columns) == ["t", "theta1", "theta2"]
    assert angles.t.iloc[0] >= 0 and angles.t.iloc[0] < 1 / video_24.fps + 1e-6
    assert np.all(np.diff(angles.t) > 0)
    assert angles.theta1.isna().any(), "rejected frames must be written as empty cells"
    # Same frames, same angles as the truth (rows t >= 0), to tracking accuracy.
    truth = video_24.truth[video_24.truth.t >= -1e-9].reset_index(drop=True)
    assert len(truth) == len(angles)
    assert np.nanmax(np.abs(angles.theta2 - truth.theta2)) < 0.1

    events = pd.read_csv(tracked_dir / "trial01.events.csv")
    assert list(events.columns) == ["t", "plate"]
    assert events.plate.tolist() == [p for _, p in shots]
    assert events.t.iloc[0] == pytest.approx(-0.1, abs=1e-9)  # plate 4 at -shot_to_departure_s
    # Later shots relative to the first, as rendered, to within one video frame.
    assert np.max(np.abs(events.t.to_numpy() - np.array([t for t, _ in shots]))) < 1 / video_24.fps

    meta = yaml.safe_load((tracked_dir / "dataset.yaml").read_text())
    assert set(meta) == {"fps", "shot_to_departure_s", "parameters", "trials"}
    assert meta["fps"] == pytest.approx(24000 / 1001, rel=1e-6)
    assert meta["trials"] == ["trial01"]

    side = json.loads((tracked_dir / "trial01.tracking.json").read_text())
    assert side["rejected_in_written_rows"]["total"] == int(angles.theta1.isna().sum())
    assert (tracked_dir / "preview.png").stat().st_size > 1000


def test_the_dataset_reader_of_diagnose_accepts_it(tracked_dir):
    measured = pytest.importorskip("motorlab_analysis.measured_data")
    ds = measured.read_dataset(tracked_dir)
    assert [tr.name for tr in ds.trials] == ["trial01"]
    assert ds.trials[0].shots[0] == (pytest.approx(-0.1), 4)


def test_without_order_the_plates_are_left_for_the_user_and_the_trial_is_appended(tracked_dir, video_24, capsys):
    rc = platform(["track", str(video_24.path), "-o", str(tracked_dir / "trial02.csv")])
    assert rc == 0
    out = capsys.readouterr().out
    assert "PLATES NOT GIVEN" in out
    events = pd.read_csv(tracked_dir / "trial02.events.csv")
    assert events.plate.iloc[0] == 4 and events.plate.iloc[1:].isna().all()
    assert events.note.iloc[1:].str.contains("fill in").all()
    meta = yaml.safe_load((tracked_dir / "dataset.yaml").read_text())
    assert meta["trials"] == ["trial01", "trial02"]


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--order", "1,4,5,2,3"], "first plate must be 4"),
        (["--order", "4,1,5"], "audio has 5 shots"),
        (["--hsv-star", "20,38,120"], "--hsv-star takes six integers"),
        (["--roi", "0,0,5000,10"], "does not fit"),
        (["--start-dataset"], "already exists"),
        (["--hsv-anchor", "60,62,250,255,250,255"], "no anchor blob"),
        (["--hsv-star", "60,62,250,255,250,255", "--hsv-arm", "60,62,250,255,250,255"], "usable star positions"),
        (["--param", "L1=nan"], "'L1=nan': not finite"),
        (["--param", "L1=-2"], "below the minimum"),
        (["--param", "b_1=2"], "did you mean 'b1'"),
    ],
)
def test_bad_options_exit_2_with_a_message(tracked_dir, video_24, capsys, extra, message):
    rc = platform(["track", str(video_24.path), "-o", str(tracked_dir / "trial09.csv"), *extra])
    assert rc == 2
    assert message in capsys.readouterr().err


def test_bad_files_exit_2(tmp_path, video_24, capsys):
    assert platform(["track", str(tmp_path / "missing.mkv"), "-o", str(tmp_path / "t.csv"), "--start-dataset"]) == 2
    assert "no such video file" in capsys.readouterr().err
    junk = tmp_path / "junk.mkv"
    junk.write_bytes(b"not a video at all")
    assert platform(["track", str(junk), "-o", str(tmp_path / "t.csv"), "--start-dataset"]) == 2
    assert "junk.mkv" in capsys.readouterr().err
    assert platform(["track", str(video_24.path), "-o", str(tmp_path / "t.csv")]) == 2  # no dataset.yaml, no --start-dataset
    assert "--start-dataset" in capsys.readouterr().err
    assert platform(["track", str(tmp_path), "-o", str(tmp_path / "t.csv"), "--start-dataset"]) == 2
    assert "is a directory" in capsys.readouterr().err
    assert platform(["track", "--demo", str(junk)]) == 2  # --demo needs a folder
    assert "--demo" in capsys.readouterr().err


def test_shot_times_can_be_given_instead_of_detected(tmp_path, video_24, shots):
    heard = ",".join(f"{t:.6f}" for t in video_24.shot_times_video_s)
    order = ",".join(str(p) for _, p in shots)
    out = tmp_path / "trial01.csv"
    assert platform(["track", str(video_24.path), "-o", str(out), "--start-dataset", "--shots", heard, "--order", order]) == 0
    events = pd.read_csv(tmp_path / "trial01.events.csv")
    assert np.max(np.abs(events.t.to_numpy() - np.array([t for t, _ in shots]))) < 1e-4
    assert platform(["track", str(video_24.path), "-o", str(tmp_path / "trial02.csv"), "--shots", "0.3,abc"]) == 2
