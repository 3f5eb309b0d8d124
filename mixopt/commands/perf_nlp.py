"""Gradient solvers on compiled C vs on CasADi's virtual machine: ``python -m benchmarks.perf_nlp``.

Builds IPOPT on the scaled parametric model of ``MixingArmProblem.casadi_model_parametric``
(continuous genes scaled to [0, 1], material properties as the parameter; the form of
``studies.reference``) twice:

- on the SX graph (today's solvers): the time to build the graph and the solver;
- from C generated for the solver's functions (:func:`mixopt.model.compiled_nlp.load_or_build_nlpsol`):
  the time of the first build (a cold cache: graph, code generation, compiler) and of a
  cached build (the library verified and loaded, no graph);

then solves the same material assignments with both, timed in alternation, and reports the
per-solve times, their ratio and the largest difference of the optima found.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

import mixopt
from mixopt.commands.common import add_json, counts_error, write_json_option
from mixopt.evaluation import evaluator as evmod
from mixopt.model import compiled_nlp
from mixopt.problem import MixingArmProblem

PKG = Path(mixopt.__file__).parent
SOURCES = [*evmod.GRAPH_SOURCES, PKG / "problem" / "problem.py", PKG / "fitness" / "fitness.py", Path(__file__)]


def scaled_nlp(problem, smooth: float) -> dict:
    """``max F(z; p)`` as ``min -F`` with ``x = lo + z (hi - lo)``, ``0 <= z <= 1``."""
    integ = np.asarray(problem.space.integrality, bool)
    lo, hi = problem.space.xl[~integ], problem.space.xu[~integ]
    x, p, F, g = problem.casadi_model_parametric(smooth=smooth)
    z = ca.SX.sym("z", x.shape[0])
    Fz, gz = ca.Function("model", [x, p], [F, g])(lo + z * (hi - lo), p)
    return {"x": z, "p": p, "f": -Fz, "g": gz}


def fingerprint(problem, smooth: float) -> tuple:
    """Every number the NLP graph holds beyond the source files: the cache key's topology."""
    ev, norm = problem.evaluator, problem.normalisation
    cond = problem.condition if problem.condition is not None else ev.default_condition()
    return (smooth, ev.n_seg, ev.config.samples, tuple(np.round(ev.constants, 15)), tuple(np.round(cond, 15)),
            tuple(problem.weights), tuple(norm.minimum), tuple(norm.maximum), tuple(problem.space.xl),
            tuple(problem.space.xu))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt perf_nlp", description=__doc__.splitlines()[0])
    ap.add_argument("--assignments", type=int, default=16, help="material assignments solved (default 16)")
    ap.add_argument("--smooth", type=float, default=100.0,
                    help="KS (Kreisselmeier-Steinhauser) sharpness of the smoothed max / min (default 100)")
    ap.add_argument("--hessian", default="limited-memory", choices=["limited-memory", "exact"],
                    help="IPOPT's Hessian: L-BFGS or the exact one (default limited-memory)")
    ap.add_argument("--flags", help="compiler flags of the NLP library, e.g. '-O0' (default: nlp_flags(), -O1; "
                                    "a cold build of this model takes tens of minutes)")
    add_json(ap)
    args = ap.parse_args(argv)
    if counts_error("perf_nlp", args, "assignments"):
        return 2
    problem = MixingArmProblem()
    flags = tuple(args.flags.split()) if args.flags else compiled_nlp.nlp_flags()
    dopts = {"ipopt.hessian_approximation": args.hessian}
    opts: dict[str, Any] = {"print_time": False, "error_on_fail": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.max_iter": 500, "ipopt.tol": 1e-8}

    t0 = time.perf_counter()
    nlp = scaled_nlp(problem, args.smooth)
    t_graph = time.perf_counter() - t0
    t0 = time.perf_counter()
    sx = ca.nlpsol("perf_sx", "ipopt", nlp, {**opts, **dopts})
    t_sx_build = time.perf_counter() - t0

    def build_compiled():
        return compiled_nlp.load_or_build_nlpsol("perf_mixing_arm", "ipopt", fingerprint(problem, args.smooth),
                                                 SOURCES, lambda: scaled_nlp(problem, args.smooth), opts,
                                                 derivative_options=dopts, flags=flags)

    t0 = time.perf_counter()
    build_compiled()  # cold cache: graph, codegen, compiler; warm: just the load
    t_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    comp = build_compiled()
    t_cached = time.perf_counter() - t0

    S = problem.space.n_seg
    mats = list(itertools.product(range(len(problem.space.catalogue)), repeat=S))[:args.assignments]
    z0 = np.full(nlp["x"].shape[0], 0.5)
    t_solve = {"sx": 0.0, "compiled": 0.0}
    diffs, fails = [], 0
    for m in mats:  # alternating, so a slow spell of the machine hits both
        pval = problem.material_parameters(m)
        res = {}
        for k, s in (("sx", sx), ("compiled", comp)):
            t0 = time.perf_counter()
            r = s(x0=z0, p=pval, lbx=0.0, ubx=1.0, lbg=-np.inf, ubg=-1e-6)
            t_solve[k] += time.perf_counter() - t0
            res[k] = -float(r["f"])
            fails += not s.stats()["success"]
        diffs.append(abs(res["sx"] - res["compiled"]) / max(abs(res["sx"]), 1e-12))
    n = len(mats)
    out = {"flags": list(flags), "hessian": args.hessian, "assignments": n,
           "graph_build_s": t_graph, "sx_solver_build_s": t_sx_build, "compiled_first_build_s": t_first,
           "compiled_cached_build_s": t_cached, "sx_s_per_solve": t_solve["sx"] / n,
           "compiled_s_per_solve": t_solve["compiled"] / n, "max_relative_optimum_difference": max(diffs),
           "unsuccessful_solves": fails}
    print(f"IPOPT ({args.hessian} Hessian) on the parametric mixing-arm model, {n} material assignments, "
          f"library compiled with {' '.join(flags)}")
    print(f"  SX graph:  build {t_graph:.2f} s (graph) + {t_sx_build:.2f} s (solver) = {t_graph + t_sx_build:.2f} s")
    print(f"  compiled:  first build {t_first:.2f} s ({'cold' if t_first > 5 * t_cached else 'warm'} cache), "
          f"cached build {t_cached:.3f} s")
    print(f"  per solve: SX {1e3 * out['sx_s_per_solve']:.0f} ms, compiled {1e3 * out['compiled_s_per_solve']:.0f} ms "
          f"({out['sx_s_per_solve'] / out['compiled_s_per_solve']:.2f}x)")
    print(f"  largest relative difference of the optima: {max(diffs):.1e}; unsuccessful solves: {fails}")
    write_json_option(args.json, out)
    print(f"cached compiled solver build: {t_cached:.3f} s (target < 1 s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
