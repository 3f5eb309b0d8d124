"""Check that the reference optimum holds: independent SLSQP solves on the exact model and every committed run.

``python3 tasks.py run check_reference`` reads ``reference.json`` of the results folder, runs
scipy's SLSQP (forward differences on ``problem.evaluate``) from the baseline's geometry, the
reference design and random points in the best material assignments, and reads every run of
``compare.json`` and ``league.json`` there. Anything that beats F_ref by more than 1e-6
relative fails the check (exit 1), with what beat it and by how much. Writes
``reference_check.json`` and ``reference_check.md`` beside the reference.
"""

from __future__ import annotations

import argparse
import os
import sys

from mixopt.commands.common import OneLineParser, add_no_progress, add_problem, problem_file


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt check_reference", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=None,
                   help="the folder of reference.json and the studies (default: results/, or the problem's folder)")
    p.add_argument("--assignments", type=int, default=3,
                   help="how many of the best material assignments get independent solves (default 3)")
    p.add_argument("--random-starts", type=int, default=4,
                   help="random starts per assignment, besides the baseline geometry and the reference (default 4)")
    p.add_argument("--seed", type=int, default=7, help="seed of the random starts (default 7)")
    p.add_argument("--no-write", action="store_true", help="print the verdict only; write no file")
    add_problem(p, note="the reference and the studies are read from that problem's results folder")
    add_no_progress(p)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_path = problem_file("check_reference", args)
    from mixopt.commands.common import output_folder

    folder = str(args.results or output_folder(None, False, problem_path))
    err = None
    if args.assignments < 1:
        err = f"--assignments must be >= 1, got {args.assignments}"
    elif args.random_starts < 0:
        err = f"--random-starts must be >= 0, got {args.random_starts}"
    elif not os.path.isfile(os.path.join(folder, "reference.json")):
        err = f"no reference.json in {folder!r}; run python3 tasks.py run reference first"
    if err:
        print(f"check_reference: error: {err}", file=sys.stderr)
        return 2

    from mixopt.studies.problem_file import study_problem
    from mixopt.studies.reference import load_reference
    from mixopt.studies.reference_check import STUDY, check_reference

    ref = load_reference(os.path.join(folder, "reference.json"))
    assert ref is not None
    say = None if args.no_progress else (lambda msg: print(msg, flush=True))
    settings = {"assignments": args.assignments, "random_starts": args.random_starts, "seed": args.seed}
    doc = check_reference(study_problem(problem_path), ref, results_dir=folder, progress=say, **settings)
    if not args.no_write:
        STUDY.write_outputs(STUDY.with_header(doc, settings=settings, quick=False), folder)
    ind = doc["independent"]
    if doc["holds"]:
        print(f"reference holds: F_ref = {doc['reference_fitness']:.9f}; best of {len(ind['solves'])} independent "
              f"solves {ind['best_fitness']:.9f} ({ind['best_relative_to_reference']:+.2e}); "
              f"{doc['committed_runs']['checked']} committed runs, none above F_ref (1 + {doc['tolerance']:g})")
        return 0
    for b in doc["beaten"]:
        print(f"check_reference: F_ref = {doc['reference_fitness']:.9f} is beaten by {b['what']}: F {b['fitness']:.9f}, "
              f"{b['beats_by']:.2e} relative above it", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
