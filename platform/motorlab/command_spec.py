"""A `platform` subcommand as data: its name, help, arguments and the function it runs.

Every command module declares one :class:`Command` and exposes its
``register`` as the ``motorlab.commands`` entry point; :func:`add_command`
is the one place that turns a declaration into an argparse parser. An
:class:`Arg` holds exactly the words of one ``add_argument`` call, so a
declaration reads like the argparse it becomes and supports every argparse
keyword. Imports nothing heavy: the CLI loads every declaration at start-up.

A plugin may still register a plain ``register(subparsers)`` function of
its own (motorlab.cli calls whatever the entry point gives it).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import Any, Callable, Sequence


class Arg:
    """One ``parser.add_argument(*flags, **options)`` call, kept as data."""

    __slots__ = ("flags", "options")

    def __init__(self, *flags: str, **options: Any) -> None:
        if not flags:
            raise ValueError("Arg needs a positional name or at least one option string such as '--out'")
        self.flags = flags
        self.options = options

    def add_to(self, parser: Any) -> None:
        parser.add_argument(*self.flags, **self.options)

    def __repr__(self) -> str:
        return f"Arg{self.flags!r}"


class OneOf:
    """Arguments of which at most one may be given (an argparse mutually exclusive group)."""

    __slots__ = ("args",)

    def __init__(self, *args: Arg) -> None:
        self.args = args

    def add_to(self, parser: Any) -> None:
        group = parser.add_mutually_exclusive_group()
        for arg in self.args:
            arg.add_to(group)

    def __repr__(self) -> str:
        return f"OneOf{self.args!r}"


@dataclass(frozen=True)
class Command:
    """A subcommand: ``run(args)`` returns its exit code (None counts as 0)."""

    name: str
    help: str
    run: Callable[[argparse.Namespace], int | None]
    args: Sequence[Arg | OneOf] = ()
    description: str | None = None

    def register(self, subparsers: Any) -> argparse.ArgumentParser:
        """The ``motorlab.commands`` entry point: add this command to ``platform``."""
        return add_command(subparsers, self)

    def flags(self) -> list[str]:
        """Every option string and positional name, in declaration order."""
        return [f for a in _flat(self.args) for f in a.flags]


def _flat(args: Sequence[Arg | OneOf]) -> list[Arg]:
    return [a for item in args for a in (item.args if isinstance(item, OneOf) else (item,))]


def add_command(subparsers: Any, command: Command) -> argparse.ArgumentParser:
    """Build ``command``'s parser under ``subparsers`` from its declaration."""
    parser = subparsers.add_parser(command.name, help=command.help, description=command.description)
    for item in command.args:
        item.add_to(parser)
    parser.set_defaults(func=command.run)
    return parser
