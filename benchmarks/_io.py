"""Paths shared by the benchmark commands (the writers live in :mod:`mixopt.studies.io`)."""

from __future__ import annotations

from pathlib import Path

from mixopt.studies.io import atomic_write, markdown_table, write_json

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"

__all__ = ["RESULTS", "ROOT", "atomic_write", "markdown_table", "write_json"]
