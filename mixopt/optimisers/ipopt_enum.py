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
  :func:`model_functions`, both cached in this process, so a compiled version can replace
  them in one place.
* **Counting and budget.** IPOPT calls the model through :class:`CountedModel`, a CasADi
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

A failing solve (iteration limit, infeasible problem, an exception) gives its status and
message; the run's record takes the status of the solve of its best design, and is not a
success when that design is infeasible in the exact model.
"""

from __future__ import annotations

import itertools
import time

import casadi as ca
import numpy as np

from .base import (
    STATUS_ERROR,
    STATUS_FAILED,
    STATUS_MAX_ITER,
    STATUS_STOPPED,
    STATUS_SUCCESS,
    History,
    ProblemCache,
    Stopwatch,
    best_record,
    bounds,
    check_positive_int,
    generators,
    jsonable_options,
    register,
    resolve_options,
    seed_of,
)
from .sqp import IterationCallback, solver_status

DEFAULTS = dict(starts=1, start="baseline", smooth=100.0, continuation=(1e3, 1e4), refine=4, max_iter=200, tol=1e-8,
                constraint_margin=1e-6, cost_ratio=None, prune=False, order="model")
ORDERS = ("model", "lexicographic")
CACHE_SIZE = 8
_CACHE = ProblemCache(CACHE_SIZE)


def solver_cache(problem, key, build):
    """The gradient methods' functions and solvers for ``problem`` (:class:`ProblemCache`)."""
    return _CACHE.get(problem, key, build)


# -- budget ----------------------------------------------------------------------------------------
class Ledger:
    """Evaluations and gradient evaluations spent against a budget.

    ``cost_ratio=r``: the budget caps ``nfev + r * njev`` (evaluation-equivalents);
    ``cost_ratio=None``: it caps ``nfev`` and ``njev`` separately. ``deadline``: a
    ``time.perf_counter()`` value after which nothing more is afforded (a wall-time budget,
    see :func:`mixopt.optimisers.run`) except the exact re-evaluation held in reserve.
    """

    def __init__(self, budget: int, cost_ratio: float | None = None, deadline: float | None = None):
        self.budget, self.ratio = int(budget), None if cost_ratio is None else float(cost_ratio)
        self.deadline = deadline
        self.nfev = self.njev = 0

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    @property
    def equivalents(self) -> float | None:
        return None if self.ratio is None else self.nfev + self.ratio * self.njev

    def affords(self, n_f: int = 0, n_j: int = 0, reserve: int = 0) -> bool:
        if (n_f > 0 or n_j > 0) and self.out_of_time():
            return False
        if self.ratio is None:
            return self.nfev + n_f + reserve <= self.budget and self.njev + n_j <= self.budget
        return self.nfev + n_f + reserve + self.ratio * (self.njev + n_j) <= self.budget + 1e-9

    def take(self, n_f: int = 0, n_j: int = 0, reserve: int = 0) -> bool:
        if not self.affords(n_f, n_j, reserve):
            return False
        self.nfev += n_f
        self.njev += n_j
        return True


# -- counted model functions (the callbacks IPOPT and Bonmin call) ----------------------------------
class _CountedJacobian(ca.Callback):
    """The Jacobian of :class:`CountedModel`'s outputs w.r.t. ``w`` (zero w.r.t. the parameter)."""

    def __init__(self, name: str, parent: CountedModel, opts: dict):
        ca.Callback.__init__(self)
        self.parent, self._key, self._val = parent, None, None
        self.construct(name, opts)

    def get_n_in(self):
        return 4

    def get_n_out(self):
        return 4

    def get_sparsity_in(self, i):
        m = self.parent
        return [ca.Sparsity.dense(m.nw), ca.Sparsity.dense(m.np), ca.Sparsity.dense(1), ca.Sparsity.dense(m.ng)][i]

    def get_sparsity_out(self, i):
        m = self.parent
        return [ca.Sparsity.dense(1, m.nw), ca.Sparsity(1, m.np), ca.Sparsity.dense(m.ng, m.nw),
                ca.Sparsity(m.ng, m.np)][i]

    def eval(self, arg):
        m = self.parent
        key = (np.asarray(arg[0]).tobytes(), np.asarray(arg[1]).tobytes())
        if key != self._key:
            if m.ledger is not None and not m.ledger.take(n_j=1, reserve=m.reserve):
                m.refused = True
                return [ca.DM.nan(1, m.nw), ca.DM(1, m.np), ca.DM.nan(m.ng, m.nw), ca.DM(m.ng, m.np)]
            self._key, self._val = key, m.jac(arg[0], arg[1])
        dF, dg = self._val
        return [dF, ca.DM(1, m.np), dg, ca.DM(m.ng, m.np)]


class CountedModel(ca.Callback):
    """``(w, p) -> (F, g)`` through ``fn`` with derivatives through ``jac``, counted on ``ledger``.

    Repeated calls at one point (IPOPT asks for ``f`` and ``g`` separately) cost one
    evaluation. When ``ledger`` cannot pay the next one (keeping ``reserve`` evaluations), the
    callback returns NaN without evaluating and sets ``refused``.
    """

    def __init__(self, name: str, fn: ca.Function, jac: ca.Function):
        ca.Callback.__init__(self)
        self.fn, self.jac = fn, jac
        self.nw, self.np, self.ng = fn.size1_in(0), fn.size1_in(1), fn.size1_out(1)
        self.ledger: Ledger | None = None
        self.reserve, self.refused = 0, False
        self._key, self._val, self._jac = None, None, None
        self.construct(name, {})

    def start(self, ledger: Ledger | None, reserve: int) -> None:
        """Count on ``ledger`` from now on, with a clean cache (a new solve pays for its points);
        ``ledger=None`` stops counting and keeps ``refused`` for the caller to read."""
        self.ledger, self.reserve = ledger, int(reserve)
        if ledger is not None:
            self.refused = False
        self._key = None
        if self._jac is not None:
            self._jac._key = None

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense([self.nw, self.np][i])

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense([1, self.ng][i])

    def eval(self, arg):
        key = (np.asarray(arg[0]).tobytes(), np.asarray(arg[1]).tobytes())
        if key != self._key:
            if self.ledger is not None and not self.ledger.take(n_f=1, reserve=self.reserve):
                self.refused = True
                return [ca.DM.nan(1, 1), ca.DM.nan(self.ng, 1)]
            self._key, self._val = key, self.fn(arg[0], arg[1])
        return list(self._val)

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _CountedJacobian(name, self, opts)  # kept: CasADi holds only a reference
        return self._jac


# -- building (cached; the one place to swap in compiled functions) --------------------------------
def continuous_bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    xl, xu, integ = bounds(problem)
    return xl[~integ], xu[~integ]


def model_functions(problem, smooth) -> tuple[ca.Function, ca.Function]:
    """``fn(z, p) -> (F, g)`` and ``jac(z, p) -> (dF/dz, dg/dz)`` over the scaled continuous genes.

    ``z = (x - xl) / (xu - xl)``; ``F`` is the raw fitness (maximised), ``g <= 0`` feasible.
    Cached per (problem, smooth) in this process.
    """

    def build():
        if not hasattr(problem, "casadi_model_parametric"):
            raise TypeError(f"{type(problem).__name__} has no casadi_model_parametric(smooth=...) (needed by the "
                            "gradient methods over the material assignments)")
        lo, hi = continuous_bounds(problem)
        x, p, F, g = problem.casadi_model_parametric(smooth=smooth)
        z = ca.SX.sym("z", x.shape[0])
        Fz, gz = ca.Function("model", [x, p], [F, g])(lo + z * (hi - lo), p)
        fn = ca.Function("mixopt_nlp_fg", [z, p], [Fz, gz])
        jac = ca.Function("mixopt_nlp_jac", [z, p], [ca.jacobian(Fz, z), ca.jacobian(gz, z)])
        return fn, jac

    return solver_cache(problem, ("functions", smooth), build)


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
    xl, xu, integ = bounds(problem)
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
           "nfev": ledger.nfev, "njev": ledger.njev, "status": STATUS_ERROR, "return_status": "",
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
        out["status"] = STATUS_STOPPED if stopped[0] else STATUS_MAX_ITER if out["budget_stop"] and not st.get(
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
    xl, xu, integ = bounds(problem)
    return [tuple(float(v) for v in c) for c in
            itertools.product(*[range(int(a), int(b) + 1) for a, b in zip(xl[integ], xu[integ])])]


def check_common(method: str, problem, opts: dict) -> dict:
    """Checks of the options shared by the gradient methods over the material assignments."""
    if not hasattr(problem, "casadi_model_parametric") or not hasattr(problem, "material_parameters"):
        raise TypeError(f"{method}: the problem {type(problem).__name__} needs casadi_model_parametric(smooth=...) "
                        "and material_parameters(materials)")
    opts["max_iter"] = check_positive_int(method, "max_iter", opts["max_iter"])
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


@register("ipopt-enum")
def run_ipopt_enum(problem, *, budget: int, rng=None, callback=None, **options):
    """Run IPOPT over every material assignment (see the module docstring); options: ``DEFAULTS``."""
    clock = Stopwatch()
    opts = check_common("ipopt-enum", problem, resolve_options("ipopt-enum", DEFAULTS, options))
    opts["starts"] = check_positive_int("ipopt-enum", "starts", opts["starts"])
    opts["refine"] = check_positive_int("ipopt-enum", "refine", opts["refine"], 0)
    if opts["order"] not in ORDERS:
        raise ValueError(f"ipopt-enum: option 'order' must be one of {ORDERS}, got {opts['order']!r}")
    gen, _ = generators(rng)
    ledger = Ledger(budget, opts["cost_ratio"], getattr(problem, "deadline", None))
    hist = History()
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
                        "feasible": bool(ev.feasible[0]), "fitness_model": None, "status": STATUS_MAX_ITER, "nit": 0,
                        "return_status": "wall budget spent before the first solve", "nfev": 1, "njev": 0, "stage": 0})
    if not results:
        raise ValueError(f"ipopt-enum: budget {budget} cannot pay one solve (an evaluation, a gradient and the exact "
                         f"re-evaluation at cost_ratio {opts['cost_ratio']})")
    feas = [r for r in results if r["feasible"]]
    b = max(feas or results, key=lambda r: r["fitness"])
    status = b["status"]
    if not b["feasible"] and status == STATUS_SUCCESS:
        status = STATUS_FAILED
    if stop_flag[0]:
        status = STATUS_STOPPED
    n_assign = len({tuple(r["materials"]) for r in results})
    tally = {k: sum(r["status"] == s for r in results) for s, k in
             ((STATUS_SUCCESS, "converged"), (STATUS_MAX_ITER, "iteration or budget limit"),
              (STATUS_FAILED, "failed"), (STATUS_ERROR, "error"), (STATUS_STOPPED, "stopped"))}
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
    used = {**jsonable_options(opts), "budget": budget}
    return best_record(problem, "ipopt-enum", seed_of(rng), b["x"], hist, nfev=ledger.nfev, njev=ledger.njev,
                       nit=sum(r["nit"] for r in results), wall=clock.elapsed, status=status, message=message,
                       options=used, extra=extra)
