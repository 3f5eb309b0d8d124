"""GA operator sensitivity (claim C12): ``python3 tasks.py run sensitivity``.

Runs the paper's GA on a grid of crossover rates pc x mutation rates pm (default 5 x 5:
pc 0.70-0.90, pm 0.02-0.10, 10 seeds per cell, population 100 x 150 generations), in a
process pool (default) or on a Dask cluster, and writes ``sensitivity.json``,
``sensitivity.md``, ``sensitivity_heatmaps.png`` and ``sensitivity_convergence.png`` to the
output folder. Finished runs are kept in ``<out>/runs/<study key>/`` and skipped on a rerun
with the same settings and code version.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from mixopt.commands.common import (
    OneLineParser,
    add_no_progress,
    add_problem,
    default_jobs,
    output_folder,
    problem_file,
    run_interruptible,
    seeded_study_error,
    timing_fields,
)

QUICK: dict[str, Any] = {"pc": (0.75, 0.85), "pm": (0.03, 0.08), "seeds": 2, "budget": 400, "options": {"population": 20}}


def _floats(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from None

def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt sensitivity", description=__doc__.splitlines()[0])
    p.add_argument("--pc", type=_floats, default=None, help="crossover rates (default 0.7,0.75,0.8,0.85,0.9)")
    p.add_argument("--pm", type=_floats, default=None, help="mutation rates (default 0.02,0.04,0.06,0.08,0.1)")
    p.add_argument("--seeds", type=int, default=None, help="runs per cell (default 10; --quick: 2)")
    p.add_argument("--budget", type=int, default=None,
                   help="evaluations per run (default 15000 = 100 x 150; --quick: 400 = 20 x 20)")
    p.add_argument("--seed", type=int, default=2024, help="study seed; per-run seeds derive from it (default 2024)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--jobs", type=int, default=default_jobs(),
                   help="worker processes (default: the CPUs this process may use)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler to run on instead")
    p.add_argument("--quick", action="store_true", help="a 2 x 2 grid, 2 seeds, population 20 x 20 generations")
    add_problem(p, note="the C12 verdict then reads the paper's claim, made for its mixing arm, on that machine")
    add_no_progress(p)
    return p


def rate_error(pc, pm) -> str | None:
    """Why the crossover rates ``pc`` and mutation rates ``pm`` cannot form the grid (one line), or None."""
    if not all(0 <= v <= 1 for v in (*pc, *pm)):
        return f"--pc and --pm must be probabilities in [0, 1], got {list(pc)} and {list(pm)}"
    if max(pm) > 0.14:
        return f"--pm must stay <= 0.14 (the GA's pm_max, the top of the paper's range), got {max(pm)}"
    if len(set(pc)) != len(pc) or len(set(pm)) != len(pm):
        return "--pc and --pm must not repeat a value"
    return None


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_path = problem_file("sensitivity", args)  # every check of the file, before any run

    q: dict[str, Any] = QUICK if args.quick else {}
    pc = args.pc or q.get("pc") or (0.70, 0.75, 0.80, 0.85, 0.90)
    pm = args.pm or q.get("pm") or (0.02, 0.04, 0.06, 0.08, 0.10)
    seeds = args.seeds if args.seeds is not None else q.get("seeds", 10)
    budget = args.budget if args.budget is not None else q.get("budget", 15_000)
    options = dict(q.get("options", {}))
    out = output_folder(args.out, args.quick, problem_path)
    err = seeded_study_error(seeds, budget, options.get("population", 100), args, out, rate_error(pc, pm))
    if err:
        print(f"sensitivity: error: {err}", file=sys.stderr)
        return 2

    from mixopt.studies.sensitivity import DEFAULT_SEEDS, STUDY, analyse, build_study

    study = build_study(out / "runs", pc=sorted(pc), pm=sorted(pm), seeds=seeds, budget=budget,
                        seed=args.seed, options=options, problem_file=problem_path)
    reused = len(study.tasks) - len(study.pending())  # runs finished by an earlier invocation
    done = run_interruptible("sensitivity", study, args)
    if isinstance(done, int):  # interrupted, or runs without a result
        return done
    records, wall = done
    analysis = analyse(records, study.settings)
    timing = timing_fields(study, wall, out / "sensitivity.json")
    quick = bool(args.quick) or seeds < DEFAULT_SEEDS or budget < 15_000  # a smaller study than the full one
    paths = STUDY.write_outputs(STUDY.with_header(analysis, quick=quick, study_key=study.key, **timing,
                                                  jobs=args.jobs, scheduler=args.scheduler, runs_reused=reused,
                                                  run_wall_time_s_sum=sum(r.get("wall_time_s", 0.0) for r in records)),
                                out)
    c = analysis["claims"]["C12"]
    print(f"{len(records)} runs ({len(study.tasks)} in the study) in {wall:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    b = c["parts"].get("best", {}).get("best_cell")
    if b:
        print(f"  best cell pc {b['pc']:g}, pm {b['pm']:g}: mean fitness {b['mean_fitness']:.4f}")
    for k, part in c["parts"].items():
        print(f"  C12 {k}: {part['verdict']}")
    print(f"  C12: {c['verdict']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
