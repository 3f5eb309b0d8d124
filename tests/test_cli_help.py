"""Every command answers ``--help`` under one program name, with help text on every option.

The commands are discovered from the files in ``mixopt/commands/`` (not from a list kept by
hand), so a new command is checked the day it lands. Each command's parser is caught as it
parses ``--help`` (``argparse.ArgumentParser.parse_known_args`` is spied on), and checked by
:func:`parser_problems`, whose own failures are shown on parsers built to break each rule.
"""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

import pytest

from mixopt.cli import NOT_COMMANDS, commands
from mixopt.commands.common import add_no_progress

COMMANDS_DIR = Path(__file__).resolve().parents[1] / "mixopt" / "commands"
DISCOVERED = sorted(p.stem for p in COMMANDS_DIR.glob("*.py") if not p.stem.startswith("_") and p.stem not in NOT_COMMANDS)
#: spellings of "no progress output" other than --no-progress; allowed only hidden (a deprecated alias)
OTHER_PROGRESS_SPELLINGS = ("--quiet", "--no-progress-bar", "--silent", "--no-bar")


def parser_problems(parser: argparse.ArgumentParser, name: str) -> list[str]:
    """What is wrong with a command's parser, one line each (empty: nothing)."""
    out = []
    if parser.prog != f"mixopt {name}":
        out.append(f"prog is {parser.prog!r}, not 'mixopt {name}'")
    for action in parser._actions:
        label = "/".join(action.option_strings) or action.dest
        if not action.help:
            out.append(f"{label} has no help text")
        shown = action.help is not argparse.SUPPRESS
        if shown and any(s in OTHER_PROGRESS_SPELLINGS for s in action.option_strings):
            out.append(f"{label} is a visible second spelling of --no-progress")
    return out


class _Caught(Exception):
    pass


def caught_parser(name: str, monkeypatch) -> argparse.ArgumentParser:
    """The parser the command ``name`` builds when it is run with ``--help``."""
    seen = []

    def spy(self, args=None, namespace=None):
        seen.append(self)
        raise _Caught

    module = importlib.import_module(f"mixopt.commands.{name}")
    with monkeypatch.context() as m:
        m.setattr(argparse.ArgumentParser, "parse_known_args", spy)
        with pytest.raises(_Caught):
            module.main(["--help"])
    return seen[0]


def test_the_console_script_lists_every_command_module():
    assert DISCOVERED and list(commands()) == DISCOVERED


@pytest.mark.parametrize("name", DISCOVERED)
def test_help_exits_0_and_prints_the_one_program_name(name, capsys):
    module = importlib.import_module(f"mixopt.commands.{name}")
    with pytest.raises(SystemExit) as stop:
        module.main(["--help"])
    assert stop.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: mixopt {name}"), out[:200]


@pytest.mark.parametrize("name", DISCOVERED)
def test_every_option_has_help_and_progress_has_one_spelling(name, monkeypatch):
    assert parser_problems(caught_parser(name, monkeypatch), name) == []


def test_the_check_finds_a_wrong_name_a_missing_help_and_a_second_progress_spelling():
    p = argparse.ArgumentParser(prog="python3 tasks.py run thing")
    p.add_argument("--seed", type=int)
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    problems = parser_problems(p, "thing")
    assert any("prog is" in s for s in problems)
    assert any(s.startswith("--seed has no help") for s in problems)
    assert any(s.startswith("--quiet is a visible") for s in problems)


def test_the_shared_progress_option_keeps_quiet_as_a_hidden_alias():
    p = argparse.ArgumentParser(prog="mixopt thing")
    add_no_progress(p)
    assert parser_problems(p, "thing") == []
    assert p.parse_args(["--quiet"]).no_progress and p.parse_args(["--no-progress"]).no_progress
    assert not p.parse_args([]).no_progress
    assert "--quiet" not in p.format_help()
