"""``tasks.py`` runs every README command from the venv, and the README's table uses its forms.

The venv itself is not built here (``tests/test_faults.py`` covers the bootstrap): the bootstrap
is replaced by a no-op and ``subprocess.call`` by a recorder, so each test sees the exact
command line ``tasks.py`` would run. The README's command rows are then run with ``--help``
through the console script's dispatcher, in process.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

import pytest

from mixopt.cli import commands
from mixopt.cli import main as cli_main

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"


@pytest.fixture()
def tasks(monkeypatch):
    sys.path.insert(0, str(ROOT))
    try:
        import tasks as module
    finally:
        sys.path.remove(str(ROOT))
    calls, installs = [], []
    monkeypatch.setattr(module, "bootstrap", lambda: installs.append("test"))
    monkeypatch.setattr(module, "install_notebook", lambda: installs.append("notebook"))
    monkeypatch.setattr(module.subprocess, "call", lambda cmd, **kw: calls.append((cmd, kw)) or 0)
    module.calls, module.installs = calls, installs
    return module


def readme_commands() -> list[list[str]]:
    """The first column of the README's command table, split into words."""
    rows = re.findall(r"^\| `(python3 tasks\.py [^`]+)` \|", README.read_text(), re.M)
    return [row.split() for row in rows]


def test_run_passes_the_command_and_its_options_to_the_venv_python(tasks):
    assert tasks.main(["run", "compare", "--quick", "--jobs", "1"]) == 0
    (cmd, kw), = tasks.calls
    assert cmd == [str(tasks.PY), "-m", "mixopt.cli", "compare", "--quick", "--jobs", "1"]
    assert kw["cwd"] == tasks.ROOT and tasks.installs == ["test"]


def test_run_alone_lists_the_commands(tasks):
    assert tasks.main(["run"]) == 0
    assert tasks.calls[0][0][-3:] == ["-m", "mixopt.cli", "--help"]


def test_notebook_installs_its_extra_then_opens_the_notebook_in_jupyterlab(tasks):
    assert tasks.main(["notebook", "--no-browser"]) == 0
    (cmd, _), = tasks.calls
    assert cmd[1:3] == ["-m", "jupyterlab"] and Path(cmd[3]) == ROOT / "notebooks" / "tradeoffs.ipynb"
    assert cmd[-1] == "--no-browser" and tasks.installs == ["test", "notebook"]
    assert Path(cmd[3]).exists()


def test_an_unknown_task_is_refused_before_any_install(tasks, capsys):
    assert tasks.main(["frobnicate"]) == 2
    assert "usage: python3 tasks.py" in capsys.readouterr().err and tasks.installs == []


def test_the_notebook_extra_is_declared_and_pinned():
    import tomllib

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    names = {re.split(r"[<>=\[ ]", d)[0].lower() for d in extras["notebook"]}
    assert {"jupyterlab", "ipywidgets"} <= names
    pins = {line.split("==")[0].lower() for line in (ROOT / "constraints.txt").read_text().splitlines() if "==" in line}
    assert names <= pins


def test_the_readme_table_uses_only_tasks_py_forms():
    table = README.read_text().split("| command | what it does |")[1].split("\n\n")[0]
    firsts = re.findall(r"^\| `([^`]+)` \|", table, re.M)
    assert firsts and [c for c in firsts if not c.startswith("python3 tasks.py ")] == []


@pytest.mark.parametrize("words", readme_commands(), ids=lambda w: " ".join(w[2:]))
def test_every_readme_command_runs_as_printed(words, tasks, capsys):
    """Each row, exactly as printed plus ``--help``: the task exists and the command parses it."""
    assert tasks.main([*words[2:], "--help"]) == 0
    cmd = tasks.calls[0][0]
    if cmd[1:3] != ["-m", "mixopt.cli"]:
        assert words[2] == "notebook"
        return
    name = cmd[3]
    assert name in commands(), f"{' '.join(words)}: no command {name!r}"
    with pytest.raises(SystemExit) as stop:
        cli_main(cmd[3:])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: mixopt {name}")
