"""`platform/` must stay a source root: `import platform` is the standard library.

Lives in tests/core/, not tests/: a test module directly in tests/ would put
tests/ on sys.path, where tests/sensors/ shadows the installed `sensors` package.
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
