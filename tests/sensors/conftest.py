"""Make `import sensors` mean the plugin package, not this test folder.

tests/conftest.py puts tests/ on sys.path (pytest's prepend import mode), so
this folder, tests/sensors/ with no __init__.py, becomes a namespace package
named `sensors` that shadows the editable-installed plugin (its finder runs
after the path finder). Import the real package once with tests/ hidden;
every later `import sensors.x` then uses its __path__.
"""

import importlib
import sys
from pathlib import Path

_TESTS = Path(__file__).resolve().parents[1]


def _real_sensors_package() -> None:
    mod = sys.modules.get("sensors")
    if mod is not None and getattr(mod, "__file__", None):
        return
    for name in [n for n in sys.modules if n == "sensors" or n.startswith("sensors.")]:
        del sys.modules[name]
    saved = list(sys.path)
    try:
        sys.path[:] = [p for p in sys.path if not p or Path(p).resolve() not in (_TESTS, _TESTS / "sensors")]
        importlib.invalidate_caches()
        importlib.import_module("sensors")
    finally:
        sys.path[:] = saved


_real_sensors_package()
