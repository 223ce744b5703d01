"""Fixtures for the runtime tests: headless SDL, the example plugin installed, protocol paths."""

from __future__ import annotations

import os
import subprocess
import sys
from importlib.metadata import PackageNotFoundError, distribution
from pathlib import Path

import pytest

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

REPO = Path(__file__).resolve().parents[2]
DATA = Path(__file__).resolve().parent / "data"
EXAMPLE = REPO / "examples" / "swinging_plate"


TEST_DOUBLES = REPO / "examples" / "test_doubles"  # registers scripted_hits, kept out of the product's entry points
EXAMPLES = {"motorlab-swinging-plate": EXAMPLE, "motorlab-test-doubles": TEST_DOUBLES}


def _installed_from_here(dist_name: str, folder: Path) -> bool:
    try:
        dist = distribution(dist_name)
    except PackageNotFoundError:
        return False
    text = dist.read_text("direct_url.json") or ""
    return folder.as_uri() in text


@pytest.fixture(scope="session")
def example_plugin():
    """examples/swinging_plate and examples/test_doubles (the scripted hit source the example's
    protocols shoot with) installed the way a third party would (pip install -e).

    What the user installed already (the README's `pip install -e examples/swinging_plate`) is
    used and kept. The rest is installed for this test session and uninstalled at its end: the
    tests leave the user's environment as they found it.
    """
    missing = {name: folder for name, folder in EXAMPLES.items() if not _installed_from_here(name, folder)}
    if missing:
        args = [a for folder in missing.values() for a in ("-e", str(folder))]
        r = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", *args],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        import importlib
        import site
        import sysconfig

        # A running interpreter reads .pth files only at start-up: process the new
        # one (it installs the editable finder) so this process can import it too.
        site.addsitedir(sysconfig.get_paths()["purelib"])
        importlib.invalidate_caches()
    import swinging_plate  # noqa: F401  (fails loudly here, not in every test)

    yield "swinging_plate"
    if missing:
        subprocess.run([sys.executable, "-m", "pip", "uninstall", "-q", "-y", *missing],
                       capture_output=True, text=True)


@pytest.fixture(scope="session")
def data_root() -> Path:
    """tests/core/data: the runtime tests' protocols."""
    return DATA


def _platform_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("platform")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "motorlab.cli"]


@pytest.fixture(scope="session")
def platform_cmd() -> list[str]:
    """The `platform` console script of this interpreter's environment."""
    return _platform_cmd()
