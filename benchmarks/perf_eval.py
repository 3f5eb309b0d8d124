"""Design-evaluation throughput: ``python -m benchmarks.perf_eval``.

Prints, all measured in this run on one core (the batch loop runs in one thread):

- designs per second of the compiled evaluation for the fast build (``-O3 -march=native``)
  and the portable build (``MIXOPT_PORTABLE=1``: ``-O2``), on the same 1,000 designs. This
  machine is noisy (one build measured 7,600-22,700 designs/s within minutes), so the two are
  timed in alternation, several rounds of best-of-``--repeats`` each, and each keeps its best
  round;
- the cost split of ``MixingArmProblem.evaluate`` at populations of 100 and 1,000: the
  dynamics (mixing cycle + sized Newton-Euler, timed as its own compiled function), the rest
  of the metrics (the full compiled call minus the dynamics) and Python (gene checks,
  material lookup, fitness: ``evaluate`` minus the compiled call);
- the per-call cost of ``evaluate`` and of the compiled call at batch sizes 1, 10, 100 and
  1,000 (per call and per design), and the call overhead of a compiled function that does
  almost nothing;
- last, the line ``fast build vs portable build: N.NNx``.

Target (DESIGN.md): >= 5,000 designs/s.
"""

from __future__ import annotations

import argparse
import json
import sys

import casadi as ca
import numpy as np

from mixopt.evaluation import evaluator as evmod
from mixopt.evaluation import model
from mixopt.model import compiled
from mixopt.problem import MixingArmProblem

from ._io import best_time as best

BATCH_SIZES = (1, 10, 100, 1000)


def evaluation_function(ev, *, portable: bool) -> compiled.BatchedFunction:
    """The evaluator's compiled function (same library name, topology and sources), built
    with the fast or the portable flags. The fast one is the library ``ev`` itself uses."""
    S, N = ev.n_seg, ev.config.samples
    lib = compiled.load_or_build("mixopt_eval", (S, N, ev.smooth), evmod._SOURCES,
                                 lambda: {f.name(): f for f in [model.build_evaluation(S, N, smooth=ev.smooth)]},
                                 flags=compiled.compiler_flags(portable=portable),
                                 what="the evaluation model, about a minute")
    return lib[f"evaluate_{S}seg_{N}s" + ("" if ev.smooth is None else "_smooth")]


def interleaved_best(fns: dict, repeats: int, rounds: int) -> dict[str, float]:
    """Best wall time (s) of each callable, timed in alternation for ``rounds`` rounds of
    best-of-``repeats``, so that a slow spell of the machine hits every one alike."""
    out = {k: float("inf") for k in fns}
    for _ in range(rounds):
        for k, fn in fns.items():
            out[k] = min(out[k], best(fn, repeats))
    return out


def per_call(fn, n_calls_target: int, repeats: int) -> float:
    """Best per-call time (s) of ``fn``, timing loops of enough calls to last a few ms."""
    inner = max(1, n_calls_target)
    return best(lambda: [fn() for _ in range(inner)], repeats) / inner


def call_overhead(repeats: int) -> float:
    """Per-call time (s) of a compiled function of the evaluation's input shapes that does
    almost nothing, at one sample: what ``BatchedFunction.__call__`` itself costs."""
    d, c, k = ca.SX.sym("d", 13), ca.SX.sym("c", 3), ca.SX.sym("k", 8)
    f = ca.Function("perf_noop", [d, c, k], [d[0] + c[0] + k[0], d[1:3]])
    fn = compiled.load_or_build("perf_noop", (), [], lambda: {"perf_noop": f})["perf_noop"]
    D, C, K = np.ones((13, 1)), np.ones(3), np.ones(8)
    return per_call(lambda: fn(D, C, K), 2000, repeats)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="best of this many timings per round")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of alternating fast/portable timings")
    ap.add_argument("--json", help="also write the figures to this JSON file")
    args = ap.parse_args(argv)
    if args.repeats < 1 or args.rounds < 1:
        print("perf_eval: --repeats and --rounds must be >= 1", file=sys.stderr)
        return 2
    problem = MixingArmProblem()
    ev = problem.evaluator
    S, N = ev.n_seg, ev.config.samples
    builds = {"fast": evaluation_function(ev, portable=False), "portable": evaluation_function(ev, portable=True)}
    dyn_lib = compiled.load_or_build("mixopt_eval_dyn", (S, N), evmod._SOURCES,
                                     lambda: {f.name(): f for f in [model.build_evaluation(S, N, dynamics_only=True)]})
    dyn_fn = dyn_lib[f"dynamics_{S}seg_{N}s"]
    sizes = {"full_n_instructions": model.build_evaluation(S, N).n_instructions(),
             "dynamics_n_instructions": model.build_evaluation(S, N, dynamics_only=True).n_instructions()}
    out = {"samples_per_cycle": N, **sizes, "builds": {}, "populations": {}, "per_call": {}}
    print(f"evaluation graph: {sizes['full_n_instructions']} instructions "
          f"(dynamics part {sizes['dynamics_n_instructions']}), {N} samples per cycle")
    cond = ev.default_condition()

    # -- fast vs portable build, same designs, alternating --------------------------------
    n_pop = 1000
    D = problem.space.to_evaluation(problem.space.latin_hypercube(n_pop, seed=n_pop))
    t = interleaved_best({k: (lambda f=f: f(D.T, cond, ev.constants, N=n_pop)) for k, f in builds.items()},
                         args.repeats, args.rounds)
    for k, f in builds.items():
        flags = compiled.compiler_flags(portable=k == "portable")
        out["builds"][k] = {"flags": list(flags), "designs_per_s": n_pop / t[k], "library": f.path}
        print(f"{k:8s} build ({' '.join(flags)}): {n_pop / t[k]:9.0f} designs/s "
              f"(best of {args.rounds} alternating rounds x {args.repeats}, {n_pop} designs per call)")
    ratio = t["portable"] / t["fast"]
    out["fast_vs_portable"] = ratio

    # -- cost split of problem.evaluate (fast build) ----------------------------------------
    for n_pop in (100, 1000):
        X = problem.space.latin_hypercube(n_pop, seed=n_pop)
        D = problem.space.to_evaluation(X)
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

    # -- per-call cost by batch size ----------------------------------------------------------
    print("per-call cost (fast build)      problem.evaluate            compiled call")
    print("  batch size      ms/call   ms/design      ms/call   ms/design")
    for n in BATCH_SIZES:
        X = problem.space.latin_hypercube(n, seed=10 + n)
        D = problem.space.to_evaluation(X)
        calls = max(1, 200 // n)  # loops of a few ms: single calls are below the timer's noise
        t_eval = per_call(lambda: problem.evaluate(X), calls, args.repeats)
        t_fn = per_call(lambda: ev._fn(D.T, cond, ev.constants, N=n), calls, args.repeats)
        out["per_call"][n] = {"evaluate_ms_per_call": 1e3 * t_eval, "evaluate_ms_per_design": 1e3 * t_eval / n,
                              "compiled_ms_per_call": 1e3 * t_fn, "compiled_ms_per_design": 1e3 * t_fn / n}
        print(f"  {n:10d} {1e3 * t_eval:12.4f} {1e3 * t_eval / n:11.4f} {1e3 * t_fn:12.4f} {1e3 * t_fn / n:11.4f}")
    single = out["per_call"][1]["evaluate_ms_per_design"] / out["per_call"][100]["evaluate_ms_per_design"]
    out["single_vs_batch100_per_design"] = single
    print(f"one design per call vs batches of 100, per design: {single:.2f}x (target <= 3x)")
    t_over = call_overhead(args.repeats)
    out["compiled_call_overhead_us"] = 1e6 * t_over
    print(f"compiled call overhead (a function doing almost nothing, 1 sample): {1e6 * t_over:.1f} us per call")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    print(f"fast build vs portable build: {ratio:.2f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
