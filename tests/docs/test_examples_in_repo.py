"""The README's 'try it' inputs are in the repository and are the data the tests verify."""

from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
EXAMPLES = REPO / "examples" / "data"
TESTS = REPO / "tests" / "data"
PAIRS = {"simulate": "simulate-reference", "dataset-coulomb": "dataset-coulomb"}


@pytest.mark.parametrize("example, tested", sorted(PAIRS.items()))
def test_example_inputs_are_byte_identical_to_the_verified_test_data(example, tested):
    ours = sorted(p.relative_to(EXAMPLES / example) for p in (EXAMPLES / example).rglob("*") if p.is_file())
    theirs = sorted(p.relative_to(TESTS / tested) for p in (TESTS / tested).rglob("*") if p.is_file())
    assert ours and ours == theirs
    for rel in ours:
        assert (EXAMPLES / example / rel).read_bytes() == (TESTS / tested / rel).read_bytes(), rel


def test_docs_and_help_cite_the_contracts_inside_the_repository():
    for name in ("cli.md", "measured-data.md", "lsl.md"):
        assert (REPO / "docs" / "spec" / name).is_file(), name
    cited = []
    for path in list(REPO.glob("*.md")) + [p for d in ("docs", "platform", "plugins", "analysis") for p in (REPO / d).rglob("*")
                                            if p.suffix in (".md", ".py")]:
        if "shared/spec" in path.read_text(encoding="utf-8", errors="replace"):
            cited.append(str(path.relative_to(REPO)))
    assert cited == [], "these still point outside the repository: " + ", ".join(cited)
