"""Rebuild every figure and report table from the committed data: ``python3 tasks.py run figures``.

No optimiser run, no simulation: every study redraws its figures and Markdown report from its
JSON in the results folder (default ``results/``), in well under two minutes. The studies are
the modules that declare the study contract (a ``STUDY``, :mod:`mixopt.harness.contract`, found
by :func:`mixopt.studies.catalogue.contracts`); each redraws through its
``figures_from_results(results_dir)``. Studies whose data file is missing are skipped with a note.

A quick (smoke-test) study document (``"quick": true``, at its top or in its settings) is
refused, and counts as a failure, unless ``--allow-quick`` is given: its verdicts are not the
full study's.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="mixopt figures", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=None, help="results folder to read and write (default: results/)")
    p.add_argument("--allow-quick", action="store_true", help="redraw a quick (smoke-test) study too")
    args = p.parse_args(argv)
    from mixopt.commands.common import RESULTS, quick_input_error
    from mixopt.studies.catalogue import contracts

    results = Path(args.results) if args.results else RESULTS
    if not results.is_dir():
        print(f"figures: error: no results folder {results}", file=sys.stderr)
        return 2
    t_all = time.perf_counter()
    failed = 0
    for study in contracts():
        refused = quick_input_error(results / study.document, args.allow_quick)
        if refused:
            failed += 1
            print(f"- {study.name}: refused: {refused}")
            continue
        t0 = time.perf_counter()
        try:
            paths = study.figures_from_results(results)
        except FileNotFoundError as e:  # the contract says [], but a missing input file is not a failure either
            print(f"- {study.name}: skipped: no data ({e.filename or e})")
            continue
        except Exception as e:  # noqa: BLE001 - one broken study must not stop the others
            failed += 1
            print(f"- {study.name}: FAILED: {type(e).__name__}: {e}")
            continue
        if not paths:
            print(f"- {study.name}: skipped: no data in {results}")
            continue
        print(f"- {study.name}: {len(paths)} files in {time.perf_counter() - t0:.1f} s")
        for q in paths:
            print(f"    {Path(q).name}")
    if (results / "validation_tracking.png").exists():
        print("  note: validation_tracking.png is kept as is (its time series are not stored in validation.json)")
    print(f"figures: done in {time.perf_counter() - t_all:.1f} s" + (f", {failed} failed" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
