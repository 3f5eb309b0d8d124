"""Cost of one gradient evaluation in evaluation-equivalents: ``python3 tasks.py run cost_ratio``.

On this machine, for the problem's CasADi model (the functions the gradient methods call,
:func:`mixopt.optimisers.gradient_model.model_functions`, at KS ``--smooth``):

* ``t_eval``: the per-design time of ``problem.evaluate`` on batches of ``--batch`` (100)
  random designs (compiled C, the way the population methods evaluate);
* ``t_fg``: one evaluation of ``(F, g)`` of the CasADi model at one design;
* ``t_jac``: one gradient of ``F`` with the Jacobian of ``g`` (what a gradient method pays per
  iterate).

Each is the best of ``--repeats`` timings of a loop (the least disturbed measurement), the
loops timed in alternation (:data:`ROUNDS` rounds) so that a slow spell of a shared machine
hits every one alike, in the same run, on the functions the solvers use (the compiled ``"tangents"`` route for the mixing
arm; see :mod:`mixopt.optimisers.gradient_model`). ``--vm`` also times the same two functions
on CasADi's virtual machine (``route="vm"``, the route before). Printed and
written to ``--out`` (JSON): ``cost_ratio = t_jac / t_eval`` (one
gradient evaluation in evaluation-equivalents: the ``cost_ratio`` option of the gradient
methods) and ``fg_ratio = t_fg / t_eval`` (what one model evaluation inside a solver costs,
counted as one evaluation).
"""

from __future__ import annotations

import platform
import sys
import time
from pathlib import Path

import numpy as np

from mixopt.commands.common import OneLineParser, write_json
from mixopt.commands.perf_eval import interleaved_best
from mixopt.optimisers.gradient_model import default_route, model_functions
from mixopt.problem import MixingArmProblem

#: rounds of the interleaved timings (each a best of ``repeats``)
ROUNDS = 3


def vm_pair(problem, smooth: float):
    """``fn`` and ``jac`` on CasADi's virtual machine, and the seconds their graph took."""
    t0 = time.perf_counter()
    fn, jac = model_functions(problem, smooth, route="vm")
    return fn, jac, time.perf_counter() - t0


def baseline_pair(problem, smooth: float):
    """``fn`` and ``jac`` built as before issue 29 (:class:`~mixopt.optimisers.tangent_model.TangentModel`'s
    ``baseline``: 8-wide direction padding, ``DM`` conversions)."""
    from mixopt.optimisers.gradient_model import continuous_bounds
    from mixopt.optimisers.tangent_model import tangent_functions

    fn, jac, _ = tangent_functions(problem, float(smooth), *continuous_bounds(problem), baseline=True)
    return fn, jac


def measure(problem, *, smooth: float = 100.0, batch: int = 100, repeats: int = 5, calls: int = 20,
            seed: int = 0, vm: bool = False, baseline: bool = False) -> dict:
    """The timings and ratios (see the module docstring)."""
    rng = np.random.default_rng(seed)
    X = problem.space.latin_hypercube(batch, seed) if hasattr(problem, "space") else (
        problem.xl + rng.random((batch, problem.n_var)) * (problem.xu - problem.xl))
    t0 = time.perf_counter()
    fn, jac = model_functions(problem, smooth)
    build_s = time.perf_counter() - t0
    integ = np.asarray(problem.integrality, bool)
    z = rng.random((calls, fn.size1_in(0)))
    P = [problem.material_parameters(x[integ]) for x in X[:calls]]
    problem.evaluate(X)  # load the compiled library before timing
    jac(z[0], P[0])
    loops = {"eval": lambda: problem.evaluate(X), "fg": lambda: [fn(z[i], P[i]) for i in range(calls)],
             "jac": lambda: [jac(z[i], P[i]) for i in range(calls)]}
    if baseline:
        bfn, bjac = baseline_pair(problem, smooth)
        bjac(z[0], P[0])
        loops.update({"baseline_fg": lambda: [bfn(z[i], P[i]) for i in range(calls)],
                      "baseline_jac": lambda: [bjac(z[i], P[i]) for i in range(calls)]})
    graph_s = 0.0
    if vm:
        cfn, cjac, graph_s = vm_pair(problem, smooth)
        cjac(z[0], P[0])
        loops.update({"vm_fg": lambda: [cfn(z[i], P[i]) for i in range(calls)],
                      "vm_jac": lambda: [cjac(z[i], P[i]) for i in range(calls)]})
    # in alternation, so that a slow spell of a shared machine hits every loop alike
    best = interleaved_best(loops, repeats, ROUNDS)
    t_eval = best["eval"] / batch
    t_fg, t_jac = best["fg"] / calls, best["jac"] / calls
    doc_c: dict = {}
    for key in ("baseline", "vm"):
        if f"{key}_jac" in best:
            tf, tj = best[f"{key}_fg"] / calls, best[f"{key}_jac"] / calls
            doc_c[key] = {"cost_ratio": tj / t_eval, "fg_ratio": tf / t_eval, "t_fg_s": tf, "t_jac_s": tj}
    if vm:
        doc_c["vm"]["build_s"] = graph_s
    return {**doc_c, "cost_ratio": t_jac / t_eval, "fg_ratio": t_fg / t_eval, "t_eval_per_design_s": t_eval,
            "t_fg_s": t_fg, "t_jac_s": t_jac, "smooth": smooth, "batch": batch, "repeats": repeats, "calls": calls,
            "model_functions_build_s": build_s, "route": default_route(problem, smooth),
            "machine": {"python": platform.python_version(), "platform": platform.platform(),
                        "processor": platform.processor()}}


def main(argv=None) -> int:
    ap = OneLineParser(prog="mixopt cost_ratio", description=__doc__.splitlines()[0])
    ap.add_argument("--smooth", type=float, default=100.0,
                    help="KS (Kreisselmeier-Steinhauser) sharpness of the smoothed max / min (default 100)")
    ap.add_argument("--batch", type=int, default=100, help="designs per evaluate() batch timed for t_eval (default 100)")
    ap.add_argument("--repeats", type=int, default=5, help="timings per loop; the best is kept (default 5)")
    ap.add_argument("--vm", action="store_true", help="also time the functions on CasADi's virtual machine")
    ap.add_argument("--baseline", action="store_true",
                    help="also time the functions as built before issue 29 (8-wide padding, DM conversions)")
    ap.add_argument("--out", type=Path, default=Path("cost_ratio.json"),
                    help="JSON to write (default ./cost_ratio.json)")
    args = ap.parse_args(argv)
    if args.batch < 1 or args.repeats < 1 or not args.smooth > 0:
        ap.error(f"--batch and --repeats must be >= 1 and --smooth > 0, got {args.batch}, {args.repeats}, "
                 f"{args.smooth}")
    doc = measure(MixingArmProblem(), smooth=args.smooth, batch=args.batch, repeats=args.repeats,
                  vm=args.vm, baseline=args.baseline)
    print(f"problem.evaluate: {doc['t_eval_per_design_s'] * 1e6:.1f} us per design (batches of {args.batch})")
    print(f"model (F, g):     {doc['t_fg_s'] * 1e6:.1f} us  -> {doc['fg_ratio']:.2f} evaluation-equivalents "
          f"({doc['route']} route)")
    print(f"model Jacobian:   {doc['t_jac_s'] * 1e6:.1f} us  -> cost_ratio {doc['cost_ratio']:.2f}")
    if "baseline" in doc:
        c = doc["baseline"]
        print(f"before issue 29 (same run): (F, g) {c['t_fg_s'] * 1e6:.1f} us -> {c['fg_ratio']:.2f}; "
              f"Jacobian {c['t_jac_s'] * 1e6:.1f} us -> cost_ratio {c['cost_ratio']:.2f}")
    if "vm" in doc:
        c = doc["vm"]
        print(f"virtual machine (graph {c['build_s']:.0f} s): (F, g) {c['t_fg_s'] * 1e6:.1f} us -> "
              f"{c['fg_ratio']:.2f}; Jacobian {c['t_jac_s'] * 1e6:.1f} us -> cost_ratio {c['cost_ratio']:.2f}")
    print(f"wrote {write_json(args.out, doc)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
