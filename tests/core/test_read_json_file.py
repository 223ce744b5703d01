"""motorlab.cliargs.read_json_file: the one reader of user-named JSON files (calibration, homography,
model-extension files); every failure names the file, what it is, and how to fix it."""

import pytest

from motorlab.cliargs import read_json_file
from motorlab.errors import BadInput


def test_reads_the_document(tmp_path):
    (tmp_path / "a.json").write_text('{"x": [1, 2]}', encoding="utf-8")
    assert read_json_file(tmp_path / "a.json", "demo file") == {"x": [1, 2]}


@pytest.mark.parametrize("make, expected", [
    (lambda p: None, r"demo file not found; run the demo"),
    (lambda p: p.mkdir(), r"cannot read the demo file \(Is a directory\); run the demo"),
    (lambda p: p.write_text('{"x": [1,'), r"demo file is not valid JSON \(line 1, column 10: Expecting value\); run the demo"),
    (lambda p: p.write_bytes(b"\xff\xfe{}"), r"demo file is not valid JSON \(not UTF-8 text: invalid start byte at byte 0\); run the demo"),
])
def test_failures_name_the_file_what_it_is_and_the_fix(tmp_path, make, expected):
    path = tmp_path / "a.json"
    make(path)
    with pytest.raises(BadInput, match=rf"^{path}: {expected}$"):
        read_json_file(path, "demo file", fix="run the demo")
