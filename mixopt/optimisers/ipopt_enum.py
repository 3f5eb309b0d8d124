"""Gradient search over the whole hybrid problem: IPOPT for every material assignment.

One run of ``ipopt-enum``::

    order the assignments: best bound first when pruning, else (order="model") by the exact
        model's fitness at the first start, best first (one counted evaluation each)
    for every material assignment a in that order:
        if prune and bound(a) <= incumbent: skip a                  # sound: see below
        for every start z0 (the same starts for every assignment):
            z <- IPOPT(max F(z; p(a)) s.t. g(z; p(a)) <= -margin, 0 <= z <= 1) at KS rho_0
            evaluate the design exactly (problem.evaluate, counted)
    for the `refine` best assignments: warm-start IPOPT at rho_1, rho_2, ... (continuation),
        evaluating each stage exactly; keep the best exactly-feasible stage

* **One parametric solver.** The NLP is built once per smoothing level on
  ``problem.casadi_model_parametric`` with the material properties as IPOPT's parameter
  ``p = problem.material_parameters(a)``; every assignment re-uses it. All solver
  construction goes through :func:`parametric_solver`, and the model functions it calls
  (``(F, g)`` and their Jacobian over the scaled genes ``z = (x - xl) / (xu - xl)``) through
  :func:`~mixopt.optimisers.gradient_model.model_functions`, built once per process and
  shared by every gradient method.
* **Counting and budget.** IPOPT calls the model through :class:`~mixopt.optimisers.gradient_model.CountedModel`, a CasADi
  callback that counts each distinct point it evaluates (``nfev``: ``F`` and ``g`` together)
  and each distinct Jacobian (``njev``: the gradient of ``F`` with the Jacobian of ``g``),
  and *refuses* (returns NaN, evaluating nothing) once the next evaluation would not fit the
  budget; the iteration callback then stops IPOPT, which returns its last accepted iterate.
  The exact re-evaluations count in ``nfev`` too (one slot is held back for each solve).
  With ``cost_ratio`` ``r`` (evaluation-equivalents per gradient evaluation, measured by
  ``benchmarks/cost_ratio.py``) the budget caps ``nfev + r * njev``; with ``cost_ratio=None``
  it caps ``nfev`` and ``njev`` each on its own. So the budget is never exceeded.
* **Pruning** (``prune=True``) needs ``problem.fitness_upper_bound(materials)``, a bound the
  problem certifies on the fitness of every feasible design with those materials. An
  assignment whose bound does not exceed the incumbent (a fitness already reached, exactly
  evaluated and feasible) cannot contain a better design, so skipping it loses nothing: the
  pruning is as sound as the bound. No bound is computed here: a local solve of a relaxation
  of a non-convex NLP (the mixing arm's) may stop below the relaxation's maximum, so it is
  not a bound, and pruning on it could skip the optimum.
* **Order** (``order="model"``, the default): most promising first, by the exact model's
  unpenalised ``fitness_raw`` at the first start (one counted evaluation per assignment): an
  ordering, not a pruning (best-first node selection; every assignment is still solved while
  the budget lasts). Unpenalised, as each solve repairs feasibility: the mixing arm's all-CFRP
  optimum ranks first so and last penalised. ``order="lexicographic"`` keeps enumeration order.
* **Smoothing continuation** as :mod:`mixopt.studies.reference`: KS ``smooth`` for every
  assignment, then ``continuation`` levels for the ``refine`` best.
* **How this differs from the reference.** The run solves the KS-smoothed model only. The
  reference study adds an exact stage (true maxima, ``g <= 0`` without IPOPT's bound
  relaxation) and certifies its optimum there; a smoothed optimum lies inside the exact
  feasible set and off the exact optimum, so a run that finds the reference's basin still
  ends a few 1e-4 (relative) below F_ref. The exact model's graph is built on CasADi's
  virtual machine (seconds per process), too dear for a run's budget.

A failing solve (iteration limit, infeasible problem, an exception) gives its status and
message; the run's record takes the status of the solve of its best design, and is not a
success when that design is infeasible in the exact model.
"""

from __future__ import annotations

import itertools

import casadi as ca
import numpy as np

from . import base
from .gradient_model import CountedModel, Ledger, continuous_bounds, model_functions
from .sqp import IterationCallback, solver_status

DEFAULTS = dict(starts=1, start="baseline", smooth=100.0, continuation=(1e3, 1e4), refine=4, max_iter=200, tol=1e-8,
                constraint_margin=1e-6, cost_ratio=None, prune=False, order="model")
ORDERS = ("model", "lexicographic")
CACHE_SIZE = 8
_CACHE = base.ProblemCache(CACHE_SIZE)


def solver_cache(problem, key, build):
    """The gradient methods' functions and solvers for ``problem`` (:class:`ProblemCache`)."""
    return _CACHE.get(problem, key, build)


def ipopt_options(max_iter: int, tol: float, extra: dict | None = None) -> dict:
    o = {"print_time": False, "error_on_fail": False, "calc_lam_p": False, "ipopt.max_iter": int(max_iter),
         "ipopt.tol": float(tol), "ipopt.print_level": 0, "ipopt.sb": "yes",
         "ipopt.hessian_approximation": "limited-memory"}
    o.update(extra or {})
    return o


def parametric_solver(problem, smooth, *, max_iter: int, tol: float):
    """``(iteration_callback, model, solver)``: IPOPT over ``z`` with the properties as ``p`` (cached)."""

    def build():
        fn, jac = model_functions(problem, smooth)
        model = CountedModel("mixopt_counted_model", fn, jac)
        z, p = ca.MX.sym("z", model.nw), ca.MX.sym("p", model.np)
        F, g = model(z, p)
        it = IterationCallback(model.nw, model.ng)
        opts = ipopt_options(max_iter, tol, {"iteration_callback": it})
        solver = ca.nlpsol("mixopt_ipopt_enum", "ipopt", {"x": z, "p": p, "f": -F, "g": g}, opts)
        # the callbacks first: a tuple releases its items last to first, and the solver must go
        # before the callbacks it calls
        return it, model, solver

    return solver_cache(problem, ("solver", smooth, int(max_iter), float(tol)), build)


# -- one solve ---------------------------------------------------------------------------------------
def assemble(problem, x_cont, materials) -> np.ndarray:
    """A full gene vector from continuous genes and integer (material) genes, clipped to the bounds."""
    xl, xu, integ = base.bounds(problem)
    x = np.empty(len(integ))
    x[~integ] = x_cont
    x[integ] = materials
    return np.clip(x, xl, xu)


def solve(problem, materials, z0, *, smooth, max_iter: int, tol: float, margin: float, ledger: Ledger,
          stop=lambda: False) -> dict | None:
    """One IPOPT solve for ``materials`` from ``z0`` and its exact re-evaluation (counted).

    Needs the ledger to afford one evaluation, one gradient and the re-evaluation; returns
    None if it cannot.
    """
    if not ledger.affords(2, 1):
        return None
    lo, hi = continuous_bounds(problem)
    out = {"materials": [float(m) for m in materials], "smooth": smooth, "z": np.asarray(z0, float), "nit": 0,
           "nfev": ledger.nfev, "njev": ledger.njev, "status": base.STATUS_ERROR, "return_status": "",
           "fitness_model": None, "budget_stop": False}
    stopped = [False]
    try:
        it, model, solver = parametric_solver(problem, smooth, max_iter=max_iter, tol=tol)
        model.start(ledger, reserve=1)

        def sink(_z):
            stopped[0] = stopped[0] or stop()
            return stopped[0] or model.refused or not ledger.affords(1, 1, 1)

        it.sink = sink
        try:
            res = solver(x0=out["z"], p=problem.material_parameters(materials), lbx=0.0, ubx=1.0, lbg=-np.inf,
                         ubg=-float(margin))
        finally:
            it.sink = None
            model.start(None, 0)
        st = solver.stats()
        z = np.array(res["x"], float).ravel()
        if np.all(np.isfinite(z)):
            out["z"] = np.clip(z, 0.0, 1.0)
        out["fitness_model"] = -float(res["f"]) if np.isfinite(float(res["f"])) else None
        out["nit"] = int(st.get("iter_count", 0))
        out["return_status"] = str(st.get("return_status", ""))
        out["budget_stop"] = model.refused or not ledger.affords(1, 1, 1)
        out["status"] = base.STATUS_STOPPED if stopped[0] else base.STATUS_MAX_ITER if out["budget_stop"] and not st.get(
            "success") else solver_status(st, False)
        if out["budget_stop"] and not st.get("success"):
            out["return_status"] += " (budget exhausted)"
    except Exception as e:  # noqa: BLE001 - a failing solver yields a status, never an exception
        out["return_status"] = f"{type(e).__name__}: {e}"
    out["stopped"] = stopped[0]
    ledger.nfev += 1  # the exact re-evaluation, held back above (paid even past a wall deadline)
    out["x"] = assemble(problem, lo + out["z"] * (hi - lo), materials)
    ev = problem.evaluate(out["x"][None, :])
    out["fitness"], out["feasible"] = float(ev.fitness[0]), bool(ev.feasible[0])
    out["nfev"], out["njev"] = ledger.nfev - out["nfev"], ledger.njev - out["njev"]
    return out


# -- the run -----------------------------------------------------------------------------------------
def assignments(problem) -> list[tuple]:
    """Every material assignment (the integer genes' values), in lexicographic order."""
    xl, xu, integ = base.bounds(problem)
    return [tuple(float(v) for v in c) for c in
            itertools.product(*[range(int(a), int(b) + 1) for a, b in zip(xl[integ], xu[integ])])]


def check_common(method: str, problem, opts: dict) -> dict:
    """Checks of the options shared by the gradient methods over the material assignments."""
    if not hasattr(problem, "casadi_model_parametric") or not hasattr(problem, "material_parameters"):
        raise TypeError(f"{method}: the problem {type(problem).__name__} needs casadi_model_parametric(smooth=...) "
                        "and material_parameters(materials)")
    opts["max_iter"] = base.check_positive_int(method, "max_iter", opts["max_iter"])
    for k in ("tol", "constraint_margin"):
        if not float(opts[k]) >= 0:
            raise ValueError(f"{method}: option {k!r} must be >= 0, got {opts[k]!r}")
    r = opts.get("cost_ratio")
    if r is not None and not (np.isfinite(float(r)) and float(r) > 0):
        raise ValueError(f"{method}: option 'cost_ratio' must be a positive number (evaluation-equivalents per "
                         f"gradient evaluation) or None, got {r!r}")
    if "continuation" in opts:
        levels = [float(v) for v in np.atleast_1d(opts["continuation"])]
        if any(not v > 0 for v in levels):
            raise ValueError(f"{method}: option 'continuation' must hold positive KS parameters, got "
                             f"{opts['continuation']!r}")
        opts["continuation"] = tuple(levels)
    return opts


def starts(problem, n: int, start, gen: np.random.Generator) -> list[np.ndarray]:
    """``n`` scaled start points: the baseline's continuous genes (``start="baseline"``) then random ones."""
    lo, hi = continuous_bounds(problem)
    out = []
    if start == "baseline":
        integ = np.asarray(problem.integrality, bool)
        out.append(np.clip((np.asarray(problem.baseline_x, float)[~integ] - lo) / np.where(hi > lo, hi - lo, 1), 0, 1))
    elif start != "random":
        raise ValueError(f"ipopt-enum: option 'start' must be 'baseline' or 'random', got {start!r}")
    while len(out) < n:
        out.append(gen.random(len(lo)))
    return out


def screen(problem, todo: list[tuple], z0: np.ndarray) -> dict:
    """``{assignment: fitness_raw}`` of the exact model at the scaled start ``z0`` (one batch)."""
    lo, hi = continuous_bounds(problem)
    X = np.array([assemble(problem, lo + z0 * (hi - lo), a) for a in todo])
    raw = np.asarray(problem.evaluate(X).fitness_raw, float)
    return {a: float(v) if np.isfinite(v) else -np.inf for a, v in zip(todo, raw)}


def entry(r: dict, keys=("materials", "smooth", "fitness", "feasible", "fitness_model", "status", "return_status",
                         "nit", "nfev", "njev")) -> dict:
    return {k: r[k] for k in keys}


@base.register("ipopt-enum")
def run_ipopt_enum(problem, *, budget: int, rng=None, callback=None, **options):
    """Run IPOPT over every material assignment (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = check_common("ipopt-enum", problem, base.resolve_options("ipopt-enum", DEFAULTS, options))
    opts["starts"] = base.check_positive_int("ipopt-enum", "starts", opts["starts"])
    opts["refine"] = base.check_positive_int("ipopt-enum", "refine", opts["refine"], 0)
    if opts["order"] not in ORDERS:
        raise ValueError(f"ipopt-enum: option 'order' must be one of {ORDERS}, got {opts['order']!r}")
    gen, _ = base.generators(rng)
    ledger = Ledger(budget, opts["cost_ratio"], getattr(problem, "deadline", None))
    hist = base.History()
    stop_flag = [False]
    todo = assignments(problem)
    bound = {}
    if opts["prune"]:
        if not hasattr(problem, "fitness_upper_bound"):
            raise TypeError(f"ipopt-enum: option 'prune' needs problem.fitness_upper_bound(materials), a certified "
                            f"bound, and {type(problem).__name__} has none")
        bound = {a: float(problem.fitness_upper_bound(a)) for a in todo}
        todo.sort(key=lambda a: -bound[a])  # best bound first: the incumbent rises early
    z0s = starts(problem, opts["starts"], opts["start"], gen)
    screened = {}
    if not opts["prune"] and opts["order"] == "model" and ledger.take(n_f=len(todo)):
        screened = screen(problem, todo, z0s[0])
        todo.sort(key=lambda a: -screened[a])  # stable: ties keep the enumeration order
    common = dict(max_iter=opts["max_iter"], tol=opts["tol"], margin=opts["constraint_margin"], ledger=ledger,
                  stop=lambda: stop_flag[0])
    results, pruned, incumbent = [], [], -np.inf

    def record(r):
        nonlocal incumbent
        results.append(r)
        if r["feasible"]:
            incumbent = max(incumbent, r["fitness"])
        best = max(x["fitness"] for x in results)
        hist.record(len(hist.gen), ledger.nfev, best, r["fitness"], njev=ledger.njev, wall_s=clock.elapsed,
                    equivalents=np.nan if ledger.equivalents is None else ledger.equivalents)
        if callback is not None and callback(hist):
            stop_flag[0] = True

    exhausted = False
    r: dict | None = {}
    for a in todo:
        if opts["prune"] and bound[a] <= incumbent:
            pruned.append(list(a))
            continue
        for z0 in z0s:
            r = None if stop_flag[0] else solve(problem, a, z0, smooth=opts["smooth"], **common)
            if r is None:
                exhausted = not stop_flag[0]
                break
            r["stage"] = 0
            record(r)
        if r is None:
            break
    # continuation for the `refine` best assignments, from their best start
    best_of: dict = {}
    for r in results:
        k = tuple(r["materials"])
        if k not in best_of or r["fitness"] > best_of[k]["fitness"]:
            best_of[k] = r
    chosen = sorted(best_of.values(), key=lambda r: -r["fitness"])[:opts["refine"]]
    for r0 in chosen:
        r = r0
        for level in opts["continuation"]:
            nxt = None if stop_flag[0] else solve(problem, r0["materials"], r["z"], smooth=level, **common)
            if nxt is None:
                exhausted = exhausted or not stop_flag[0]
                break
            nxt["stage"] = 1 + opts["continuation"].index(level)
            record(nxt)
            r = nxt
    if not results and ledger.out_of_time():  # a wall budget spent before the first solve: the start, as is
        lo, hi = continuous_bounds(problem)
        x0, ledger.nfev = assemble(problem, lo + z0s[0] * (hi - lo), todo[0]), ledger.nfev + 1
        ev = problem.evaluate(x0[None, :])
        results.append({"materials": list(todo[0]), "smooth": opts["smooth"], "x": x0, "fitness": float(ev.fitness[0]),
                        "feasible": bool(ev.feasible[0]), "fitness_model": None, "status": base.STATUS_MAX_ITER, "nit": 0,
                        "return_status": "wall budget spent before the first solve", "nfev": 1, "njev": 0, "stage": 0})
    if not results:
        raise ValueError(f"ipopt-enum: budget {budget} cannot pay one solve (an evaluation, a gradient and the exact "
                         f"re-evaluation at cost_ratio {opts['cost_ratio']})")
    feas = [r for r in results if r["feasible"]]
    b = max(feas or results, key=lambda r: r["fitness"])
    status = b["status"]
    if not b["feasible"] and status == base.STATUS_SUCCESS:
        status = base.STATUS_FAILED
    if stop_flag[0]:
        status = base.STATUS_STOPPED
    n_assign = len({tuple(r["materials"]) for r in results})
    tally = {k: sum(r["status"] == s for r in results) for s, k in
             ((base.STATUS_SUCCESS, "converged"), (base.STATUS_MAX_ITER, "iteration or budget limit"),
              (base.STATUS_FAILED, "failed"), (base.STATUS_ERROR, "error"), (base.STATUS_STOPPED, "stopped"))}
    message = (f"ipopt: best design from {'-'.join(f'{m:g}' for m in b['materials'])} at KS rho {b['smooth']:g} "
               f"({b['return_status'] or 'no solve'}); exact model: {'feasible' if b['feasible'] else 'INFEASIBLE'}, "
               f"fitness {b['fitness']:.6g}; {len(results)} solves over {n_assign} assignments ("
               + ", ".join(f"{v} {k}" for k, v in tally.items() if v) + f"), {len(pruned)} pruned"
               + ("; budget exhausted" if exhausted else ""))
    extra = {"reevaluated": "exact model (problem.evaluate), counted in nfev", "materials": b["materials"],
             "fitness_model": b["fitness_model"], "cost_ratio": ledger.ratio,
             "evaluation_equivalents": ledger.equivalents, "budget_exhausted": exhausted, "pruned": pruned,
             "order": [list(a) for a in todo], "screened": {"-".join(f"{m:g}" for m in a): v for a, v in screened.items()},
             "solves": [entry(r) | {"stage": r["stage"]} for r in results]}
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "ipopt-enum", base.seed_of(rng), b["x"], hist, nfev=ledger.nfev, njev=ledger.njev,
                            nit=sum(r["nit"] for r in results), wall=clock.elapsed, status=status, message=message,
                            options=used, extra=extra)
