"""`platform` start-up stays light: registering every subcommand imports no heavy library.

Subcommand modules import pandas, matplotlib, OpenCV, pygame ... inside their
command function, so `platform plugins`, `platform validate` and `--help` do
not pay for the analysis or video stacks. Checked in a fresh interpreter.
"""

from __future__ import annotations

import json
import subprocess
import sys

HEAVY = ("pandas", "matplotlib", "cv2", "pygame", "av", "pyarrow", "sympy")


def test_registering_every_command_imports_no_heavy_library():
    code = (
        "import json, sys\n"
        "from motorlab.cli import build_parser\n"
        "p = build_parser()\n"
        "print(json.dumps({'broken': p.get_default('_broken_commands'), 'loaded': sorted(sys.modules)}))\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True)
    out = json.loads(r.stdout.strip().splitlines()[-1])
    assert out["broken"] == {}
    loaded = set(out["loaded"])
    assert "motorlab_analysis.commands.report" in loaded and "deathstar.commands.simulate" in loaded
    assert sorted(m for m in HEAVY if m in loaded) == []


def test_output_into_a_closed_pipe_ends_without_a_traceback():
    """`platform plugins | head -1`: the reader goes away after a line; the command
    stops quietly (exit 1, "anything else") instead of printing a BrokenPipeError."""
    p = subprocess.Popen([sys.executable, "-m", "motorlab.cli", "plugins"], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, bufsize=0)
    p.stdout.read(1)  # the first byte of the table, then hang up
    p.stdout.close()
    _, err = p.communicate(timeout=120)
    assert b"Traceback" not in err and b"BrokenPipe" not in err, err.decode()
    assert p.returncode in (0, 1)
