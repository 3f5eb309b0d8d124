"""Best-known optimum of the full design problem: ``python3 tasks.py run reference``.

Enumerates every material assignment (4^3 = 64) and runs IPOPT on the continuous genes from
the baseline and random starts (one parametric CasADi solver per smoothing level, built once),
re-evaluates every local optimum with the exact model and writes the best feasible design
with its provenance to ``reference.json`` and ``reference.md`` (default folder: results/).
``python3 tasks.py run compare`` measures each method's optimality gap against it.
``--gaps results/compare.json`` prints the gaps of an existing comparison instead.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from mixopt.commands.common import OneLineParser, add_no_progress, add_problem, problem_file


def parser() -> argparse.ArgumentParser:
    from mixopt.studies.reference import DEFAULTS

    p = OneLineParser(prog="mixopt reference", description=__doc__.splitlines()[0])
    p.add_argument("--starts", type=int, default=None,
                   help=f"starts per assignment, the baseline + random ones (default {DEFAULTS['starts']}; --quick: 1)")
    p.add_argument("--seed", type=int, default=DEFAULTS["seed"],
                   help=f"seed of the random starts (default {DEFAULTS['seed']})")
    p.add_argument("--no-continuation", action="store_true",
                   help="solve at KS rho = 100 only (no warm-started rho = 1e3, 1e4 stages)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--quick", action="store_true",
                   help="a smoke test: 2 assignments (baseline Q345 and all-CFRP) x 1 start, no continuation")
    p.add_argument("--gaps", default=None, metavar="COMPARE_JSON",
                   help="print the optimality gaps of the runs in COMPARE_JSON against the reference and exit")
    add_problem(p, note="benchmarks.compare --problem then measures its gaps against this reference")
    add_no_progress(p)
    return p


def gaps_table(compare_path: str, reference_path: str) -> str:
    from mixopt.harness.io import markdown_table
    from mixopt.studies.compare import optimality_gaps
    from mixopt.studies.reference import load_reference

    ref = load_reference(reference_path)
    if ref is None:
        raise FileNotFoundError(f"no reference at {reference_path}; run python3 tasks.py run reference first")
    f_ref = ref["reference"]["fitness"]
    with open(compare_path) as fh:
        doc = json.load(fh)
    rows = []
    for m in doc["settings"]["methods"]:
        fit = [r["fitness"] for r in doc["runs"] if r["method"] == m and "fitness" in r]
        g = optimality_gaps(fit, f_ref)
        w = g.get("within", {})
        best = max((r for r in doc["runs"] if r["method"] == m and "fitness" in r), key=lambda r: r["fitness"])
        rows.append([m, g["n"], f"{g['median_pct']:.3f}", f"{g['best_pct']:.3f}", f"{g['worst_pct']:.3f}",
                     f"{w['0.1']:.2f}", f"{w['1']:.2f}", f"{w['5']:.2f}", g["better_than_reference"],
                     f"{best['fitness']:.6f}"])
    return (f"F_ref = {f_ref:.6f} ({' / '.join(ref['provenance']['assignment_keys'])})\n\n" +
            markdown_table(["method", "runs", "median gap %", "best gap %", "worst gap %", "within 0.1 %",
                            "within 1 %", "within 5 %", "better than F_ref", "best F"], rows))


def checkpoint_key(settings: dict, assignments, problem_file: dict | None) -> str:
    """What the reference's solves depend on, hashed: the settings, the assignments, the problem
    file's bytes (and of the files it names) and the code of the study, the optimisers and the
    problem. The checkpoint of an interrupted run (``<out>/runs/reference-<key>/``) serves a
    rerun with the same key only."""
    from mixopt.harness.code_versions import RUN_PACKAGES
    from mixopt.spec.provenance import digest, source_hash
    from mixopt.studies.problem_file import inputs_of

    code = source_hash(["mixopt.studies.reference"], packages=RUN_PACKAGES, with_package_data=True)
    return digest([("settings", repr(sorted(settings.items())).encode()), ("assignments", repr(assignments).encode()),
                   ("problem", repr(inputs_of(problem_file)).encode()), ("code", code.encode())])


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_path = problem_file("reference", args)  # every check of the file, before any solve
    from mixopt.commands.common import check_out, output_folder

    out = str(output_folder(args.out, args.quick, problem_path))
    if args.gaps:
        try:
            print(gaps_table(args.gaps, os.path.join(out, "reference.json")))
        except (FileNotFoundError, KeyError, ValueError) as e:
            print(f"reference: error: {e}", file=sys.stderr)
            return 2
        return 0
    err = None
    if args.starts is not None and args.starts < 1:
        err = f"--starts must be >= 1, got {args.starts}"
    elif args.seed < 0:
        err = f"--seed must be >= 0, got {args.seed}"
    else:
        err = check_out(out)
    if err:
        print(f"reference: error: {err}", file=sys.stderr)
        return 2

    from mixopt.studies.problem_file import problem_setting, study_problem
    from mixopt.studies.reference import QUICK, best_known_optimum, document, quick_assignments, write_outputs

    problem = study_problem(problem_path)
    settings = {"seed": args.seed}
    assignments = None
    if args.quick:
        settings.update(QUICK)
        assignments = quick_assignments(problem)
    if args.starts is not None:
        settings["starts"] = args.starts
    if args.no_continuation:
        settings["continuation"] = ()
    say = None if args.no_progress else (lambda msg: print(msg, flush=True))
    pfile = None if problem_path is None else problem_setting(problem_path)
    checkpoint = Path(out) / "runs" / f"reference-{checkpoint_key(settings, assignments, pfile)}"
    doc = document(best_known_optimum(problem, assignments=assignments, progress=say, checkpoint=checkpoint,
                                      **settings), quick=args.quick,
                   **({} if pfile is None else {"problem_file": pfile}))
    pj, pm = write_outputs(doc, out)
    r, p = doc["reference"], doc["provenance"]
    print(f"F_ref = {r['fitness']:.6f} ({' / '.join(p['assignment_keys'])}, start {p['start']}, {p['status']}); "
          f"{p['n_starts_within']} of {p['total_starts']} starts within {p['starts_within']:g}; "
          f"{p['total_solves']} solves in {p['wall_time_s']:.1f} s; wrote {pj} and {pm}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
