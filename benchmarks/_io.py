"""Paths shared by the benchmark commands (the writers live in :mod:`mixopt.studies.io`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from mixopt.studies.io import atomic_write, markdown_table, write_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"

__all__ = ["RESULTS", "ROOT", "OneLineParser", "atomic_write", "best_time", "markdown_table", "write_json"]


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
