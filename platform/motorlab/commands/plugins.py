"""`platform plugins`: list installed target, sensor and model-extension plugins."""

from __future__ import annotations

from ..command_spec import Command
from ..registry import available


def run(args) -> int:
    rows = []
    for kind in ("target", "sensor", "model_extension"):
        for info in sorted(available(kind).values(), key=lambda i: i.name):
            rows.append((kind.replace("_", "-"), info.name, f"{info.distribution} {info.version}", info.value))
    if not rows:
        print("no plugins installed")
        return 0
    widths = [max(len(r[i]) for r in rows + [("KIND", "NAME", "DISTRIBUTION", "OBJECT")]) for i in range(4)]
    for r in [("KIND", "NAME", "DISTRIBUTION", "OBJECT")] + rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0


COMMAND = Command(
    "plugins",
    help="list installed plugins and their distributions",
    run=run,
)
register = COMMAND.register
