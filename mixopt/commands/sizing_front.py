"""Certified mass-stiffness front of the sizing sub-problem: ``python3 tasks.py run sizing_front``.

Solves the static sizing sub-problem (segment sections for minimum tube mass at a stiffness
target, lengths / materials / pose fixed; see ``mixopt/studies/sizing_gp.py`` for its
assumptions) as a geometric program with cvxpy over a sweep of stiffness targets, for every
material assignment, and runs NSGA-II and the GA on the same sub-problem: twice, with the
materials free (9 genes; the certified front is the envelope over the 64 assignments) and
with the baseline's materials fixed (6 continuous genes). Writes ``sizing_front.json``,
``sizing_front.md`` and ``sizing_front.png`` (default folder: results/).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

from mixopt.commands.common import OneLineParser, add_no_progress, add_problem, problem_file

QUICK = dict(n_targets=12, budget=1000, nsga2_seeds=1, ga_seeds=1, ga_target_fractions=(0.5,))


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt sizing_front", description=__doc__.splitlines()[0])
    p.add_argument("--budget", type=int, default=None, help="evaluations per optimiser run (default 15000)")
    p.add_argument("--seeds", type=int, default=None, help="runs per optimiser and target (default 5)")
    p.add_argument("--targets", type=int, default=None, help="stiffness targets of the GP sweep (default 120)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--quick", action="store_true", help="a smoke test: baseline materials only, small budgets")
    add_problem(p, note="its sub-problem is that arm's static sizing (planar: gravity along -z, a straight turret; "
                        "no fixed genes)")
    add_no_progress(p)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_path = problem_file("sizing_front", args)  # every check of the file, before any work
    from mixopt.commands.common import check_out, output_folder

    for name in ("budget", "seeds", "targets"):
        v = getattr(args, name)
        if v is not None and v < (100 if name == "budget" else 2 if name == "targets" else 1):
            print(f"sizing_front: error: --{name} too small: {v}", file=sys.stderr)
            return 2
    out = str(output_folder(args.out, args.quick, problem_path))
    err = check_out(out)
    if err:
        print(f"sizing_front: error: {err}", file=sys.stderr)
        return 2
    from mixopt.studies.problem_file import problem_setting, study_problem
    from mixopt.studies.sizing_front import run_study
    from mixopt.studies.sizing_front_report import document, write_outputs
    from mixopt.studies.sizing_gp import build_spec

    settings = dict(QUICK) if args.quick else {}
    if args.budget is not None:
        settings["budget"] = args.budget
    if args.seeds is not None:
        settings["nsga2_seeds"] = settings["ga_seeds"] = args.seeds
    if args.targets is not None:
        settings["n_targets"] = args.targets
    say = None if args.no_progress else (lambda msg: print(msg, flush=True))
    t0 = time.perf_counter()
    problem = study_problem(problem_path)
    if problem.space.fixed:
        print(f"sizing_front: error: --problem {problem_path}: the problem fixes genes {list(problem.space.fixed)!r}; "
              "the sizing sub-problem and its full-model check need every segment's section genes", file=sys.stderr)
        return 2
    try:
        spec = build_spec(problem)
    except ValueError as e:  # an arm the planar sub-problem cannot describe
        print(f"sizing_front: error: --problem {problem_path}: {e}", file=sys.stderr)
        return 2
    base_mats = [spec.materials.index(t.material.key) for t in problem.base.segments]
    parts: dict[str, Any] = {}
    if not args.quick:
        parts["mixed"] = run_study(spec, problem=problem, progress=say, **settings)
    parts["baseline_materials"] = run_study(spec, problem=problem, progress=say, materials=base_mats, **settings)
    for d in parts.values():
        d.pop("spec", None)
        for a in d["front"]["assignments"]:  # the envelope keeps the designs of the certified front
            a.pop("designs", None)
    extra = {} if problem_path is None else {"problem_file": problem_setting(problem_path)}
    doc = document(spec.to_json(), parts, settings=settings, quick=args.quick, **extra)
    doc["wall_time_s"] = time.perf_counter() - t0
    paths = write_outputs(doc, out)
    print(f"sizing front in {doc['wall_time_s']:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for name in ("mixed", "baseline_materials"):
        if name in doc:
            nan = float("nan")
            g, hv = doc[name]["nsga2"]["gap_all_points"], doc[name]["nsga2"]["hv_ratio"]
            ga = ", ".join(f"{x['target_n_per_mm']:.0f}: {x['ga_gap'].get('median', nan):.3g} %"
                           for x in doc[name]["ga"])
            print(f"  {name}: NSGA-II median mass gap {g.get('median', nan):.3g} % (max {g.get('max', nan):.3g} %), "
                  f"HV ratio {hv.get('median', nan):.4f}; GA median gaps per target {ga}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
