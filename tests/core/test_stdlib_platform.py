"""`platform/` must stay a source root: `import platform` is the standard library.

Also: the plugin packages are the installed ones, not test folders of the
same name (tests/__init__.py keeps tests/ itself off sys.path), so that
`python -m pytest tests/core` alone imports the real `sensors`.
"""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_no_platform_package_init():
    assert not (ROOT / "platform" / "__init__.py").exists()


def test_import_platform_is_stdlib_from_repo_root():
    code = "import platform, sys; print(platform.__file__); print(platform.python_version())"
    res = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    first = res.stdout.splitlines()[0]
    assert str(ROOT / "platform") not in first
    assert "python3" in first.lower() or "lib" in first.lower()
    assert res.stdout.splitlines()[1] == ".".join(map(str, sys.version_info[:3]))


def test_import_platform_is_stdlib_inside_pytest():
    import platform

    assert hasattr(platform, "python_version")
    assert not str(Path(platform.__file__).resolve()).startswith(str(ROOT / "platform"))


def test_plugin_packages_are_not_shadowed_by_test_folders():
    # tests/sensors and tests/deathstar must never stand in for the plugins
    # (they did when tests/ was on sys.path: a namespace package without __file__).
    import deathstar
    import sensors

    for mod, folder in ((sensors, "sensors"), (deathstar, "deathstar")):
        assert mod.__file__ is not None, f"{mod.__name__} is a namespace package from {list(mod.__path__)}"
        assert Path(mod.__file__).resolve() == (ROOT / "plugins" / folder / "__init__.py").resolve()
