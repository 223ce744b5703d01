"""Deterministic seeds from labels (never Python's salted hash())."""

from __future__ import annotations

import hashlib
import json
from typing import Any

import numpy as np


# Seeds written to logs fit in 53 bits, so JavaScript readers (Foxglove included), whose
# numbers are IEEE doubles, read them exactly. Logs written before used 63-bit seeds.
SEED_BITS = 53
_LEGACY_BITS = 63


def _hash63(study_seed: int, *labels: Any) -> int:
    blob = json.dumps([int(study_seed), *[str(x) for x in labels]], separators=(",", ":")).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "big") >> 1


def derive_seed(study_seed: int, *labels: Any, legacy: bool = False) -> int:
    """A 53-bit seed from the study seed and labels (participant, session, trial key...).

    SHA-256 of a canonical JSON encoding: identical on every machine and
    Python version, and independent of the order other seeds were drawn in.
    ``legacy``: the 63-bit seed logs held before (its top 53 bits are the
    new seed), so ``--resume`` continues such a session with its own seeds.
    """
    h = _hash63(study_seed, *labels)
    return h if legacy else h >> (_LEGACY_BITS - SEED_BITS)


def trial_seed(study_seed: int, participant: str, session: int, key: str, legacy: bool = False) -> int:
    """The seed of one planned trial."""
    return derive_seed(study_seed, participant, session, key, legacy=legacy)


def is_legacy_seed_of(logged: int, seed: int) -> bool:
    """True when ``logged`` is the pre-53-bit form of ``seed`` (a log written before)."""
    return logged >= 2**SEED_BITS and logged >> (_LEGACY_BITS - SEED_BITS) == seed


def rng(study_seed: int, *labels: Any) -> np.random.Generator:
    """A generator for orders (blocks, conditions); its seed is never logged, so it keeps the
    63-bit form and every study keeps the orders it always had."""
    return np.random.default_rng(_hash63(study_seed, *labels))
