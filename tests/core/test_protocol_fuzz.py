"""Property-based fuzzing: whatever the bytes, loading ends in a Protocol or a located ProtocolError.

Never another exception (that would be a traceback at the CLI), never an
unlocated message.
"""

from __future__ import annotations

import copy
import os
import re

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motorlab.protocol import Protocol, ProtocolError, load_protocol_bytes

from test_protocol_support import PILOT, FakeRig, FakeStar, fake_resolver

PILOT_TEXT = PILOT.read_text()
PILOT_LINES = PILOT_TEXT.splitlines()
PILOT_DATA = yaml.safe_load(PILOT_TEXT)
LOCATED = re.compile(r"^fuzz\.yaml:(\d+):(\d+): ")
# MOTORLAB_FUZZ_EXAMPLES=2000 for a longer hunt; the default keeps the suite fast.
FUZZ = settings(max_examples=int(os.environ.get("MOTORLAB_FUZZ_EXAMPLES", "100")), deadline=None, suppress_health_check=[HealthCheck.too_slow])


def outcome(data: bytes):
    """Protocol, or the ProtocolError after checking every issue is located inside the file."""
    try:
        return load_protocol_bytes(data, label="fuzz.yaml", base_dir=PILOT.parent, resolver=fake_resolver)
    except ProtocolError as err:
        assert err.issues
        # YAML also breaks lines at \r, NEL (U+0085), U+2028 and U+2029
        n_lines = len(re.findall("\r\n|[\n\r\x85\u2028\u2029]", data.decode("utf-8", "replace"))) + 1
        for issue in err.issues:
            m = LOCATED.match(str(issue))
            assert m, str(issue)
            assert 1 <= int(m.group(1)) <= n_lines + 1, (str(issue), n_lines)
            assert int(m.group(2)) >= 1
        return err


@FUZZ
@given(st.binary(max_size=400))
def test_random_bytes(data):
    result = outcome(data)
    assert isinstance(result, (Protocol, ProtocolError))


NASTY = ["", "-1", ".nan", "-.inf", "1e999", "!!python/object:os.system x", "[", "]", "{a: 1}", "yes", "~",
         '"unterminated', "&a x", "*a", "!!binary aGk=", "\t", "- x", "0x1F", "1:30", "2016-06-14", "{", "|",
         ">", "?", "%YAML 1.1", "---", "...", "'", "@", "`", "é", "\\x00", "a: b: c", "[1, [2, [3]]]", "1" + "0" * 400,
         "-" + "9" * 5000]


@FUZZ
@given(st.data())
def test_random_text_mutations_of_the_pilot(data):
    lines = list(PILOT_LINES)
    for _ in range(data.draw(st.integers(1, 4))):
        i = data.draw(st.integers(0, len(lines) - 1))
        op = data.draw(st.sampled_from(["delete", "duplicate", "value", "insert", "indent", "truncate"]))
        if op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "value" and ":" in lines[i]:
            key = lines[i].split(":", 1)[0]
            lines[i] = key + ": " + data.draw(st.sampled_from(NASTY))
        elif op == "insert":
            lines.insert(i, data.draw(st.sampled_from(NASTY + ["zzz: 1", "  extra: 2", "blocks: 3"])))
        elif op == "indent":
            lines[i] = " " * data.draw(st.integers(1, 3)) + lines[i]
        elif op == "truncate":
            lines[i] = lines[i][: data.draw(st.integers(0, max(0, len(lines[i]) - 1)))]
        if not lines:
            lines = [""]
    outcome("\n".join(lines).encode())


def _paths(node, prefix=()):
    """Every (path, value) in a plain YAML tree."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


ALL_PATHS = [p for p, _ in _paths(PILOT_DATA) if p]
MAPPING_PATHS = [p for p, v in _paths(PILOT_DATA) if isinstance(v, dict)]


def _get(tree, path):
    for part in path:
        tree = tree[part]
    return tree


def _dump(tree) -> bytes:
    return yaml.safe_dump(tree, sort_keys=False, allow_unicode=True).encode()


@FUZZ
@given(st.sampled_from(MAPPING_PATHS), st.text(st.characters(whitelist_categories=("Ll",)), min_size=1, max_size=8))
def test_inserted_unknown_key_is_always_an_error_naming_it(path, key):
    tree = copy.deepcopy(PILOT_DATA)
    parent = _get(tree, path)
    if key in parent:
        return
    parent[key] = 1
    result = outcome(_dump(tree))
    assert isinstance(result, ProtocolError)
    assert any(repr(key) in i.message and ("unknown" in i.message) for i in result.issues), str(result)


# Replacements of another type that no field accepts (null is left out: optional fields take it,
# an int is a valid float).
SWAPS = {bool: [1, "true", None], int: ["3", 3.5, True, [3]], float: ["3.0", True, {"x": 1}],
         str: [3, 2.5, ["x"], {"a": "b"}], list: ["x", 3, {"a": 1}], dict: ["x", 3, [1]]}


@FUZZ
@given(st.sampled_from(ALL_PATHS), st.data())
def test_type_swap_is_an_error(path, data):
    tree = copy.deepcopy(PILOT_DATA)
    parent = _get(tree, path[:-1])
    old = parent[path[-1]]
    if type(old) not in SWAPS:
        return
    new = data.draw(st.sampled_from(SWAPS[type(old)]))
    parent[path[-1]] = new
    result = outcome(_dump(tree))
    assert isinstance(result, ProtocolError), f"{path}: {old!r} -> {new!r} was accepted"
    assert any(i.path.startswith(_fmt(path)) for i in result.issues), str(result)


def _fmt(path) -> str:
    out = ""
    for p in path:
        out += f"[{p}]" if isinstance(p, int) else ("." if out else "") + p
    return out


@FUZZ
@given(st.sampled_from(ALL_PATHS))
def test_deleting_a_key_either_loads_or_names_the_missing_key(path):
    tree = copy.deepcopy(PILOT_DATA)
    parent = _get(tree, path[:-1])
    del parent[path[-1]]
    result = outcome(_dump(tree))
    if isinstance(result, ProtocolError):
        text = str(result)
        assert ("missing required key" in text or "too few items" in text or "either 'ids" in text
                or "exactly one" in text or "not finite" in text or "must contain" in text), text


@FUZZ
@given(st.text(max_size=300))
def test_random_unicode_text(text):
    outcome(text.encode("utf-8", "replace"))


YAML_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=10),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=6), children, max_size=4),
    max_leaves=20)


@settings(FUZZ, max_examples=max(1, FUZZ.max_examples // 2))
@given(st.dictionaries(st.sampled_from(sorted(PILOT_DATA) + ["x", "stdy"]), YAML_VALUES, max_size=8))
def test_random_well_formed_yaml_structures(tree):
    outcome(_dump(tree))


PLUGIN_NAMES = sorted({q.name for q in FakeStar.parameters})
SENSOR_NAMES = sorted({q.name for q in FakeRig.settings})


@FUZZ
@given(st.dictionaries(st.sampled_from(PLUGIN_NAMES + ["bogus"]), YAML_VALUES | st.integers(), max_size=4),
       st.dictionaries(st.sampled_from(SENSOR_NAMES + ["bogus"]), YAML_VALUES | st.integers(), max_size=3))
def test_random_plugin_parameter_values(params, settings_):
    tree = copy.deepcopy(PILOT_DATA)
    tree["target"]["params"] = params
    tree["blocks"][1]["conditions"][0]["params"] = dict(params)
    tree["sensors"][0]["settings"] = settings_
    result = outcome(_dump(tree))
    if isinstance(result, Protocol):  # accepted values must satisfy every declaration
        for name, value in params.items():
            assert next(q for q in FakeStar.parameters if q.name == name).check(value) is None
