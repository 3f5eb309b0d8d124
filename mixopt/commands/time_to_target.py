"""Time to optimum per method: ``python3 tasks.py run time_to_target``.

Reads the extended league (``league.json``, written by ``python3 tasks.py run compare --suite
extended``, whose analysis computes these figures from its run records) and reports, per
method, the median over its runs of the wall seconds (one core: every run is one process) and
of the evaluation-equivalents at which a run first came within 1 % and within 0.1 % of F_ref,
with the fraction of runs that got there (:func:`mixopt.studies.league.time_to_target`). A method half of whose runs never
get there has an ``inf`` median. Nothing is re-run: the figures are those of the league's
runs (10 seeds per project method, 20 for ``ipopt-enum``, 2 per library adapter by default).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mixopt.commands.common import RESULTS, OneLineParser, write_json
from mixopt.studies.league_report import time_to_target_table


def parser() -> OneLineParser:
    p = OneLineParser(prog="mixopt time_to_target", description=__doc__.splitlines()[0])
    p.add_argument("--league", default=str(RESULTS / "league.json"), help="the league's JSON")
    p.add_argument("--json", default=None, help="also write the figures to this JSON file")
    return p


def analyse(doc: dict) -> dict:
    """``{method: {"runs", "time_to_target"}}``: what the league's analysis stored per method."""
    return {m: {"runs": p["runs"], "time_to_target": p["time_to_target"]} for m, p in doc["per_method"].items()}


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    path = Path(args.league)
    if not path.is_file():
        print(f"time_to_target: error: no league at {path}; run `python3 tasks.py run compare --suite extended` "
              "first", file=sys.stderr)
        return 2
    try:
        doc = json.loads(path.read_bytes().decode("utf-8"))
        per = analyse(doc)
        for key in ("reference_fitness", "cost_ratio"):
            if key not in doc:
                raise ValueError(f"{key} is missing")
            if isinstance(doc[key], bool) or not isinstance(doc[key], (int, float)):
                raise ValueError(f"{key} must be a number, got {doc[key]!r}")
    except (ValueError, KeyError, TypeError, AttributeError) as e:
        print(f"time_to_target: error: {path} is not a league document with time-to-target figures "
              f"({type(e).__name__}: {e}); regenerate it with `python3 tasks.py run compare --suite extended`",
              file=sys.stderr)
        return 2
    print(f"F_ref = {doc['reference_fitness']:.6f}; league code {doc.get('code_version')}; "
          f"cost ratio {doc['cost_ratio']:.2f} evaluation-equivalents per gradient evaluation")
    print(time_to_target_table({"per_method": per}))
    if args.json:
        write_json(Path(args.json), {"league": str(path), "reference_fitness": doc["reference_fitness"],
                                     "per_method": per})
    return 0


if __name__ == "__main__":
    sys.exit(main())
