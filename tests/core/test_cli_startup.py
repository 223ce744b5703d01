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
