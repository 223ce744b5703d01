"""Shared fixtures: the reference data the tests read, shipped in tests/data (no absolute paths)."""

from pathlib import Path

import pytest

DATA = Path(__file__).resolve().parent / "data"  # reference data shipped in the repository (tests/data/README.md)


def _data_dir(name: str) -> Path:
    path = DATA / name
    # A reference test never skips: missing data is a broken checkout, and fails loudly.
    assert path.is_dir(), f"{path} is missing: the tests' reference data must ship in tests/data"
    return path


@pytest.fixture
def simulate_reference() -> Path:
    """events.csv + reference.csv: the baseline trajectory from an independent DOP853 derivation."""
    return _data_dir("simulate-reference")


@pytest.fixture
def dataset_coulomb() -> Path:
    """The public measured dataset with Coulomb friction 0.5 N m hidden in it."""
    return _data_dir("dataset-coulomb")
