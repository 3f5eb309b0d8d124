"""Rebuild every figure and report table from the committed data: ``python -m benchmarks.figures``.

No optimiser run, no simulation: each study's figures and Markdown report are redrawn from its
JSON in the results folder (default ``results/``), in well under two minutes. Studies whose data
file is missing are skipped with a note. Studies owned by other modules take part through one
contract: a module-level ``figures_from_results(results_dir) -> list[Path]`` that reads its own
JSON from ``results_dir``, writes its figures (and report) there, and returns the paths written
(an empty list when its data file is absent). Modules without it are skipped with a note.

A quick (smoke-test) comparison (``"quick": true`` in ``compare.json``) is refused, and counts
as a failure, unless ``--allow-quick`` is given: its verdicts are not the full study's.
"""

from __future__ import annotations

import argparse
import importlib
import json
import sys
import time
from pathlib import Path

#: (label, module) of the studies that follow the ``figures_from_results`` contract
CONTRACT_STUDIES = (
    ("before/after", "mixopt.studies.before_after_report"),
    ("working-condition surfaces", "mixopt.studies.surfaces_report"),
    ("sensitivity", "mixopt.studies.sensitivity"),
    ("Pareto front", "mixopt.studies.pareto"),
    ("reference designs", "mixopt.studies.reference"),
    ("league", "mixopt.studies.league_report"),
)


def comparison(results: Path) -> list[Path]:
    p = results / "compare.json"
    if not p.exists():
        return []
    from mixopt.harness.io import atomic_write
    from mixopt.studies.compare import report
    from mixopt.studies.compare_ecdf import refresh_ecdf
    from mixopt.studies.compare_figures import compare_figures

    # the ECDF from the stored runs under the current targets (a JSON analysed before they
    # changed redraws right; `mixopt compare` rewrites the JSON itself)
    doc = refresh_ecdf(json.loads(p.read_text()))
    return compare_figures(doc, results) + [atomic_write(results / "compare.md", report(doc))]


def validation(results: Path) -> list[Path]:
    """Every validation figure but the tracking time series (``validation.json`` does not store
    them; ``python -m benchmarks.validate`` redraws that one), and ``validation.md``."""
    p = results / "validation.json"
    if not p.exists():
        return []
    from mixopt.harness.io import atomic_write
    from mixopt.validation.report import figures, report

    doc = json.loads(p.read_text())
    return figures(doc, {}, results) + [atomic_write(results / "validation.md", report(doc))]


def sizing_front(results: Path) -> list[Path]:
    """``sizing_front.md`` and ``sizing_front.png`` from ``sizing_front.json`` (its report and
    figure live in the command, ``benchmarks/sizing_front.py``)."""
    p = results / "sizing_front.json"
    if not p.exists():
        return []
    from mixopt.commands.sizing_front import figure, report
    from mixopt.harness.io import atomic_write

    doc = json.loads(p.read_text())
    figure(doc, results / "sizing_front.png")
    return [atomic_write(results / "sizing_front.md", report(doc)), results / "sizing_front.png"]


def contract(module: str):
    """The module's ``figures_from_results``, or the reason it cannot be used."""
    try:
        mod = importlib.import_module(module)
    except ImportError as e:
        return None, f"module not available ({e})"
    fn = getattr(mod, "figures_from_results", None)
    if not callable(fn):
        return None, "has no figures_from_results(results_dir)"
    return fn, ""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="mixopt figures", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=None, help="results folder to read and write (default: results/)")
    p.add_argument("--allow-quick", action="store_true", help="redraw a quick (smoke-test) comparison too")
    args = p.parse_args(argv)
    from mixopt.commands.common import RESULTS, quick_input_error

    results = Path(args.results) if args.results else RESULTS
    if not results.is_dir():
        print(f"figures: error: no results folder {results}", file=sys.stderr)
        return 2
    t_all = time.perf_counter()
    failed = 0
    jobs = [("comparison", comparison), ("validation", validation), ("sizing front (GP)", sizing_front)]
    refused = quick_input_error(results / "compare.json", args.allow_quick)
    if refused:
        failed += 1
        print(f"- comparison: refused: {refused}")
        jobs.pop(0)
    for label, module in CONTRACT_STUDIES:
        fn, why = contract(module)
        if fn is None:
            print(f"- {label}: skipped: {module} {why}")
            continue
        jobs.append((label, fn))
    for label, fn in jobs:
        t0 = time.perf_counter()
        try:
            paths = fn(results)
        except FileNotFoundError as e:  # the contract says [], but a missing data file is not a failure either
            print(f"- {label}: skipped: no data ({e.filename or e})")
            continue
        except Exception as e:  # noqa: BLE001 - one broken study must not stop the others
            failed += 1
            print(f"- {label}: FAILED: {type(e).__name__}: {e}")
            continue
        if not paths:
            print(f"- {label}: skipped: no data in {results}")
            continue
        print(f"- {label}: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
        for q in paths:
            print(f"    {Path(q).name}")
    if (results / "validation_tracking.png").exists():
        print("  note: validation_tracking.png is kept as is (its time series are not stored in validation.json)")
    print(f"figures: done in {time.perf_counter() - t_all:.1f} s" + (f", {failed} failed" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
