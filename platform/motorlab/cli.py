"""The `platform` command.

Subcommands are found through the ``motorlab.commands`` entry-point group;
each entry point is a ``register(subparsers)`` function that adds its parser
and sets ``func`` (returning an exit code): for the commands shipped here,
the ``register`` of a declared :class:`motorlab.command_spec.Command`. Exit codes (docs/spec/cli.md):
0 success, 2 bad input (one paragraph on stderr, no traceback), 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys
import textwrap
from importlib.metadata import entry_points

from . import __version__
from .errors import BadInput


class _Parser(argparse.ArgumentParser):
    """argparse exits 2 on bad options already; keep its message one paragraph."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.print_usage(sys.stderr)
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """Build the parser; with ``only``, import just that subcommand's module
    (start-up stays fast however heavy the other commands' imports are)."""
    parser = _Parser(
        prog="platform",
        description="Experiment platform for motor-control studies on reactive moving targets.",
    )
    parser.add_argument("--version", action="version", version=f"platform (motorlab) {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    broken: dict[str, str] = {}  # command name -> why its module failed to load
    eps = sorted(entry_points(group="motorlab.commands"), key=lambda e: e.name)
    if only is not None and any(ep.name == only for ep in eps):
        eps = [ep for ep in eps if ep.name == only]
    for ep in eps:
        try:
            ep.load()(sub)
        except Exception as exc:  # one broken plugin must not take the whole CLI down
            broken[ep.name] = f"{ep.name} ({ep.value}): {type(exc).__name__}: {exc}"
    parser.set_defaults(_broken_commands=broken)
    return parser


def fail_bad_input(message: str) -> int:
    """One wrapped paragraph on stderr; a message laid out in lines (a list of problems) keeps its lines."""
    text = str(message).strip()
    print("error: " + (text if "\n" in text else textwrap.fill(text, width=100)), file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    argv = sys.argv[1:] if argv is None else list(argv)
    first = next((a for a in argv if not a.startswith("-")), None)
    parser = build_parser(only=first)
    broken = parser.get_default("_broken_commands")
    if first in broken:
        print(f"error: the '{first}' command failed to load: {broken[first]}", file=sys.stderr)
        return 1
    args = parser.parse_args(argv)
    if not getattr(args, "command", None):
        parser.print_help()
        for b in args._broken_commands.values():
            print(f"warning: command plugin failed to load: {b}", file=sys.stderr)
        return 2
    try:
        rc = args.func(args)
    except BadInput as exc:
        return fail_bad_input(str(exc))
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (`platform plugins | head`): no traceback; stdout is
        # pointed at devnull so that the interpreter's final flush does not raise again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    return int(rc or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
