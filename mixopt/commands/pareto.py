"""Pareto trade-offs of the four objectives: ``python3 tasks.py run pareto``.

Runs NSGA-II a few times (default 4 seeds, population 100 x 150 generations) in a process
pool (default) or on a Dask cluster, merges the fronts into one non-dominated set, places
the GA's weighted-sum optimum (the best GA run of ``compare.json``) and the baseline
against it, and writes ``pareto.json``, ``pareto.md`` and ``pareto_scatter.png`` to the
output folder. Finished runs are kept in ``<out>/runs/<study key>/``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from mixopt.commands.common import (
    RESULTS,
    OneLineParser,
    add_no_progress,
    add_problem,
    default_jobs,
    other_problem_error,
    output_folder,
    problem_file,
    quick_input_error,
    run_interruptible,
    seeded_study_error,
    timing_fields,
)

QUICK: dict[str, Any] = {"seeds": 2, "budget": 400, "options": {"population": 20}}


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt pareto", description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=None, help="NSGA-II runs (default 4; --quick: 2)")
    p.add_argument("--budget", type=int, default=None,
                   help="evaluations per run (default 15000 = 100 x 150; --quick: 400 = 20 x 20)")
    p.add_argument("--seed", type=int, default=2024, help="study seed; per-run seeds derive from it (default 2024)")
    p.add_argument("--compare", default=None,
                   help="compare.json holding the GA runs (default: <out>/compare.json, else results/compare.json; "
                        "with --problem: <out>/compare.json only)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--jobs", type=int, default=default_jobs(),
                   help="worker processes (default: the CPUs this process may use)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler to run on instead")
    p.add_argument("--quick", action="store_true", help="2 runs of population 20 x 20 generations")
    p.add_argument("--allow-quick", action="store_true",
                   help="accept a quick (smoke-test) compare.json as input (implied by --quick)")
    add_problem(p, note="the GA optimum comes from that problem's compare.json")
    add_no_progress(p)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_path = problem_file("pareto", args)  # every check of the file, before any run

    q: dict[str, Any] = QUICK if args.quick else {}
    seeds = args.seeds if args.seeds is not None else q.get("seeds", 4)
    budget = args.budget if args.budget is not None else q.get("budget", 15_000)
    options = dict(q.get("options", {}))
    pop = options.get("population", 100)
    out = output_folder(args.out, args.quick, problem_path)
    err = seeded_study_error(seeds, budget, pop, args, out)
    if err:
        print(f"pareto: error: {err}", file=sys.stderr)
        return 2

    from mixopt.studies.pareto import DEFAULT_SEEDS, STUDY, analyse, build_study, ga_optimum
    from mixopt.studies.problem_file import study_problem

    if args.compare:
        compare = Path(args.compare)
    elif problem_path is not None:  # never the default problem's compare.json
        compare = out / "compare.json"
    else:
        compare = next((p for p in (out / "compare.json", RESULTS / "compare.json") if p.exists()),
                       out / "compare.json")
    refused = quick_input_error(compare, args.allow_quick or args.quick) or other_problem_error(compare, problem_path)
    if refused:
        print(f"pareto: error: {refused}", file=sys.stderr)
        return 2
    problem = study_problem(problem_path)
    ga = ga_optimum(compare, problem.objective_names)
    if ga is None:
        print(f"pareto: warning: no GA runs in {compare}; the GA optimum is left out", file=sys.stderr)
    study = build_study(out / "runs", seeds=seeds, budget=budget, seed=args.seed, options=options,
                        problem_file=problem_path)
    reused = len(study.tasks) - len(study.pending())
    done = run_interruptible("pareto", study, args)
    if isinstance(done, int):  # interrupted, or runs without a result
        return done
    records, wall = done
    analysis = analyse(records, study.settings, problem, ga)
    timing = timing_fields(study, wall, out / "pareto.json")
    quick = bool(args.quick) or seeds < DEFAULT_SEEDS or budget < 15_000  # a smaller study than the full one
    paths = STUDY.write_outputs(STUDY.with_header(analysis, quick=quick, study_key=study.key, **timing,
                                                  jobs=args.jobs, scheduler=args.scheduler, runs_reused=reused), out)
    m = analysis["merged"]
    print(f"{len(records)} runs in {wall:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for s in analysis["per_seed"]:
        print(f"  run {s['run']}: front {s['front_size']}, hypervolume {s['hypervolume']:.4f}")
    print(f"  merged front: {m['size']} designs, hypervolume {m['hypervolume']:.4f}")
    g, b = analysis["ga_optimum"], analysis["best_on_front"]
    if g is not None:
        print(f"  GA optimum F {g['fitness']:.4f}, dominated by {g['dominated_by']} front designs")
    if b is not None:
        print(f"  best front design under the AHP weights: F {b['fitness']:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
