"""Every invocation docs/spec/cli.md names is what the parsers built from the command declarations accept.

The truth is the contract's text: each `platform CMD ...` synopsis is read token by
token (positionals by metavar, options with or without a value, ``[...]`` optional,
``A | B`` exclusive) and checked against the parser `platform` builds, and the
defaults the prose states (``--fps`` (default 100)) against the parser's defaults.
"""

from __future__ import annotations

import argparse
import re
from importlib.metadata import entry_points
from pathlib import Path

import pytest

from motorlab.cli import build_parser
from motorlab.command_spec import Arg, Command, OneOf, add_command

CLI_MD = Path(__file__).resolve().parents[2] / "docs" / "spec" / "cli.md"


def _synopses(text: str) -> list[str]:
    """Every backticked `platform CMD ...` in the section headings."""
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    return [s for h in heads for s in re.findall(r"`(platform [^`]+)`", h)]


def _tokens(synopsis: str) -> list[tuple[str, int, bool]]:
    """Words of a synopsis, each with the [...] it sits in (0: none) and whether it is optional."""
    out, depth, bracket, n = [], 0, 0, 0
    for word in re.findall(r"\[|\]|\||[^\s\[\]|]+", synopsis):
        if word == "[":
            depth, n = depth + 1, n + 1
            bracket = n
        elif word == "]":
            depth -= 1
            bracket = bracket if depth else 0
        else:
            out.append((word, bracket, depth > 0))
    return out


def _parse(synopsis: str) -> tuple[str, list[dict] | None, list[dict], list[tuple[str, str]]]:
    """(command, positionals or None when elided by `...`, options, exclusive pairs)."""
    toks = _tokens(synopsis)
    cmd, rest = toks[1][0], toks[2:]
    positionals: list[dict] | None = [] if not rest or rest[0][0] != "..." else None
    options: list[dict] = []
    exclusive: list[tuple[str, str]] = []
    pending_bar, last = None, None
    i = 0
    while i < len(rest):
        word, bracket, optional = rest[i]
        if word == "|":
            pending_bar = options[-1]["flag"]
        elif word == "...":
            if last == "positional" and positionals:
                if positionals[-1]["optional"] and len(positionals) > 1:
                    positionals.pop()  # LOG.mcap [LOG2.mcap ...]: the second name is the repetition
                positionals[-1]["repeat"] = True
        elif word.startswith("-"):
            nxt = rest[i + 1] if i + 1 < len(rest) else None
            takes = nxt is not None and nxt[0] not in ("...", "|") and not nxt[0].startswith("-") and nxt[1] == bracket
            # after an elided `...` the synopsis does not say whether an option is required
            options.append({"flag": word, "value": takes, "optional": optional or positionals is None})
            if pending_bar:
                exclusive.append((pending_bar, word))
                pending_bar = None
            i += 1 if takes else 0
            last = "option"
        elif positionals is not None:
            positionals.append({"metavar": word, "optional": optional, "repeat": False})
            last = "positional"
        i += 1
    return cmd, positionals, options, exclusive


def _parsed_synopses():
    return [pytest.param(*_parse(s), id=s) for s in _synopses(CLI_MD.read_text(encoding="utf-8"))]


SPECS = _parsed_synopses()


@pytest.fixture(scope="module")
def commands() -> dict[str, argparse.ArgumentParser]:
    parser = build_parser()
    assert parser.get_default("_broken_commands") == {}
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def test_the_contract_is_read():
    # a parse that found nothing would make the tests below pass vacuously
    names = {p.values[0] for p in SPECS}
    assert {"run", "validate", "plugins", "simulate", "detect", "diagnose", "recover", "report", "replay",
            "strategy", "export"} <= names
    assert len(SPECS) >= 14


@pytest.mark.parametrize("cmd, positionals, options, exclusive", SPECS)
def test_parser_accepts_what_the_contract_names(commands, cmd, positionals, options, exclusive):
    assert cmd in commands, f"cli.md names `platform {cmd}`, which is not registered"
    p = commands[cmd]
    by_flag = {s: a for a in p._actions for s in a.option_strings}
    for o in options:
        assert o["flag"] in by_flag, f"platform {cmd}: no option {o['flag']} (cli.md names it)"
        action = by_flag[o["flag"]]
        assert (action.nargs != 0) == o["value"], f"platform {cmd} {o['flag']}: takes a value iff cli.md gives one"
        if not o["optional"]:
            assert action.required, f"platform {cmd} {o['flag']}: cli.md shows it outside [...], so it is required"
    if positionals is not None:  # `platform run ... --resume` leaves them out
        actual = [a for a in p._actions if not a.option_strings]
        # usage shows a positional by its metavar, else its dest (`video` for VIDEO)
        assert [(a.metavar or a.dest).upper() for a in actual] == [x["metavar"].upper() for x in positionals]
        for a, x in zip(actual, positionals):
            want = "+" if x["repeat"] else "?" if x["optional"] else None
            assert a.nargs == want, f"platform {cmd} {x['metavar']}: nargs {a.nargs!r}, cli.md implies {want!r}"
    groups = [{s for a in g._group_actions for s in a.option_strings} for g in p._mutually_exclusive_groups]
    for pair in exclusive:
        assert any(set(pair) <= g for g in groups), f"platform {cmd}: {pair} should exclude each other"


def test_defaults_the_contract_states(commands):
    text = CLI_MD.read_text(encoding="utf-8")
    found = 0
    for section in re.split(r"\n(?=## )", text):
        m = re.search(r"`platform (\S+)", section)
        for flag, value in re.findall(r"`(--[\w-]+)` \(default ([-+.\deE]+)\)", section):
            action = next(a for a in commands[m.group(1)]._actions if flag in a.option_strings)
            assert float(action.default) == float(value), f"platform {m.group(1)} {flag}"
            found += 1
    assert found >= 2  # simulate --fps, --t-end


def test_first_party_commands_are_declarations(commands):
    """The parser each command gets is exactly its declaration: same name, same flags, same function."""
    ours = [ep for ep in entry_points(group="motorlab.commands")
            if ep.value.split(".")[0] in ("motorlab", "deathstar", "sensors", "motorlab_analysis")]
    assert len(ours) >= 15
    for ep in ours:
        register = ep.load()
        decl = register.__self__
        assert isinstance(decl, Command) and decl.name == ep.name, ep.value
        p = commands[ep.name]
        built = [s for a in p._actions if not isinstance(a, argparse._HelpAction) for s in (a.option_strings or [a.dest])]
        assert sorted(built) == sorted(decl.flags()), ep.name
        assert p.get_default("func") is decl.run


def test_add_command_builds_groups_and_exit_codes():
    parser = argparse.ArgumentParser(prog="x")
    sub = parser.add_subparsers(dest="command")
    decl = Command("demo", help="h", run=lambda a: 3, description="d",
                   args=(Arg("path"), Arg("-n", type=int, default=2), OneOf(Arg("--a", action="store_true"), Arg("--b"))))
    add_command(sub, decl)
    ns = parser.parse_args(["demo", "P", "--b", "v"])
    assert (ns.path, ns.n, ns.a, ns.b, ns.func(ns)) == ("P", 2, False, "v", 3)
    with pytest.raises(SystemExit) as exc:
        parser.parse_args(["demo", "P", "--a", "--b", "v"])
    assert exc.value.code == 2
    with pytest.raises(ValueError, match="positional name or at least one option"):
        Arg()
