"""Every optimiser once on the default problem: ``python3 tasks.py run optimisers_table``.

One seed, the full default budget (15,000 evaluations = population 100 x 150 generations for
the stochastic methods; SQP stops by its iteration limit and reports its evaluations beside
the budget). Prints a table of final fitness, feasibility, function / gradient evaluations
and wall time, beside the baseline design; ``--write`` also writes it to
``results/optimisers_table.md`` and the run records to ``results/optimisers_table.json``.
Table-driven: one dict of methods and options, one loop. The SQP rows include building the
CasADi graph and solver (about 6 s) the first time a configuration is used in the process.
"""

from __future__ import annotations

import time
from typing import Any

from mixopt.commands.common import RESULTS, OneLineParser, atomic_write, markdown_table, write_json
from mixopt.optimisers import DEFAULT_BUDGET, run
from mixopt.problem import MixingArmProblem

#: row label -> (method, options)
METHODS: dict[str, tuple[str, dict[str, Any]]] = {
    "GA (DEAP, paper settings)": ("ga", {}),
    "PSO (constriction, gbest)": ("pso", {}),
    "DE (scipy, best1bin)": ("de", {}),
    "NSGA-II (DEAP, 4 objectives)": ("nsga2", {}),
    "SQP (CasADi sqpmethod, from baseline)": ("sqp", {"start": "baseline"}),
    "SQP (CasADi sqpmethod, random start)": ("sqp", {"start": "random"}),
    "IPOPT (CasADi, from baseline)": ("sqp", {"solver": "ipopt", "start": "baseline"}),
}

HEADER = ["method", "fitness", "feasible", "mass kg", "stiffness N/mm", "nfev", "njev", "budget", "status",
          "wall s"]


def main(argv=None) -> int:
    ap = OneLineParser(prog="mixopt optimisers_table", description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=0, help="seed of every method's run (default 0)")
    ap.add_argument("--budget", type=int, default=DEFAULT_BUDGET,
                    help=f"evaluations per method, >= 100 (default {DEFAULT_BUDGET})")
    ap.add_argument("--write", action="store_true", help="write results/optimisers_table.{md,json}")
    args = ap.parse_args(argv)
    if args.seed < 0:
        ap.error(f"--seed must be >= 0, got {args.seed}")
    if args.budget < 100:
        ap.error(f"--budget must be >= 100 evaluations, got {args.budget}")

    problem = MixingArmProblem()
    t0 = time.perf_counter()
    base = problem.evaluate(problem.baseline_x[None, :])
    rows = [["baseline design", float(base.fitness[0]), bool(base.feasible[0]), float(base.objectives[0, 0]),
             float(base.objectives[0, 1]), 1, 0, "-", "-", time.perf_counter() - t0]]
    records = {}
    for label, (method, options) in METHODS.items():
        r = run(problem, method, budget=args.budget, rng=args.seed, **options)
        records[label] = r.to_json()
        rows.append([label, r.fitness, r.feasible, r.objectives["mass_kg"], r.objectives["stiffness_n_per_mm"],
                     r.nfev, r.njev, args.budget, r.message.split(";")[0] if method == "sqp" else r.message,
                     r.wall_time_s])
        print(f"{label}: fitness {r.fitness:.4f}, feasible {r.feasible}, nfev {r.nfev}, njev {r.njev}, "
              f"{r.wall_time_s:.1f} s", flush=True)
    table = markdown_table(HEADER, rows)
    print()
    print(table)
    if args.write:
        RESULTS.mkdir(exist_ok=True)
        atomic_write(RESULTS / "optimisers_table.md",
                     f"# Optimisers on the default problem (seed {args.seed}, budget {args.budget})\n\n{table}\n")
        write_json(RESULTS / "optimisers_table.json", {"seed": args.seed, "budget": args.budget,
                                                       "records": records})
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
