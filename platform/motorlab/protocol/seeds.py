"""Deterministic seeds from labels (never Python's salted hash())."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np


def derive_seed(study_seed: int, *labels: Any) -> int:
    """A 63-bit seed from the study seed and labels (participant, session, trial key...).

    SHA-256 of a canonical JSON encoding: identical on every machine and
    Python version, and independent of the order other seeds were drawn in.
    """
    blob = json.dumps([int(study_seed), *[str(x) for x in labels]], separators=(",", ":")).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "big") >> 1


def rng(study_seed: int, *labels: Any) -> np.random.Generator:
    return np.random.default_rng(derive_seed(study_seed, *labels))
