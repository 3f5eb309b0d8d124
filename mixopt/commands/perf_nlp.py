"""Gradient solvers on compiled C vs on CasADi's virtual machine: ``python3 tasks.py run perf_nlp``.

IPOPT (L-BFGS Hessian) on the scaled parametric model of
``MixingArmProblem.casadi_model_parametric`` (continuous genes scaled to [0, 1], material
properties as the parameter; the form of ``studies.reference``), built three ways:

- ``sx`` (before): ``nlpsol`` on the SX graph, CasADi deriving the gradient and the
  constraint Jacobian for every solver it builds, and running them on its virtual machine;
- ``vm`` (the route before): ``nlpsol`` on :class:`~mixopt.optimisers.gradient_model.CountedModel`
  over the model functions of :func:`~mixopt.optimisers.gradient_model.model_functions`
  (``route="vm"``), built once per process and run on the virtual machine;
- ``compiled`` (what the solvers use): the same callback over the compiled functions
  (``route="tangents"``, :mod:`mixopt.optimisers.tangent_model`): the first build (on a cold
  cache: the graphs, code generation, the compiler; minutes) and a cached build (the library
  verified and loaded, the aggregation built, the solver constructed; no model graph);

then solves the same material assignments with all three, timed in alternation, and reports
the build and per-solve times, the per-call times of the model functions, and the largest
difference of the optima found.
"""

from __future__ import annotations

import argparse
import itertools
import sys
import time
from typing import Any

import casadi as ca
import numpy as np

from mixopt.commands.common import add_json, counts_error, write_json_option
from mixopt.evaluation.tangents import library_for, tangent_library
from mixopt.model.compiled import compiler_flags
from mixopt.optimisers import gradient_model as gm
from mixopt.problem import MixingArmProblem


def counted_solver(fn, jac, opts: dict, name: str) -> tuple[Any, Any]:
    """``(model, solver)``: IPOPT on the callback over ``fn`` and ``jac``."""
    model = gm.CountedModel(f"{name}_model", fn, jac)
    z, p = ca.MX.sym("z", model.nw), ca.MX.sym("p", model.np)
    F, g = model(z, p)
    return model, ca.nlpsol(name, "ipopt", {"x": z, "p": p, "f": -F, "g": g}, opts)


def per_call(f, z, p, repeats: int = 5) -> float:
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        f(z, p)
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt perf_nlp", description=__doc__.splitlines()[0])
    ap.add_argument("--assignments", type=int, default=16, help="material assignments solved (default 16)")
    ap.add_argument("--smooth", type=float, default=100.0,
                    help="KS (Kreisselmeier-Steinhauser) sharpness of the smoothed max / min (default 100)")
    add_json(ap)
    args = ap.parse_args(argv)
    if counts_error("perf_nlp", args, "assignments"):
        return 2
    problem = MixingArmProblem()
    opts: dict[str, Any] = {"print_time": False, "error_on_fail": False, "ipopt.print_level": 0, "ipopt.sb": "yes",
            "ipopt.max_iter": 500, "ipopt.tol": 1e-8, "ipopt.hessian_approximation": "limited-memory"}

    t0 = time.perf_counter()
    z, p, F, g = gm.scaled_graph(problem, args.smooth)
    nlp = {"x": z, "p": p, "f": -F, "g": g}
    t_graph = time.perf_counter() - t0
    t0 = time.perf_counter()
    sx = ca.nlpsol("perf_sx", "ipopt", nlp, opts)
    t_sx_build = time.perf_counter() - t0

    t0 = time.perf_counter()
    fn, jac = gm.model_functions(MixingArmProblem(), args.smooth, route="vm")  # another problem: its own graph
    t_vm_functions = time.perf_counter() - t0
    t0 = time.perf_counter()
    vm_model, vm = counted_solver(fn, jac, opts, "perf_vm")
    t_vm_solver = time.perf_counter() - t0

    t0 = time.perf_counter()
    library_for(problem.evaluator)  # cold cache: graphs, codegen, compiler; warm: just the load
    t_first = time.perf_counter() - t0
    tangent_library.cache_clear()  # the cached build below loads the library again, as a new process would
    t0 = time.perf_counter()
    cfn, cjac = gm.model_functions(MixingArmProblem(), args.smooth, route="tangents")
    c_model, comp = counted_solver(cfn, cjac, opts, "perf_compiled")
    t_cached = time.perf_counter() - t0

    S = problem.space.n_seg
    mats = list(itertools.product(range(len(problem.space.catalogue)), repeat=S))[:args.assignments]
    z0 = np.full(nlp["x"].shape[0], 0.5)
    t_solve = {"sx": 0.0, "vm": 0.0, "compiled": 0.0}
    diffs, fails = [], 0
    for m in mats:  # alternating, so a slow spell of the machine hits all three
        pval = problem.material_parameters(m)
        res = {}
        for k, s in (("sx", sx), ("vm", vm), ("compiled", comp)):
            t0 = time.perf_counter()
            r = s(x0=z0, p=pval, lbx=0.0, ubx=1.0, lbg=-np.inf, ubg=-1e-6)
            t_solve[k] += time.perf_counter() - t0
            res[k] = -float(r["f"])
            fails += not s.stats()["success"]
        diffs.append(max(abs(res["sx"] - res[k]) / max(abs(res["sx"]), 1e-12) for k in ("vm", "compiled")))
    n = len(mats)
    pval = problem.material_parameters(mats[0])
    calls = {"fg_vm_s": per_call(fn, z0, pval), "fg_compiled_s": per_call(cfn, z0, pval),
             "jac_vm_s": per_call(jac, z0, pval), "jac_compiled_s": per_call(cjac, z0, pval)}
    out: dict[str, Any] = {"flags": list(compiler_flags()), "hessian": "limited-memory", "assignments": n,
           "graph_build_s": t_graph, "sx_solver_build_s": t_sx_build, "vm_functions_build_s": t_vm_functions,
           "vm_solver_build_s": t_vm_solver, "compiled_first_build_s": t_first, "compiled_cached_build_s": t_cached,
           **{f"{k}_s_per_solve": v / n for k, v in t_solve.items()}, **calls,
           "max_relative_optimum_difference": max(diffs), "unsuccessful_solves": fails}
    print(f"IPOPT (limited-memory Hessian) on the parametric mixing-arm model, {n} material assignments; "
          f"compiled library: {' '.join(out['flags'])}")
    print(f"  sx (before):  build {t_graph:.2f} s (graph) + {t_sx_build:.2f} s (solver: CasADi derives) "
          f"= {t_graph + t_sx_build:.2f} s, again for every solver")
    print(f"  vm (before):  model functions {t_vm_functions:.2f} s once per process, then {1e3 * t_vm_solver:.1f} ms "
          f"per solver")
    print(f"  compiled:     first build {t_first:.2f} s ({'cold' if t_first > 5 * t_cached else 'warm'} cache), "
          f"cached build {t_cached:.3f} s")
    print("  per solve:    " + ", ".join(f"{k} {1e3 * out[f'{k}_s_per_solve']:.0f} ms" for k in t_solve)
          + f" (sx / vm {out['sx_s_per_solve'] / out['vm_s_per_solve']:.2f}x, "
            f"sx / compiled {out['sx_s_per_solve'] / out['compiled_s_per_solve']:.2f}x)")
    print(f"  per call:     (F, g) vm {1e3 * calls['fg_vm_s']:.2f} ms, compiled {1e3 * calls['fg_compiled_s']:.2f} ms; "
          f"Jacobian vm {1e3 * calls['jac_vm_s']:.2f} ms, compiled {1e3 * calls['jac_compiled_s']:.2f} ms")
    print(f"  largest relative difference of the optima from sx: {max(diffs):.1e}; unsuccessful solves: {fails}")
    write_json_option(args.json, out)
    print(f"cached compiled solver build: {t_cached:.3f} s (target < 1 s)")
    del comp, vm  # before the callbacks they call
    return 0


if __name__ == "__main__":
    sys.exit(main())
