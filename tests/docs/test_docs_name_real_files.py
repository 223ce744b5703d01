"""Every repository path the docs name (`dir/.../file.ext` in backticks) exists."""

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DOCS = [REPO / "README.md", *sorted(REPO.glob("docs/*.md")), *sorted(REPO.glob("plugins/**/README.md")),
        *sorted(REPO.glob("examples/**/README.md")), *sorted(REPO.glob("analysis/**/README.md"))]
PATH = re.compile(r"`([A-Za-z0-9_.-]+(?:/[A-Za-z0-9_.-]+)+\.(?:py|md|yaml|toml|json|csv))`")


def test_paths_named_in_the_docs_exist():
    tops = {p.name for p in REPO.iterdir() if p.is_dir() and not p.name.startswith(".")}
    missing, named = [], 0
    for doc in DOCS:
        for m in PATH.finditer(doc.read_text(encoding="utf-8")):
            path = m.group(1)
            if path.split("/")[0] not in tops:
                continue  # a path relative to the page's own package, or an output name
            named += 1
            if not (REPO / path).exists():
                missing.append(f"{doc.relative_to(REPO)}: {path}")
    assert named > 20  # the check reads the docs it is meant to
    assert missing == [], "docs name files that do not exist: " + "; ".join(missing)


def test_numbers_the_docs_state_match_the_code():
    from motorlab.logging.writer import DEFAULT_CHUNK_BYTES, DEFAULT_FLUSH_INTERVAL_S
    from motorlab.protocol.models import Protocol

    running = (REPO / "docs" / "running.md").read_text(encoding="utf-8")
    m = re.search(r"The writer uses (\d+) KiB chunks, flushes every ([\d.]+) s", running)
    assert m and int(m.group(1)) * 1024 == DEFAULT_CHUNK_BYTES and float(m.group(2)) == DEFAULT_FLUSH_INTERVAL_S
    protocols = (REPO / "docs" / "protocols.md").read_text(encoding="utf-8")
    m = re.search(r"\| `seed` \| integer 0 \.\. 2\^(\d+)-1 \|", protocols)
    le = next(x.le for x in Protocol.model_fields["seed"].metadata if hasattr(x, "le"))
    assert m and 2 ** int(m.group(1)) - 1 == le
