"""`platform validate`: exit 0 with a summary, or exit 2 with located errors and no traceback."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import textwrap

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motorlab.cli import main

from test_protocol_support import LAB, PILOT, ROOT, fake_plugins  # noqa: F401  (fixture)

PILOT_TEXT = PILOT.read_text()

BAD_FILES = {
    "empty.yaml": b"",
    "binary.yaml": bytes(range(256)),
    "latin1.yaml": "study: caf\u00e9\n".encode("latin-1"),
    "list.yaml": b"- 1\n- 2\n",
    "tag.yaml": b"study: !!python/object/apply:os.system ['echo pwned']\n",
    "deep.yaml": b"a: " + b"[" * 5000 + b"]" * 5000,
    "bomb.yaml": ("a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 10)}]\n" for i in range(8))).encode(),
    "nan.yaml": PILOT_TEXT.replace("timeout_s: 8.0", "timeout_s: .nan").encode(),
    "range.yaml": PILOT_TEXT.replace("b2: 3.0", "b2: -5").encode(),
    "dup.yaml": PILOT_TEXT.replace("seed: 20160614", "seed: 1\nseed: 2").encode(),
    "typo.yaml": PILOT_TEXT.replace("repetitions: 2      # 2", "repetitons: 2      # 2").encode(),
}


def write(tmp_path, name, data: bytes):
    path = tmp_path / name
    path.write_bytes(data)
    return path


def run_cli(*args, code_prefix=""):
    env = dict(os.environ, SDL_VIDEODRIVER="dummy", SDL_AUDIODRIVER="dummy")
    code = code_prefix + "import sys; from motorlab.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=120)


LOCATED_LINE = re.compile(r"\S+\.yaml:\d+:\d+: ")


# Each subprocess costs ~1-3 s of start-up: a few here, the many cases run in-process below.
@pytest.mark.parametrize("name", ["empty.yaml", "binary.yaml", "tag.yaml"])
def test_cli_subprocess_exits_2_with_located_message_and_no_traceback(tmp_path, name):
    path = write(tmp_path, name, BAD_FILES[name])
    res = run_cli("validate", str(path))
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert str(path) in res.stderr and LOCATED_LINE.search(res.stderr), res.stderr


def test_cli_subprocess_huge_file(tmp_path):
    huge = write(tmp_path, "huge.yaml", b"study: x\n" + b"#" * (2 << 20))
    res = run_cli("validate", str(huge))
    assert res.returncode == 2 and "at most 1048576 bytes" in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_cli_in_process_missing_file(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "absent.yaml")]) == 2
    err = capsys.readouterr().err
    assert "absent.yaml:1:1: no such file" in err and "Traceback" not in err


def test_cli_subprocess_with_installed_plugins_is_0_or_a_located_plugin_error():
    """With the real entry points: the pilot is valid once the plugins are installed."""
    res = run_cli("validate", str(PILOT))
    assert "Traceback" not in res.stderr
    if res.returncode != 0:  # a plugin not importable yet: the error must say which and where
        assert res.returncode == 2 and re.search(r"pilot\.yaml:\d+:\d+: (target|sensors)", res.stderr), res.stderr
    else:
        assert "trials        8 per session" in res.stdout


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_cli_in_process_bad_files(tmp_path, capsys, fake_plugins, name):
    path = write(tmp_path, name, BAD_FILES[name])
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and LOCATED_LINE.search(err), err


def test_cli_in_process_reports_every_problem_with_did_you_mean(tmp_path, capsys, fake_plugins):
    text = (PILOT_TEXT.replace("repetitions: 2      # 2", "repetitons: 2      # 2")
            .replace("b2: 3.0", "b2: -5").replace("plugin: simulated_rig", "plugin: simulated_rg"))
    path = write(tmp_path, "many.yaml", text.encode())
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "3 problems" in err
    assert "did you mean 'repetitions'" in err and "did you mean 'simulated_rig'" in err and "b2 (block main, condition high-damping): below the minimum" in err
    assert re.search(r"many\.yaml:\d+:\d+: blocks\[0\]\.repetitons \(block practice\): unknown key", err)


def test_cli_in_process_pilot_summary(capsys, fake_plugins):
    assert main(["validate", str(PILOT)]) == 0
    out = capsys.readouterr().out
    assert "blocks        2: practice (practice), main" in out
    assert "study         pilot (seed 20160614)" in out


def test_validate_does_not_touch_the_real_ledger(tmp_path, capsys, fake_plugins):
    lab = tmp_path / "lab.yaml"
    lab.write_text(LAB.read_text())
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "camera.json").write_text("{}")
    cwd = os.getcwd()
    os.chdir(tmp_path)
    try:
        assert main(["validate", str(lab)]) == 0
    finally:
        os.chdir(cwd)
    out = capsys.readouterr().out
    assert "block orders  2 (latin_square)" in out
    assert not list(tmp_path.rglob("*ledger*"))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.binary(max_size=200) | st.text(max_size=200).map(lambda t: t.encode("utf-8", "replace")))
def test_cli_in_process_fuzz_never_crashes(tmp_path, capsys, fake_plugins, data):
    path = write(tmp_path, "fz.yaml", data)
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and "fz.yaml:" in err


def test_validate_warns_when_participants_do_not_fill_the_latin_square(tmp_path, capsys, fake_plugins):
    # lab.yaml: 2 counterbalanced blocks -> 2 orders; 3 participants cannot use them equally often
    text = LAB.read_text().replace("ids: [P01, P02, P03, P04]", "ids: [P01, P02, P03]")
    text = "\n".join(x for x in text.splitlines() if "calibration: calibration" not in x)
    path = write(tmp_path, "lab3.yaml", text.encode())
    assert main(["validate", str(path)]) == 0
    out = capsys.readouterr().out
    assert "warning       3 participants is not a multiple of the 2 block orders" in out and "(2 or 4 participants" in out
    balanced = write(tmp_path, "lab4.yaml", text.replace("ids: [P01, P02, P03]", "ids: [P01, P02, P03, P04]").encode())
    assert main(["validate", str(balanced)]) == 0
    assert "warning" not in capsys.readouterr().out
