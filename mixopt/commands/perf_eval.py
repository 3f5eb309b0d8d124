"""Design-evaluation throughput: ``python -m benchmarks.perf_eval``.

Prints designs per second of ``MixingArmProblem.evaluate`` for populations of 100 and 1,000
(compiled C, one core: the batch loop runs in one thread), and the cost split: the dynamics
(mixing cycle + sized Newton-Euler, timed as its own compiled function), the rest of the
metrics (stress, stiffness, energy, frequency: the full compiled call minus the dynamics)
and Python overhead (gene checks, material lookup, fitness: ``evaluate`` minus the compiled
call). Target (DESIGN.md): >= 5,000 designs/s.
"""

from __future__ import annotations

import argparse
import json
import sys


from mixopt.evaluation import model
from mixopt.model import compiled
from mixopt.problem import MixingArmProblem
from mixopt.spec.provenance import source_files

from mixopt.commands.common import best_time as best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    if args.repeats < 1:
        print("perf_eval: --repeats must be >= 1", file=sys.stderr)
        return 2
    problem = MixingArmProblem()
    ev = problem.evaluator
    S, N = ev.n_seg, ev.config.samples
    # the graph's sources, found from its module (not the evaluator's private list)
    dyn_lib = compiled.load_or_build("mixopt_eval_dyn", (S, N), source_files(["mixopt.evaluation.model"]),
                                     lambda: {f.name(): f for f in [model.build_evaluation(S, N, dynamics_only=True)]})
    dyn_fn = dyn_lib[f"dynamics_{S}seg_{N}s"]
    sizes = {"full_n_instructions": model.build_evaluation(S, N).n_instructions(),
             "dynamics_n_instructions": model.build_evaluation(S, N, dynamics_only=True).n_instructions()}
    out = {"samples_per_cycle": N, **sizes, "populations": {}}
    print(f"evaluation graph: {sizes['full_n_instructions']} instructions "
          f"(dynamics part {sizes['dynamics_n_instructions']}), {N} samples per cycle")
    for n_pop in (100, 1000):
        X = problem.space.latin_hypercube(n_pop, seed=n_pop)
        D = problem.space.to_evaluation(X)
        cond = ev.default_condition()
        problem.evaluate(X)
        t_eval = best(lambda: problem.evaluate(X), args.repeats)
        t_full = best(lambda: ev._fn(D.T, cond, ev.constants, N=n_pop), args.repeats)
        t_dyn = best(lambda: dyn_fn(D.T, cond, ev.constants, N=n_pop), args.repeats)
        rate = n_pop / t_eval
        parts = {"dynamics": t_dyn, "metrics": max(t_full - t_dyn, 0.0), "python_overhead": max(t_eval - t_full, 0.0)}
        split = {k: v / sum(parts.values()) for k, v in parts.items()}  # best-of timings: shares of their sum
        out["populations"][n_pop] = {"designs_per_s": rate, "us_per_design": 1e6 * t_eval / n_pop,
                                     "split": split}
        print(f"population {n_pop:5d}: {rate:9.0f} designs/s ({1e6 * t_eval / n_pop:.1f} us/design); "
              f"dynamics {100 * split['dynamics']:.0f} %, metrics {100 * split['metrics']:.0f} %, "
              f"Python {100 * split['python_overhead']:.0f} %")
    ok = all(p["designs_per_s"] >= 5000 for p in out["populations"].values())
    print(f"target >= 5,000 designs/s: {'met' if ok else 'NOT met'}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
