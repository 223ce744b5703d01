"""Seeds written to logs fit in 53 bits (exact in JavaScript readers); --resume still accepts logs
written with the 63-bit seeds of before, and continues them with their own seeds."""

from __future__ import annotations

import hashlib
import json
from types import SimpleNamespace

import pytest

from motorlab.errors import BadInput
from motorlab.logging import SessionLog
from motorlab.protocol.seeds import derive_seed, is_legacy_seed_of, trial_seed
from motorlab.scheduler.resume import prepare_resume


def _sha63(*parts):  # the rule of before, written out independently
    blob = json.dumps([parts[0], *[str(x) for x in parts[1:]]], separators=(",", ":")).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "big") >> 1


def test_new_seeds_are_the_top_53_bits_of_the_old_ones():
    for key in ("P01/main/r1/c-a/t001", "P02/b/r2/c-b/t010", "x"):
        old = _sha63(20160614, "P01", 1, key)
        new = trial_seed(20160614, "P01", 1, key)
        assert 0 <= new < 2**53 and float(new) == new  # exact as an IEEE double
        assert new == old >> 10
        assert trial_seed(20160614, "P01", 1, key, legacy=True) == old
        assert is_legacy_seed_of(old, new) and not is_legacy_seed_of(new, new)
    assert derive_seed(5, "P01", 1, "sensors") < 2**53


def _old_log(path, seed):
    log = SessionLog(path)
    log.metadata("session", {"participant": "P01"})
    for event in ("prepare", "end"):
        log.write("/trial", {"trial_index": 0, "trial_key": "P01/b/r1/c-x/t001", "event": event, "participant": "P01", "t_ns": 5,
                             "block": "b", "block_index": 0, "condition": "x", "practice": False, "repetition": 1, "seed": seed,
                             "outcome": {"end_reason": "all_down"}}, 5)
    log.close()


def test_resume_accepts_a_log_with_63_bit_seeds_and_says_so(tmp_path):
    key = "P01/b/r1/c-x/t001"
    plan = [SimpleNamespace(index=0, key=key, seed=trial_seed(7, "P01", 1, key)), SimpleNamespace(index=1, key="P01/b/r1/c-x/t002", seed=1)]
    base = tmp_path / "P01.mcap"
    _old_log(base, _sha63(7, "P01", 1, key))
    st = prepare_resume(base, "P01", plan)
    assert st.legacy_seeds and set(st.finished) == {0}
    _old_log(base, plan[0].seed)  # a new log: 53-bit seeds, nothing legacy
    st = prepare_resume(base, "P01", plan)
    assert not st.legacy_seeds and set(st.finished) == {0}
    _old_log(base, _sha63(8, "P01", 1, key))  # another study seed: refused as before
    with pytest.raises(BadInput, match="seed"):
        prepare_resume(base, "P01", plan)
