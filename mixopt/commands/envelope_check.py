"""Do the optimised designs serve the whole working envelope? ``python3 tasks.py run envelope_check``.

Reads the committed comparison (``compare.json``: the best run of every method), the extended
league (``league.json``, if present) and the best-known optimum (``reference.json``: the F_ref
design) and evaluates each design, as built (drives sized over the envelope), on a grid
``--density`` times denser than the optimisation grid on both axes (default 4: 9 x 9 = 81
conditions for the 3 x 3 grid), reporting every constraint at every condition. The baseline is
checked too. Writes ``envelope_check.json`` and ``envelope_check.md``; exits 1 if any checked
design fails a condition.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mixopt.commands.common import (
    OneLineParser,
    add_problem,
    check_out,
    other_problem_error,
    output_folder,
    problem_file,
)
from mixopt.studies.problem_file import problem_setting, study_problem


def parser() -> OneLineParser:
    p = OneLineParser(prog="mixopt envelope_check", description=__doc__.splitlines()[0])
    p.add_argument("--density", type=int, default=4, help="grid refinement per axis over the optimisation grid")
    p.add_argument("--results", default=None,
                   help="folder holding compare.json / league.json / reference.json (default: results/; with "
                        "--problem: results/problems/<file name>/)")
    p.add_argument("--out", default=None, help="output folder (default: the --results folder)")
    add_problem(p, note="the designs come from that problem's compare.json and reference.json")
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.density < 1:
        print(f"envelope_check: error: --density must be >= 1, got {args.density}", file=sys.stderr)
        return 2
    problem_path = problem_file("envelope_check", args)  # every check of the file, before any evaluation
    results = output_folder(args.results, False, problem_path)
    out = Path(args.out) if args.out else results
    err = check_out(out)
    for name in ("compare.json", "league.json", "reference.json"):  # designs of this problem only
        err = err or other_problem_error(results / name, problem_path)
    if err:
        print(f"envelope_check: error: {err}", file=sys.stderr)
        return 2
    from mixopt.studies.envelope_check import STUDY, check_envelope, report

    problem = study_problem(problem_path)
    extra = {} if problem_path is None else {"problem_file": problem_setting(problem_path)}
    body = check_envelope(problem, results, density=args.density)
    doc = STUDY.with_header({**body, **extra}, settings={"density": args.density}, quick=False)
    STUDY.write_outputs(doc, out)
    print(report(doc))
    return 0 if all(d["feasible"] for d in doc["designs"]) else 1


if __name__ == "__main__":
    sys.exit(main())
