#!/usr/bin/env python3
"""Bootstrap and run everything from the project's venv.

- ``python3 tasks.py compare [args]``: the main job (``mixopt compare``);
- ``python3 tasks.py test [args]``: the test suite without the checks marked slow
  (``python3 tasks.py test -m slow`` runs those; CI runs both);
- ``python3 tasks.py docs``: the documentation site (Sphinx, ``docs/``) into ``docs/_build/html``;
- ``python3 tasks.py run <command> [args]``: any command of ``mixopt/commands/`` (``run`` alone
  lists them), exactly what ``mixopt <command>`` runs in the activated venv;
- ``python3 tasks.py notebook [args]``: installs the ``notebook`` extra (JupyterLab, ipywidgets)
  and opens ``notebooks/tradeoffs.ipynb`` in JupyterLab (args go to JupyterLab, e.g.
  ``--no-browser``).

On first use (or when ``pyproject.toml`` / ``constraints.txt`` change) it creates ``.venv``
beside this file and installs the package with its test extra, pinned by ``constraints.txt``.
Only the Python standard library is used here, so a fresh machine needs just Python 3.11 + pip.

A Python older than 3.11 is refused before anything is created. A ``.venv`` that cannot serve
(its python missing, not running, older than 3.11, or an install that did not finish) is
deleted and rebuilt, so one wrong first try does not brick the set-up.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import venv
from pathlib import Path

MIN_PYTHON = (3, 11)
ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
STAMP = VENV / ".mixopt-installed"
#: present while an install runs; left behind by one that failed or was interrupted
PENDING = VENV / ".mixopt-installing"
#: the notebook extra is installed on demand (``tasks.py notebook``), with its own stamp
NOTEBOOK_STAMP = VENV / ".mixopt-notebook-installed"
NOTEBOOK = ROOT / "notebooks" / "tradeoffs.ipynb"

#: task -> the venv python's arguments before the user's; ``run`` and ``notebook`` are built in
COMMANDS = {
    "compare": ["-m", "mixopt.cli", "compare"],
    # the default run leaves out the checks marked slow (it must stay under 10 minutes on 2 cores);
    # CI runs them after it (.ci/run: `tasks.py test -m slow`, the later -m wins)
    "test": ["-m", "pytest", "-n", "auto", "--dist", "worksteal", "-m", "not slow"],
    # the documentation site (Sphinx, docs/) into docs/_build/html; a warning fails the build
    "docs": ["-m", "sphinx", "-W", "--keep-going", "-q", "-b", "html", "docs", "docs/_build/html"],
    "run": ["-m", "mixopt.cli"],
    "notebook": ["-m", "jupyterlab", str(NOTEBOOK)],
}


def _fingerprint() -> str:
    h = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        p = ROOT / name
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()


def venv_problem() -> str | None:
    """Why the existing ``.venv`` cannot be used (one line), or None (sound, or absent)."""
    if not VENV.exists():
        return None
    if not PY.exists():
        return f"{PY} is missing"
    check = f"import sys; sys.exit(0 if sys.version_info >= {MIN_PYTHON!r} else 3)"
    try:
        res = subprocess.run([str(PY), "-c", check], check=False, capture_output=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as e:
        return f"{PY} does not run ({type(e).__name__})"
    if res.returncode == 3:
        return f"{PY} is older than Python {'.'.join(map(str, MIN_PYTHON))}"
    if res.returncode != 0:
        return f"{PY} does not run (exit status {res.returncode})"
    if PENDING.exists():
        return "the last install did not finish"
    return None


def bootstrap() -> None:
    problem = venv_problem()
    if problem:
        print(f"[tasks] {VENV} is broken ({problem}); rebuilding it", flush=True)
        shutil.rmtree(VENV)
    if not PY.exists():
        print(f"[tasks] creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    if not STAMP.exists() or STAMP.read_text() != _fingerprint():
        print("[tasks] installing mixopt and its test dependencies (first run only)", flush=True)
        STAMP.unlink(missing_ok=True)
        PENDING.write_text("")
        pip = [str(PY), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
        subprocess.check_call([*pip, "--upgrade", "pip"])
        cons = ["-c", str(ROOT / "constraints.txt")] if (ROOT / "constraints.txt").exists() else []
        subprocess.check_call([*pip, *cons, "-e", f"{ROOT}[test]"])
        STAMP.write_text(_fingerprint())
        PENDING.unlink()


def install_notebook() -> None:
    """Install the ``notebook`` extra into the (bootstrapped) venv, once per fingerprint."""
    if NOTEBOOK_STAMP.exists() and NOTEBOOK_STAMP.read_text() == _fingerprint():
        return
    print("[tasks] installing the notebook extra (JupyterLab, ipywidgets; first run only)", flush=True)
    NOTEBOOK_STAMP.unlink(missing_ok=True)
    pip = [str(PY), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
    cons = ["-c", str(ROOT / "constraints.txt")] if (ROOT / "constraints.txt").exists() else []
    subprocess.check_call([*pip, *cons, "-e", f"{ROOT}[test,notebook]"])
    NOTEBOOK_STAMP.write_text(_fingerprint())


def main(argv: list[str]) -> int:
    if tuple(sys.version_info[:2]) < MIN_PYTHON:
        print(f"tasks: error: mixopt needs Python {'.'.join(map(str, MIN_PYTHON))} or newer; this is "
              f"{'.'.join(map(str, sys.version_info[:3]))} ({sys.executable}); run it with python3.11 or newer. "
              "Nothing was created.", file=sys.stderr)
        return 2
    if not argv or argv[0] not in COMMANDS:
        print(f"usage: python3 tasks.py {{{'|'.join(COMMANDS)}}} [args...]", file=sys.stderr)
        return 2
    try:
        bootstrap()
        if argv[0] == "notebook":
            install_notebook()
    except subprocess.CalledProcessError as e:
        print(f"tasks: error: installing into {VENV} failed (exit status {e.returncode}); the next run will "
              "retry it", file=sys.stderr)
        return 1
    rest = argv[1:] if argv[1:] or argv[0] != "run" else ["--help"]  # `run` alone lists the commands
    cmd = [str(PY), *COMMANDS[argv[0]], *rest]
    return subprocess.call(cmd, cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
