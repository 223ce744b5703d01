"""Fixtures: scripted sessions (known hits and misses) logged by the platform's SessionLog."""

from __future__ import annotations

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

from unittest import mock  # noqa: E402

import pytest  # noqa: E402

from scripted_session import scripted_session as _write_scripted  # noqa: E402


def scripted_session(path, participant, seed):
    # fsync durability is the logger's business, tested there; here it only costs
    # seconds when the disk is busy with other engineers' tests.
    with mock.patch("os.fsync"):
        return _write_scripted(path, participant=participant, seed=seed)


@pytest.fixture(scope="session")
def scripted(tmp_path_factory):
    """One participant's scripted session: (path, ScriptedSession with the ground truth)."""
    path = tmp_path_factory.mktemp("logs") / "P01_session.mcap"
    return path, scripted_session(path, participant="P01", seed=0)


@pytest.fixture(scope="session")
def two_sessions(tmp_path_factory):
    """Two participants in one directory: (dir, [(path, truth), ...])."""
    folder = tmp_path_factory.mktemp("study")
    out = []
    for participant, seed in (("P01", 0), ("P02", 1)):
        path = folder / f"{participant}_session.mcap"
        out.append((path, scripted_session(path, participant=participant, seed=seed)))
    return folder, out
