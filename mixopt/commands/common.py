"""Paths shared by the benchmark commands (the writers live in :mod:`mixopt.studies.io`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mixopt.harness.io import atomic_write, markdown_table, write_json

#: the checkout this package runs from (mixopt/commands/common.py -> the root), else the working
#: directory: an installed package writes into ./results
_CHECKOUT = Path(__file__).resolve().parents[2]
ROOT = _CHECKOUT if (_CHECKOUT / "pyproject.toml").exists() else Path.cwd()
RESULTS = ROOT / "results"

__all__ = ["RESULTS", "ROOT", "OneLineParser", "atomic_write", "best_time", "markdown_table", "input_file",
           "run_study_command", "write_json"]


class OneLineParser(argparse.ArgumentParser):
    """argparse that reports a bad option in one line on stderr and exits with status 2."""

    def error(self, message):
        name = (self.prog or "command").split()[-1].rsplit(".", 1)[-1]
        print(f"{name}: error: {message}", file=sys.stderr)
        sys.exit(2)


def best_time(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls of ``fn`` (s): the least disturbed measurement."""
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run_study_command(name: str, run, write_outputs, out: Path) -> int:
    """Run a study (``run(progress) -> doc``), write its outputs, print what was written and
    the claim verdicts; a missing input or a bad setting exits 2 with one line."""
    t0 = time.perf_counter()
    try:
        doc = run(lambda m: print(m, flush=True))
    except (FileNotFoundError, ValueError) as e:
        print(f"{name}: error: {e}", file=sys.stderr)
        return 2
    paths = write_outputs(doc, out)
    print(f"{name} finished in {time.perf_counter() - t0:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for k, c in doc["claims"].items():
        print(f"  {k}: {c['verdict']}")
    return 0


def input_file(out: Path, name: str) -> Path:
    """An input a study reads (e.g. ``compare.json``): the one in the output folder if it
    exists, else the committed one in ``results/`` (which may not exist either)."""
    return next((p for p in (Path(out) / name, RESULTS / name) if p.exists()), RESULTS / name)
