#!/usr/bin/env python3
"""Bootstrap and run: ``python3 tasks.py compare`` (main job) or ``python3 tasks.py test``.

On first use (or when ``pyproject.toml`` / ``constraints.txt`` change) it creates ``.venv``
beside this file and installs the package with its test extra, pinned by ``constraints.txt``.
Only the Python standard library is used here, so a fresh machine needs just Python 3.11 + pip.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
PY = VENV / ("Scripts/python.exe" if os.name == "nt" else "bin/python")
STAMP = VENV / ".mixopt-installed"

COMMANDS = {
    "compare": ["-m", "benchmarks.compare"],
    "test": ["-m", "pytest", "-n", "auto"],
}


def _fingerprint() -> str:
    h = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        p = ROOT / name
        if p.exists():
            h.update(p.read_bytes())
    return h.hexdigest()


def bootstrap() -> None:
    if not PY.exists():
        print(f"[tasks] creating {VENV}", flush=True)
        venv.EnvBuilder(with_pip=True).create(VENV)
    if not STAMP.exists() or STAMP.read_text() != _fingerprint():
        print("[tasks] installing mixopt and its test dependencies (first run only)", flush=True)
        pip = [str(PY), "-m", "pip", "install", "--disable-pip-version-check", "-q"]
        subprocess.check_call([*pip, "--upgrade", "pip"])
        cons = ["-c", str(ROOT / "constraints.txt")] if (ROOT / "constraints.txt").exists() else []
        subprocess.check_call([*pip, *cons, "-e", f"{ROOT}[test]"])
        STAMP.write_text(_fingerprint())


def main(argv: list[str]) -> int:
    if not argv or argv[0] not in COMMANDS:
        print(f"usage: python3 tasks.py {{{'|'.join(COMMANDS)}}} [args...]", file=sys.stderr)
        return 2
    bootstrap()
    cmd = [str(PY), *COMMANDS[argv[0]], *argv[1:]]
    return subprocess.call(cmd, cwd=ROOT)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
