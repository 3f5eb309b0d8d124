"""Design-evaluation throughput: ``python3 tasks.py run perf_eval``.

Prints, all measured in this run on one core (the batch loop runs in one thread):

- designs per second of the compiled per-condition graph for the fast build (``-O3
  -march=native``), the portable build (``MIXOPT_PORTABLE=1``: ``-O2``), both with
  :data:`~mixopt.model.compiled.CALL_FLAGS`, the fast one with lane-vectorised batch loops
  (:mod:`mixopt.model.lanes`, which compile a graph this large at ``-O1``; the portable build
  keeps the scalar loop), the fast build's flags with the scalar batch loop (``scalar``,
  every build before the lane loops), and the
  baseline (plain ``-O2`` and the scalar loop, every build before issue 16), on the same 1,000
  designs x envelope boom angles. This machine is
  noisy (one build measured 7,600-22,700 designs/s within minutes), so the three are timed in
  alternation, several rounds of best-of-``--repeats`` each, and each keeps its best round;
- designs per second of ``MixingArmProblem.evaluate`` over the working envelope against the
  single-condition evaluation (drives sized at the paper's design condition and the arm
  evaluated there), in alternation, and the cost split of the envelope evaluation at
  populations of 100 and 1,000: drive sizing (its own compiled graph), the per-condition
  graph, and Python (gene checks, material lookup, aggregation, fitness);
- the per-call cost of ``evaluate`` and of the compiled call at batch sizes 1, 10, 100 and
  1,000 (per call and per design), and the call overhead of a compiled function that does
  almost nothing;
- the per-condition graph's cost per cycle sample at fewer samples per cycle (``--sample-counts``,
  in alternation with the model's own count): the graph is straight-line code whose size grows
  with the samples, so this is what its size costs (the gain a compact per-sample loop could
  bring, at most);
- last, the line ``fast build vs portable build: N.NNx``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

import casadi as ca
import numpy as np

from mixopt.commands.common import add_json, counts_error, write_json_option
from mixopt.commands.common import best_time as best
from mixopt.evaluation import model
from mixopt.evaluation.envelope import Envelope
from mixopt.evaluation.evaluator import Evaluator, condition_function, sizing_function
from mixopt.model import compiled, lanes
from mixopt.problem import MixingArmProblem

BATCH_SIZES = (1, 10, 100, 1000)
#: the flags every library was built with before issue 16 (its "today's designs/s")
BASELINE_FLAGS = ("-O2",)


def evaluation_function(ev, *, portable: bool, flags: tuple[str, ...] | None = None,
                        lanes: bool = True) -> compiled.BatchedFunction:
    """The evaluator's per-condition graph, built with the fast or the portable flags (or
    ``flags``; ``lanes=False``: the scalar batch loop). The fast one with lane loops is the
    library ``ev`` itself uses."""
    return condition_function(ev.n_seg, ev.config.samples, ev.n_loads, ev.smooth, True, portable=portable,
                              layout=ev.layout, flags=flags, lanes=lanes)


def condition_columns(ev, D: np.ndarray):
    """Arguments of the per-condition graph for every design at every envelope boom angle."""
    env = ev.envelope
    R = ev.size_drives(D)
    A = len(env.angles_rad)
    idx = np.repeat(np.arange(len(D)), A)
    cond = np.column_stack([np.tile(env.angles_rad, len(D)), np.full(len(idx), env.concrete_weight_n),
                            np.tile(env.loads_n, (len(idx), 1))])
    return (np.ascontiguousarray(D[idx].T), np.ascontiguousarray(R[idx].T), np.ascontiguousarray(cond.T),
            ev.constants), len(idx)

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


def sample_cost(problem, counts, repeats: int, rounds: int, n_pop: int = 500) -> dict[int, float]:
    """Seconds per design-angle column per cycle sample of the per-condition graph (fast build)
    at each count of samples per cycle in ``counts``, on the same ``n_pop`` designs, timed in
    alternation (:func:`interleaved_best`)."""
    D = problem.space.to_evaluation(problem.space.latin_hypercube(n_pop, seed=n_pop))
    calls = {}
    for s in counts:
        ev = problem.evaluator if s == problem.evaluator.config.samples else \
            Evaluator(problem.evaluator.config.replace(samples=s), problem.base)
        f = evaluation_function(ev, portable=False)
        cols, n_cols = condition_columns(ev, D)
        calls[s] = (lambda f=f, cols=cols, n_cols=n_cols: f(*cols, N=n_cols)), n_cols
    t = interleaved_best({s: fn for s, (fn, _) in calls.items()}, repeats, rounds)
    return {s: t[s] / calls[s][1] / s for s in counts}


def _counts(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated integers, got {text!r}") from None
    if any(v < 2 for v in values):
        raise argparse.ArgumentTypeError(f"sample counts must be >= 2, got {text!r}")
    return values


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt perf_eval", description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7, help="best of this many timings per round")
    ap.add_argument("--rounds", type=int, default=5, help="rounds of alternating timings")
    ap.add_argument("--sample-counts", type=_counts, default=(8, 16),
                    help="samples per cycle at which to time the per-condition graph against the model's own "
                         "count (comma-separated; default 8,16; each compiles a small library once)")
    add_json(ap)
    args = ap.parse_args(argv)
    if counts_error("perf_eval", args, "repeats", "rounds"):
        return 2
    problem = MixingArmProblem()
    ev = problem.evaluator
    S, N, env = ev.n_seg, ev.config.samples, ev.envelope
    n_a, n_l = env.shape
    flags = {"fast": compiled.compiler_flags(portable=False), "portable": compiled.compiler_flags(portable=True),
             "scalar": compiled.compiler_flags(portable=False), "baseline": BASELINE_FLAGS}
    # what each build gets (a portable build keeps the scalar loop: mixopt.model.lanes.applies)
    lane_loops = {k: k in ("fast", "portable") and lanes.applies(f, compiled.cpu_features()) for k, f in flags.items()}
    builds = {k: evaluation_function(ev, portable=k == "portable", flags=f, lanes=lane_loops[k]) for k, f in flags.items()}
    sizes = {"condition_n_instructions": model.build_condition(S, N, n_l).n_instructions(),
             "sizing_n_instructions": model.build_sizing(S, N, n_a).n_instructions()}
    out: dict[str, Any] = {"samples_per_cycle": N, "envelope": {"angles": n_a, "loads": n_l}, **sizes, "builds": {},
           "populations": {}, "per_call": {}}
    print(f"per-condition graph ({n_l} loads): {sizes['condition_n_instructions']} instructions; drive sizing over "
          f"{n_a} boom angles: {sizes['sizing_n_instructions']}; {N} samples per cycle")

    # -- fast vs portable build, same designs, alternating --------------------------------
    n_pop = 1000
    D = problem.space.to_evaluation(problem.space.latin_hypercube(n_pop, seed=n_pop))
    cols, n_cols = condition_columns(ev, D)
    t = interleaved_best({k: (lambda f=f: f(*cols, N=n_cols)) for k, f in builds.items()}, args.repeats, args.rounds)
    for k, f in builds.items():
        out["builds"][k] = {"flags": list(flags[k]), "lane_loops": lane_loops[k], "conditions_per_s": n_cols / t[k],
                            "library": f.path}
        loop = "lane loop" if lane_loops[k] else "scalar loop"
        print(f"{k:8s} build ({' '.join(flags[k])}, {loop}): {n_cols / t[k]:9.0f} design-angle columns/s "
              f"(best of {args.rounds} alternating rounds x {args.repeats}, {n_cols} columns per call)")
    ratio = t["portable"] / t["fast"]
    out["fast_vs_portable"] = ratio
    out["fast_vs_baseline"] = t["baseline"] / t["fast"]
    out["portable_vs_baseline"] = t["baseline"] / t["portable"]
    out["lanes_vs_scalar_loop"] = t["scalar"] / t["fast"]
    print(f"fast build vs baseline build: {out['fast_vs_baseline']:.2f}x; portable vs baseline: "
          f"{out['portable_vs_baseline']:.2f}x (the baseline: {' '.join(BASELINE_FLAGS)} and the scalar loop, every "
          f"build before issue 16)")
    print(f"lane loop vs scalar loop, fast flags: {out['lanes_vs_scalar_loop']:.2f}x")

    # -- envelope vs single condition, same designs -------------------------------------------
    c = ev.default_condition()
    point = Envelope((c[0],), (c[2],), c[1])
    X = problem.space.latin_hypercube(n_pop, seed=7)
    Dx = problem.space.to_evaluation(X)
    t = interleaved_best({"envelope": lambda: ev.evaluate(Dx), "single": lambda: ev.evaluate(Dx, envelope=point)},
                         args.repeats, max(1, args.rounds // 2))
    out["envelope_vs_single"] = {"envelope_designs_per_s": n_pop / t["envelope"],
                                 "single_condition_designs_per_s": n_pop / t["single"],
                                 "cost_ratio": t["envelope"] / t["single"], "conditions": env.size}
    print(f"envelope ({n_a} angles x {n_l} loads = {env.size} conditions): {n_pop / t['envelope']:.0f} designs/s; "
          f"single condition: {n_pop / t['single']:.0f} designs/s; the envelope costs "
          f"{t['envelope'] / t['single']:.2f}x (its {env.size} conditions would cost {env.size}x one by one)")

    # -- cost split of problem.evaluate (fast build) ----------------------------------------
    size_fn = sizing_function(S, N, n_a, ev.smooth, True)
    lo, hi = env.load_range_n
    sizing = np.array([*env.angles_rad, env.concrete_weight_n, lo, hi])
    for n_pop in (100, 1000):
        X = problem.space.latin_hypercube(n_pop, seed=n_pop)
        D = problem.space.to_evaluation(X)
        problem.evaluate(X)
        cols, n_cols = condition_columns(ev, D)
        # the loop's values bound as defaults: each closure times this iteration's arrays, by construction
        t_eval = best(lambda X=X: problem.evaluate(X), args.repeats)
        t_size = best(lambda D=D, n_pop=n_pop: size_fn(D.T, sizing, ev.constants, N=n_pop), args.repeats)
        t_cond = best(lambda cols=cols, n_cols=n_cols: builds["fast"](*cols, N=n_cols), args.repeats)
        rate = n_pop / t_eval
        parts = {"drive_sizing": t_size, "conditions": t_cond, "python_overhead": max(t_eval - t_size - t_cond, 0.0)}
        split = {k: v / sum(parts.values()) for k, v in parts.items()}  # best-of timings: shares of their sum
        out["populations"][n_pop] = {"designs_per_s": rate, "us_per_design": 1e6 * t_eval / n_pop, "split": split}
        print(f"population {n_pop:5d}: {rate:9.0f} designs/s ({1e6 * t_eval / n_pop:.1f} us/design); "
              f"drive sizing {100 * split['drive_sizing']:.0f} %, conditions {100 * split['conditions']:.0f} %, "
              f"Python {100 * split['python_overhead']:.0f} %")

    # -- per-call cost by batch size ----------------------------------------------------------
    print("per-call cost (fast build)      problem.evaluate            compiled conditions call")
    print("  batch size      ms/call   ms/design      ms/call   ms/design")
    for n in BATCH_SIZES:
        X = problem.space.latin_hypercube(n, seed=10 + n)
        D = problem.space.to_evaluation(X)
        cols, n_cols = condition_columns(ev, D)
        calls = max(1, 200 // n)  # loops of a few ms: single calls are below the timer's noise
        t_eval = per_call(lambda X=X: problem.evaluate(X), calls, args.repeats)
        t_fn = per_call(lambda cols=cols, n_cols=n_cols: builds["fast"](*cols, N=n_cols), calls, args.repeats)
        out["per_call"][n] = {"evaluate_ms_per_call": 1e3 * t_eval, "evaluate_ms_per_design": 1e3 * t_eval / n,
                              "compiled_ms_per_call": 1e3 * t_fn, "compiled_ms_per_design": 1e3 * t_fn / n}
        print(f"  {n:10d} {1e3 * t_eval:12.4f} {1e3 * t_eval / n:11.4f} {1e3 * t_fn:12.4f} {1e3 * t_fn / n:11.4f}")
    single = out["per_call"][1]["evaluate_ms_per_design"] / out["per_call"][100]["evaluate_ms_per_design"]
    out["single_vs_batch100_per_design"] = single
    print(f"one design per call vs batches of 100, per design: {single:.2f}x (target <= 3x)")
    t_over = call_overhead(args.repeats)
    out["compiled_call_overhead_us"] = 1e6 * t_over
    print(f"compiled call overhead (a function doing almost nothing, 1 sample): {1e6 * t_over:.1f} us per call")

    # -- what the straight-line code's size costs: per cycle sample, at fewer samples ---------
    counts = tuple(sorted({*args.sample_counts, N}))
    per_sample = sample_cost(problem, counts, args.repeats, max(1, args.rounds // 2))
    out["per_sample_us"] = {s: 1e6 * v for s, v in per_sample.items()}
    out["per_sample_ratio_to_smallest"] = per_sample[N] / per_sample[counts[0]]
    print("per-condition graph, per design-angle column per cycle sample: "
          + ", ".join(f"{s} samples {1e6 * v:.2f} us" for s, v in per_sample.items())
          + f"; {N} vs {counts[0]} samples: {per_sample[N] / per_sample[counts[0]]:.2f}x per sample")
    write_json_option(args.json, out)
    print(f"fast build vs portable build: {ratio:.2f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
