"""load_protocol: valid files load; every kind of bad file gives located, complete errors."""

from __future__ import annotations

import re
import shutil

import pytest
import yaml

from motorlab.errors import BadInput
from motorlab.protocol import ProtocolError, load_protocol, load_protocol_bytes
from motorlab.protocol import yamlsafe

from test_protocol_support import LAB, PILOT, TABLE1, fake_resolver

LOCATED = re.compile(r"^\S+:(\d+):(\d+): ")


def load_text(text: str | bytes, tmp_path=None, name="p.yaml"):
    data = text.encode() if isinstance(text, str) else text
    base = tmp_path if tmp_path is not None else PILOT.parent
    return load_protocol_bytes(data, label=name, base_dir=base, resolver=fake_resolver)


def errors_of(text, tmp_path=None) -> ProtocolError:
    with pytest.raises(ProtocolError) as info:
        load_text(text, tmp_path)
    err = info.value
    assert isinstance(err, BadInput)
    assert err.issues, "a ProtocolError must list its problems"
    for issue in err.issues:
        assert LOCATED.match(str(issue)), str(issue)
    return err


def line_of(text: str, needle: str, nth: int = 1) -> int:
    """1-based line of the nth occurrence of needle: independent of the loader."""
    hits = [i + 1 for i, ln in enumerate(text.splitlines()) if needle in ln]
    return hits[nth - 1]


PILOT_TEXT = PILOT.read_text()


def test_pilot_loads_with_declared_plugins():
    p = load_protocol(PILOT, resolver=fake_resolver)
    assert p.study == "pilot"
    assert p.target.plugin == "deathstar" and [s.plugin for s in p.sensors] == ["simulated_rig"]
    assert [b.name for b in p.blocks] == ["practice", "main"]
    assert p.blocks[0].practice and not p.blocks[1].practice
    assert p.trial.timeout_s == 8.0 and p.trial.end_condition == "all_down"
    assert p.display.fps == 60
    assert p.source_path == PILOT.resolve() and p.source_text == PILOT_TEXT
    assert p.resolved()["blocks"][1]["conditions"][2]["params"] == {"b1": 3.0, "b2": 3.0}


def test_lab_fails_only_on_the_missing_calibration_file_and_says_how_to_fix_it():
    err = errors_of(LAB.read_text())
    assert len(err.issues) == 1, str(err)
    issue = err.issues[0]
    assert issue.path == "sensors[0].calibration"
    assert issue.line == line_of(LAB.read_text(), "calibration: calibration/camera.json")
    assert "camera.json" in issue.message and "platform calibrate" in issue.valid


def test_lab_loads_when_calibration_and_referenced_files_exist(tmp_path):
    shutil.copy(LAB, tmp_path / "lab.yaml")
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "camera.json").write_text('{"homography": [[1,0,0],[0,1,0],[0,0,1]]}')
    (tmp_path / "mask.png").write_bytes(b"png")  # FakeCamera's declared path setting default is not checked
    p = load_protocol(tmp_path / "lab.yaml", resolver=fake_resolver)
    assert p.display.fullscreen is True
    assert p.calibration_path(0) == (tmp_path / "calibration" / "camera.json").resolve()


def test_calibration_file_must_be_a_json_object(tmp_path):
    (tmp_path / "calibration").mkdir()
    (tmp_path / "calibration" / "camera.json").write_text("[1, 2")
    err = errors_of(LAB.read_text(), tmp_path)
    assert "not readable JSON" in err.issues[0].message


def test_every_error_is_reported_at_once_with_line_path_value_and_valid_choices():
    text = (PILOT_TEXT
            .replace("fps: 60", "fps: 0")
            .replace("timeout_s: 8.0", "timeout_s: -3")
            .replace("end_condition: all_down", "end_condition: all-down")
            .replace("order: random", "order: shuffled")
            .replace("b1: 3.0       # N m s", "bb1: 3.0      # N m s")
            .replace("b2: 3.0", "b2: -1.0"))
    err = errors_of(text)
    by_path = {i.path: i for i in err.issues}
    assert set(by_path) == {"display.fps", "trial.timeout_s", "trial.end_condition", "blocks[1].order",
                            "blocks[1].conditions[2].params.bb1", "blocks[1].conditions[2].params.b2"}, str(err)
    assert by_path["display.fps"].line == line_of(text, "fps: 0")
    # one style for schema and plugin errors: what is wrong, the value with its type, valid: ...
    assert by_path["display.fps"].message == "below the minimum: got 0 (an integer)"
    assert by_path["display.fps"].valid == "an integer >= 1 and <= 480"
    assert by_path["trial.timeout_s"].valid == "a finite number > 0 and <= 600 (s)"
    assert by_path["trial.timeout_s"].line == line_of(text, "timeout_s: -3")
    ec = by_path["trial.end_condition"]
    assert "did you mean 'all_down'" in ec.message and "timeout" in ec.valid
    assert "random" in by_path["blocks[1].order"].valid
    bb1 = by_path["blocks[1].conditions[2].params.bb1"]
    assert bb1.line == line_of(text, "bb1: 3.0") and "did you mean 'b1'" in bb1.message
    assert "shot_to_departure_s" in bb1.valid
    b2 = by_path["blocks[1].conditions[2].params.b2"]
    assert b2.message == "below the minimum: got -1.0 (a number)" and ">= 0" in b2.valid
    assert b2.context == "block main, condition high-damping"  # the names behind the indices
    assert "blocks[1].conditions[2].params.b2 (block main, condition high-damping): below the minimum" in str(err)
    # the whole message lists them, sorted by line
    lines = [int(m.group(1)) for m in re.finditer(r"p\.yaml:(\d+):", str(err))]
    assert lines == sorted(lines) and len(lines) == 6


def test_misspelt_key_gets_did_you_mean_at_the_key():
    text = PILOT_TEXT.replace("\nblocks:", "\nblokcs:").replace("  iti_s: 1.0", "  itis: 1.0")
    err = errors_of(text)
    msgs = {i.path: i for i in err.issues}
    assert "did you mean 'blocks'" in msgs["blokcs"].message
    assert msgs["blokcs"].line == line_of(text, "blokcs:") and msgs["blokcs"].column == 1
    assert "did you mean 'iti_s'" in msgs["trial.itis"].message
    assert "missing required key 'blocks'" in msgs["blocks"].message


def test_misspelt_plugin_name_gets_did_you_mean_from_the_real_registry():
    """The real registry knows the declared entry points even before the plugins are written."""
    text = PILOT_TEXT.replace("plugin: deathstar", "plugin: deathstr").replace("plugin: simulated_rig",
                                                                                "plugin: simulated_rg")
    with pytest.raises(ProtocolError) as info:
        load_protocol_bytes(text.encode(), label="p.yaml", base_dir=PILOT.parent)  # default resolver
    by_path = {i.path: i for i in info.value.issues}
    assert "did you mean 'deathstar'" in by_path["target.plugin"].message
    assert "did you mean 'simulated_rig'" in by_path["sensors[0].plugin"].message
    assert by_path["target.plugin"].line == line_of(text, "plugin: deathstr")


def test_unknown_sensor_setting_and_bad_type_in_settings():
    text = PILOT_TEXT.replace("settings: {}", "settings: {hit_rate: 3, aim_sd_px: wide}")
    err = errors_of(text)
    by_path = {i.path: i for i in err.issues}
    assert "did you mean 'hit_rate_hz'" in by_path["sensors[0].settings.hit_rate"].message
    assert "not a number" in by_path["sensors[0].settings.aim_sd_px"].message


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf", "1e999", ".NaN"])
def test_non_finite_numbers_are_errors_everywhere(value):
    for old, path in (("timeout_s: 8.0", "trial.timeout_s"), ("b1: 3.0", "blocks[1].conditions[2].params.b1")):
        err = errors_of(PILOT_TEXT.replace(old, old.split(":")[0] + ": " + value))
        issue = {i.path: i for i in err.issues}[path]
        assert "finite" in issue.message


def test_non_finite_in_an_undeclared_place_is_still_caught():
    err = errors_of(PILOT_TEXT.replace("seed: 20160614", "seed: 20160614\nextra_unknown: [1, .nan]"))
    assert any("finite" in i.message and i.path == "extra_unknown[1]" for i in err.issues)


def test_duplicate_keys_are_errors_at_the_second_occurrence():
    text = PILOT_TEXT.replace("  iti_s: 1.0", "  iti_s: 1.0\n  iti_s: 2.0")
    err = errors_of(text)
    dup = [i for i in err.issues if "duplicate key 'iti_s'" in i.message]
    assert len(dup) == 1 and dup[0].line == line_of(text, "iti_s: 2.0") and dup[0].path == "trial.iti_s"


@pytest.mark.parametrize("tagged", ["!!python/object/apply:os.system ['echo hi']", "!!binary aGk=",
                                    "!custom 3", "!!set {a, b}", "!!timestamp 2001-12-14"])
def test_yaml_tags_are_errors_and_construct_nothing(tagged, tmp_path):
    err = errors_of(PILOT_TEXT.replace("description: >", f"extra: {tagged}\ndescription: >"))
    assert any("tag" in i.message and i.line == line_of(PILOT_TEXT, "description: >") for i in err.issues), str(err)


def test_anchors_and_merge_keys_work_but_alias_bombs_are_stopped():
    text = PILOT_TEXT.replace("  timeout_s: 8.0", "  timeout_s: &t 8.0").replace("  iti_s: 1.0", "  iti_s: *t")
    p = load_text(text)
    assert p.trial.iti_s == 8.0
    bomb = "a: &a [x, x, x, x, x, x, x, x, x, x]\n" + "".join(
        f"{chr(98 + i)}: &{chr(98 + i)} [{', '.join([f'*{chr(97 + i)}'] * 10)}]\n" for i in range(8))
    err = errors_of(bomb)
    assert "alias" in str(err) and len(err.issues) == 1


@pytest.mark.parametrize("data,needle", [
    (b"", "empty"),
    (b"   \n\n# only a comment\n", "top level must be a mapping"),
    (b"\x89PNG\r\n\x1a\n\x00\x00\x00\rIHDR", "UTF-8"),
    (b"study: caf\xe9\n", "UTF-8"),
    (b"study: a\x00b\n", "binary"),
    (b"- a\n- b\n", "got a list"),
    (b"42\n", "got the value 42"),
    (b"study: [unclosed\n", "syntax"),
    (b"a: 1\n---\nb: 2\n", "more than one YAML document"),
    (b"a: " + b"[" * 200 + b"]" * 200 + b"\n", "nested more than"),
    (b"a: &x [*x]\n", "recursive"),
    (b"a: *nope\n", "refers to no anchor"),
    (b"study: \x07bell\n", "cannot read YAML"),
])
def test_unusable_files_give_one_located_error(data, needle):
    err = errors_of(data)
    assert needle in str(err), str(err)


def test_comment_only_file_is_not_a_crash():
    # A YAML stream with no document at all.
    assert yamlsafe.parse("# nothing\n")[0] is None


def test_huge_file_is_refused_before_parsing(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_bytes(b"study: pilot\n" + b"# padding\n" * (yamlsafe.MAX_BYTES // 10 + 10))
    with pytest.raises(ProtocolError) as info:
        load_protocol(big, resolver=fake_resolver)
    assert "at most 1048576 bytes" in str(info.value)


def test_missing_file_and_directory_are_bad_input(tmp_path):
    for path, needle in ((tmp_path / "nope.yaml", "no such file"), (tmp_path, "directory")):
        with pytest.raises(ProtocolError) as info:
            load_protocol(path, resolver=fake_resolver)
        assert needle in str(info.value) and str(path) in str(info.value)


def test_wrong_types_are_named_without_coercion():
    text = (PILOT_TEXT.replace("seed: 20160614", 'seed: "20160614"')
            .replace("fullscreen: false", "fullscreen: 1")
            .replace("repetitions: 2      # 2 practice", "repetitions: two  # 2 practice")
            .replace("\nblocks:\n", "\nblocks:\n  - just a string\n", 1))
    err = errors_of(text)
    paths = {i.path for i in err.issues}
    assert {"seed", "display.fullscreen", "blocks[1].repetitions", "blocks[0]"} <= paths, str(err)


def test_participants_and_screens_need_exactly_one_form():
    both = PILOT_TEXT.replace("  count: 2\n", "  count: 2\n  ids: [A, B]\n")
    assert "either 'ids" in str(errors_of(both))
    dup = PILOT_TEXT.replace("  count: 2\n  prefix: P             # -> P01, P02\n", "  ids: [A, B, A]\n")
    assert "repeated: A" in str(errors_of(dup))
    scr = PILOT_TEXT.replace("    duration_s: 1.0\n  between_blocks", "    duration_s: 1.0\n    wait_for_hit: true\n  between_blocks")
    err = errors_of(scr)
    assert err.issues[0].path == "screens.welcome" and "exactly one" in err.issues[0].message


def test_cross_field_rules():
    text = (PILOT_TEXT.replace("method: fixed", "method: latin_square\n  blocks: [main, mian]")
            .replace("name: long-delay", "name: short-delay")
            .replace('output: "runs/{study}/{participant}/session-{session}.mcap"', 'output: "runs/{study}/{sesion}.txt"')
            .replace("Next: {next_block}", "Next: {nextblock}"))
    err = errors_of(text)
    msgs = "\n".join(str(i) for i in err.issues)
    assert "no block named 'mian' (did you mean 'main'?)" in msgs
    assert "condition name 'short-delay' is used twice" in msgs
    assert "unknown placeholder {sesion} (did you mean 'session'?)" in msgs
    assert "must contain {participant}" in msgs and "'.mcap'" in msgs
    assert "unknown placeholder {nextblock}" in msgs


def test_keys_that_yaml_would_read_as_booleans_stay_names():
    err = errors_of(PILOT_TEXT.replace("seed: 20160614", "seed: 20160614\nyes: 1\n1: 2"))
    assert {"yes", "1"} <= {i.path for i in err.issues}


def test_round_trip_of_resolved_protocol_is_valid_yaml_and_reloads():
    p = load_text(PILOT_TEXT)
    again = load_text(yaml.safe_dump(p.resolved(), sort_keys=False))
    assert again.resolved() == p.resolved()


def test_trial_cap():
    text = PILOT_TEXT.replace("  - name: main\n    repetitions: 2", "  - name: main\n    repetitions: 1000").replace(
        "      - name: high-damping\n", "      - name: high-damping\n        weight: 50\n")
    err = errors_of(text)
    cap = [i for i in err.issues if i.path == "blocks"]
    assert len(cap) == 1 and "52002 trials per session" in cap[0].message and "20000" in cap[0].valid


def test_yaml_booleans_where_text_is_expected_get_a_quoting_hint():
    err = errors_of(PILOT_TEXT.replace("  count: 2\n  prefix: P             # -> P01, P02\n", "  ids: [P01, no]\n"))
    issue = err.issues[0]
    assert issue.path == "participants.ids[1]" and "quotes" in issue.message and "False" in issue.message


def test_integers_too_large_for_a_float_are_errors_not_crashes():
    big = "1" + "0" * 400
    err = errors_of(PILOT_TEXT.replace("b1: 3.0", "b1: " + big).replace("timeout_s: 8.0", "timeout_s: " + big))
    by_path = {i.path: i for i in err.issues}
    assert "not a usable number" in by_path["blocks[1].conditions[2].params.b1"].message
    assert "trial.timeout_s" in by_path


@pytest.mark.parametrize("template", ["runs/{participant:d}.mcap", "runs/{participant!r}.mcap",
                                      "runs/{participant:>999999999}.mcap", "runs/{participant[0]}.mcap",
                                      "runs/{participant}}.mcap", "runs/{0}.mcap", "runs/{}.mcap"])
def test_output_templates_that_would_fail_when_filled_in_are_refused(template):
    err = errors_of(PILOT_TEXT.replace('"runs/{study}/{participant}/session-{session}.mcap"', repr(template)))
    assert any(i.path == "output" for i in err.issues), str(err)


def test_a_schema_error_does_not_hide_the_cross_field_errors():
    """Issue 11: an unknown key and a misspelt block name in counterbalance.blocks, reported together."""
    text = (PILOT_TEXT.replace("  iti_s: 1.0", "  iti_s: 1.0\n  itti_s: 2.0")
            .replace("method: fixed ", "method: latin_square\n  blocks: [practice, mian]  "))
    err = errors_of(text)
    by_path = {i.path: i for i in err.issues}
    assert set(by_path) == {"trial.itti_s", "counterbalance.blocks[1]"}, str(err)
    assert "no block named 'mian' (did you mean 'main'?)" in by_path["counterbalance.blocks[1]"].message
    assert by_path["counterbalance.blocks[1]"].valid == "practice, main"
    assert by_path["counterbalance.blocks[1]"].line == line_of(text, "blocks: [practice, mian]")


@pytest.mark.parametrize("template", ["../../../../x/{participant}.mcap", "runs/../../{participant}.mcap",
                                      "/tmp/x/{participant}.mcap", "~/x/{participant}.mcap"])
def test_an_output_template_that_leaves_the_out_folder_is_refused(template):
    err = errors_of(PILOT_TEXT.replace('"runs/{study}/{participant}/session-{session}.mcap"', repr(template)))
    (issue,) = [i for i in err.issues if i.path == "output"]
    assert "--out" in issue.message and repr(template) in issue.message and "a relative path" in issue.valid


def test_output_path_never_leaves_the_base_folder_even_for_a_model_built_in_code(tmp_path):
    from motorlab.protocol import output_path

    p = load_text(PILOT_TEXT)
    assert output_path(p, "P01", 1, tmp_path) == tmp_path / "runs" / "pilot" / "P01" / "session-1.mcap"
    escaping = p.model_copy(update={"output": "../{participant}.mcap"})
    with pytest.raises(BadInput, match="outside the --out folder"):
        output_path(escaping, "P01", 1, tmp_path)
