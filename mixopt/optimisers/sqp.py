"""The gradient baseline: CasADi ``nlpsol`` (``sqpmethod`` or ``ipopt``) on the problem's CasADi graph.

One run solves, from one start point and with the material (integer) genes fixed,

    maximise F(x)  subject to  g(x) <= -constraint_margin,  xl <= x <= xu        (continuous genes)

on ``problem.casadi_model(materials, smooth=...)``: the evaluation model with the peaks over
the mixing cycle replaced by a Kreisselmeier-Steinhauser aggregate of parameter ``smooth``, so
that it is differentiable. The final design is **re-evaluated with the exact model**
(``problem.evaluate``), and that is what the run record reports (``extra["fitness_model"]``
keeps the solver's smoothed value).

Options, each with the reason for its default:

* ``solver``: ``"sqpmethod"`` (CasADi's SQP, line search on an l1 merit function) or
  ``"ipopt"``. sqpmethod's QP solver is qpOASES: with a quasi-Newton Hessian, CasADi's
  ``qrqp`` can fail on an indefinite QP and sqpmethod then reports convergence at a
  non-stationary point (``qpsol="qrqp"`` stays available).
* ``hessian``: ``"limited-memory"`` BFGS (the quasi-Newton SQP the paper compares with) or
  ``"exact"`` (same optimum, a far larger graph). First derivatives are always exact.
* Line search: sqpmethod's ``max_iter_ls`` is 20, not CasADi's 3, after which a step whose
  merit function still rises is taken anyway.
* Scaling: the solver sees ``z = (x - xl) / (xu - xl)`` in ``[0, 1]``, which conditions the
  quasi-Newton updates (the genes span millimetres to metres otherwise).
* ``constraint_margin`` (1e-6): the exact model counts any positive constraint value as a
  violation, so the solver's boundary optimum must lie strictly inside.
* ``materials``: ``"baseline"`` (``baseline_x``'s), ``"enumerate"`` (one solve per assignment,
  the best by exact fitness kept) or a sequence.
* ``start``: ``"random"`` (uniform in the bounds, from ``rng``), ``"baseline"`` or an array.
* Budget: a run stops by ``max_iter`` (100), not by the evaluation budget; the record gives
  ``nfev`` and ``njev`` from the solver's ``stats()`` beside ``options["budget"]``.

History: one entry per solver iteration (CasADi's ``iteration_callback``) with the exact
penalised fitness of the iterate (monitoring evaluations, not counted in ``nfev``); the solver
reports its call counts only at the end, so ``history.nfev`` spreads them over the iterations
(``extra["history_nfev_estimated"]``). A solver that fails yields a record with a non-success
status and the solver's message; it never raises.

On a problem with a parametric model (``casadi_model_parametric`` and
``material_parameters``), the solver calls the problem's compiled model functions
(:mod:`~mixopt.optimisers.gradient_model`) through a CasADi callback, so building one costs
milliseconds; the sqpmethod + qpOASES solver is built anew for every solve, because qpOASES
hot-starts from its previous call and a cached solver would make a run's last bits depend on
the run before it. The exact Hessian, and problems with only ``casadi_model(materials)``, use
the SX graph, cached per (problem, materials, smooth); IPOPT and qrqp solvers are cached too
(the last ``CACHE_SIZE``). ``python3 tasks.py run optimisers_table`` and ``python3 tasks.py run
perf_nlp`` measure the runs and the routes.

References: Nocedal & Wright, *Numerical Optimization* (2006), ch. 18; Andersson et al.,
"CasADi: a software framework for nonlinear optimization and optimal control", Math. Prog.
Comp. 11 (2019); Waechter & Biegler, "On the implementation of an interior-point filter
line-search algorithm for large-scale nonlinear programming", Math. Prog. 106 (2006);
Ferreau et al., "qpOASES: a parametric active-set algorithm for quadratic programming",
Math. Prog. Comp. 6 (2014); Kreisselmeier & Steinhauser (1979).
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
from typing import Any

import casadi as ca
import numpy as np

from . import base
from .gradient_model import CountedModel, continuous_bounds, model_functions
from .protocol import BudgetedProblem, GradientProblem

DEFAULTS = dict(solver="sqpmethod", qpsol="qpoases", hessian="limited-memory", max_iter=100, smooth=100.0,
                materials="baseline", start="random", constraint_margin=1e-6, solver_options=None)

SOLVERS = ("sqpmethod", "ipopt")
HESSIANS = ("limited-memory", "exact")
CACHE_SIZE = 6

_CACHE = base.ProblemCache(CACHE_SIZE)


# -- building (cached) --------------------------------------------------------------------------
def c_flush():
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):  # no C library to flush: nothing buffered there
        pass


@contextlib.contextmanager
def _quiet_stdout():
    """Silence C-level stdout (qpOASES prints a licence banner when it is built)."""
    sys.stdout.flush()
    c_flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
        yield
    finally:
        c_flush()  # what C buffered goes to /dev/null, not to the restored stdout
        sys.stdout.flush()
        os.dup2(saved, 1)
        os.close(saved)


class IterationCallback(ca.Callback):
    """CasADi's ``iteration_callback``: hands each iterate to ``sink``; a True return stops."""

    def __init__(self, nx: int, ng: int):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.sink = nx, ng, None
        self.construct("mixopt_iteration", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        if name == "f":
            return ca.Sparsity.scalar()
        if name in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if name in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        stop = self.sink(np.array(arg[0], float).ravel()) if self.sink is not None else False
        return [1 if stop else 0]


def _solver_options(solver: str, qpsol: str, hessian: str, max_iter: int, extra: dict | None) -> dict:
    common = {"print_time": False, "error_on_fail": False}
    if solver == "ipopt":
        o = {**common, "ipopt.max_iter": max_iter, "ipopt.print_level": 0, "ipopt.sb": "yes",
             "ipopt.hessian_approximation": hessian}
    else:
        qp: dict[str, Any] = {"error_on_fail": False}
        quiet: dict[str, dict[str, Any]] = {"qpoases": {"printLevel": "none"},
                                            "qrqp": {"print_iter": False, "print_header": False},
                                            "osqp": {"osqp": {"verbose": False}}}
        qp.update(quiet.get(qpsol, {}))
        o = {**common, "qpsol": qpsol, "qpsol_options": qp, "hessian_approximation": hessian, "max_iter": max_iter,
             "max_iter_ls": 20, "print_header": False, "print_iteration": False, "print_status": False}
    o.update(extra or {})
    return o


def _model(problem, materials: tuple, smooth, qrqp_guard: bool):
    """The scaled NLP ``(z, F(z), g(z), lo, hi)`` for one materials assignment (cached)."""

    def build():
        xl, xu, integ = base.bounds(problem)
        lo, hi = xl[~integ], xu[~integ]
        x, F, g = problem.casadi_model(list(materials), smooth=smooth)
        z = ca.SX.sym("z", x.shape[0])
        Fz, gz = ca.Function("model", [x], [F, g])(lo + z * (hi - lo))
        if gz.shape[0] == 0 and qrqp_guard:
            # CasADi 3.8.2: sqpmethod + qrqp without any constraint corrupts the heap (abort at
            # exit); a constraint that can never bind (z0 <= 2 while z0 <= 1) avoids it
            gz = z[0] - 2.0
        return z, Fz, gz, lo, hi

    return _CACHE.get(problem, ("model", materials, smooth, qrqp_guard), build)


def _parametric(problem, opts: dict) -> bool:
    """Whether the solver runs on the problem's model functions
    (:mod:`~mixopt.optimisers.gradient_model`): the problem has a parametric model and no exact
    Hessian is asked for (those functions have first derivatives only)."""
    return (opts["hessian"] == "limited-memory" and hasattr(problem, "casadi_model_parametric")
            and hasattr(problem, "material_parameters"))


def _nlp(problem, materials: tuple, smooth, qrqp_guard: bool, parametric: bool):
    """``(nlp, lo, hi, model)``: the NLP dict over ``z``, the genes' bounds, and the callback the
    solver calls (None on the SX graph), which must outlive the solver."""
    if not parametric:
        z, Fz, gz, lo, hi = _model(problem, materials, smooth, qrqp_guard)
        return {"x": z, "f": -Fz, "g": gz}, lo, hi, None
    fn, jac = model_functions(problem, smooth)
    model = CountedModel("mixopt_sqp_model", fn, jac)
    z = ca.MX.sym("z", model.nw)
    F, g = model(z, ca.DM(problem.material_parameters(materials)))
    if model.ng == 0 and qrqp_guard:  # as in _model
        g = z[0] - 2.0
    lo, hi = continuous_bounds(problem)
    return {"x": z, "f": -F, "g": g}, lo, hi, model


def _bundle(problem, materials: tuple, smooth, opts: dict):
    """``(callback, model, solver, lo, hi)`` for one materials assignment.

    qpOASES keeps its working set between calls (hot start), so a cached ``sqpmethod`` +
    qpOASES solver would make a run depend, in the last bits, on the run before it: that
    solver is built anew for every solve. On the problem's model functions
    (:func:`_parametric`) that costs milliseconds, since CasADi derives nothing; on the SX graph
    about 7 s on the mixing arm, even from the cached graph. IPOPT and qrqp keep
    no such state, and their solvers are cached.
    """
    qrqp = opts["solver"] == "sqpmethod" and opts["qpsol"] == "qrqp"
    stateful = opts["solver"] == "sqpmethod" and opts["qpsol"] == "qpoases"
    parametric = _parametric(problem, opts)

    def build():
        nlp, lo, hi, model = _nlp(problem, materials, smooth, qrqp, parametric)
        cb = IterationCallback(nlp["x"].shape[0], nlp["g"].shape[0])
        so = _solver_options(opts["solver"], opts["qpsol"], opts["hessian"], opts["max_iter"], opts["solver_options"])
        so["iteration_callback"] = cb
        with _quiet_stdout():
            solver = ca.nlpsol("mixopt_sqp", opts["solver"], nlp, so)
        # the callbacks first: a tuple releases its items last to first, and the solver must go
        # before the callbacks it calls (a callback freed first leaves the solver a dangling pointer)
        return cb, model, solver, lo, hi

    if stateful:
        return build()
    key = ("solver", materials, smooth, parametric, opts["solver"], opts["qpsol"], opts["hessian"], opts["max_iter"],
           repr(sorted((opts["solver_options"] or {}).items())))
    return _CACHE.get(problem, key, build)


# -- one solve ------------------------------------------------------------------------------------
def solver_status(stats: dict, stopped: bool) -> int:
    if stopped:
        return base.STATUS_STOPPED
    if stats.get("success"):
        return base.STATUS_SUCCESS
    if stats.get("unified_return_status") == "SOLVER_RET_LIMITED" or "Maximum_Iterations" in str(
            stats.get("return_status", "")):
        return base.STATUS_MAX_ITER
    return base.STATUS_FAILED


def _assemble(integ: np.ndarray, x_cont: np.ndarray, materials: tuple) -> np.ndarray:
    x = np.empty(len(integ))
    x[~integ] = x_cont
    x[integ] = materials
    return x


def _solve(problem, materials: tuple, x0_cont: np.ndarray, opts: dict, hist: base.History, callback, offset: int):
    """Solve for one materials assignment; returns a dict describing the outcome."""
    xl, xu, integ = base.bounds(problem)
    out: dict[str, Any] = {"materials": list(materials), "x": _assemble(integ, x0_cont, materials), "nfev": 0,
                           "njev": 0, "nit": 0, "status": base.STATUS_ERROR, "return_status": "", "calls": {},
                           "fitness_model": None, "entries": 0}
    stopped = [False]
    start_len = len(hist.gen)

    def sink(z):
        xc = np.clip(lo + z * (hi - lo), xl[~integ], xu[~integ])
        ev = problem.evaluate(base.repair(problem, _assemble(integ, xc, materials))[None, :])
        f = float(ev.fitness[0])
        best = max(f, hist.best[-1]) if hist.best else f
        hist.record(offset + len(hist.gen) - start_len, 0, best, f)
        if callback is not None and callback(hist):
            stopped[0] = True
        return stopped[0]

    bundle = solver = None
    try:
        bundle = _bundle(problem, materials, opts["smooth"], opts)
        cb, _, solver, lo, hi = bundle
        z0 = np.clip((x0_cont - lo) / np.where(hi > lo, hi - lo, 1.0), 0.0, 1.0)
        cb.sink = sink
        try:  # not silenced: the solvers print nothing at these settings, the user's callback may
            res = solver(x0=z0, lbx=0.0, ubx=1.0, lbg=-np.inf, ubg=-float(opts["constraint_margin"]))
        finally:
            cb.sink = None
        stats = solver.stats()
        z = np.array(res["x"], float).ravel()
        out["x"] = base.repair(problem, _assemble(integ, lo + z * (hi - lo), materials))
        out["fitness_model"] = -float(res["f"])
        out["calls"] = {k: int(v) for k, v in stats.items() if k.startswith("n_call_")}
        out["nfev"] = int(stats.get("n_call_nlp_f", stats.get("n_call_nlp_fg", 0)))
        out["njev"] = int(stats.get("n_call_nlp_grad_f", stats.get("n_call_nlp_jac_fg", 0)))
        out["nit"] = int(stats.get("iter_count", 0))
        out["return_status"] = str(stats.get("return_status", ""))
        out["status"] = solver_status(stats, stopped[0])
    except Exception as e:  # noqa: BLE001 - a failing solver yields a record, never an exception
        out["return_status"] = f"{type(e).__name__}: {e}"
        out["status"] = base.STATUS_ERROR
    # the solver goes first: a tuple releases its items last to first, the callbacks after it
    bundle = solver = None
    out["stopped"] = stopped[0]
    out["entries"] = len(hist.gen) - start_len
    # the solver reports call counts only at the end: spread them over this solve's entries
    nfev_before = hist.nfev[start_len - 1] if start_len else 0
    k = out["entries"]
    for i in range(k):
        hist.nfev[start_len + i] = nfev_before + int(round(out["nfev"] * (i + 1) / k))
    return out


# -- the run --------------------------------------------------------------------------------------
def _check(problem, opts: dict) -> dict:
    if not isinstance(problem, GradientProblem):
        named = problem.problem if isinstance(problem, BudgetedProblem) else problem
        raise TypeError(f"sqp: the problem {type(named).__name__} has no casadi_model(materials, smooth=...)")
    if opts["solver"] not in SOLVERS:
        raise ValueError(f"sqp: option 'solver' must be one of {list(SOLVERS)}, got {opts['solver']!r}")
    if opts["hessian"] not in HESSIANS:
        raise ValueError(f"sqp: option 'hessian' must be one of {list(HESSIANS)}, got {opts['hessian']!r}")
    opts["max_iter"] = base.check_positive_int("sqp", "max_iter", opts["max_iter"])
    if not float(opts["constraint_margin"]) >= 0:
        raise ValueError(f"sqp: option 'constraint_margin' must be >= 0, got {opts['constraint_margin']!r}")
    return opts


def _assignments(problem, materials) -> list[tuple]:
    xl, xu, integ = base.bounds(problem)
    if isinstance(materials, str):
        if materials == "baseline":
            return [tuple(float(v) for v in np.asarray(problem.baseline_x, float)[integ])]
        if materials == "enumerate":
            ranges = [range(int(a), int(b) + 1) for a, b in zip(xl[integ], xu[integ])]
            return [tuple(float(v) for v in combo) for combo in itertools.product(*ranges)]
        raise ValueError(f"sqp: option 'materials' must be 'baseline', 'enumerate' or a sequence, got {materials!r}")
    m = np.asarray(materials, float).ravel()
    if m.shape != (int(integ.sum()),) or np.any(m != np.rint(m)) or np.any(m < xl[integ]) or np.any(m > xu[integ]):
        raise ValueError(f"sqp: option 'materials' must hold {int(integ.sum())} integers within the bounds, "
                         f"got {materials!r}")
    return [tuple(float(v) for v in m)]


def _start(problem, start, gen: np.random.Generator) -> np.ndarray:
    xl, xu, integ = base.bounds(problem)
    if isinstance(start, str):
        if start == "baseline":
            return np.asarray(problem.baseline_x, float)[~integ]
        if start == "random":
            return xl[~integ] + gen.random(int((~integ).sum())) * (xu[~integ] - xl[~integ])
        raise ValueError(f"sqp: option 'start' must be 'random', 'baseline' or an array, got {start!r}")
    s = np.asarray(start, float).ravel()
    if s.shape == (len(xl),):
        s = s[~integ]
    if s.shape != (int((~integ).sum()),) or not np.all(np.isfinite(s)):
        raise ValueError(f"sqp: option 'start' must hold {int((~integ).sum())} continuous genes "
                         f"(or all {len(xl)} genes), got shape {np.shape(start)}")
    return np.clip(s, xl[~integ], xu[~integ])


_STATUS_WORDS = {base.STATUS_SUCCESS: "converged", base.STATUS_MAX_ITER: "iteration limit", base.STATUS_FAILED: "solver failed",
                 base.STATUS_ERROR: "error", base.STATUS_STOPPED: "stopped by the callback"}


@base.register("sqp")
def run_sqp(problem, *, budget: int, rng=None, callback=None, **options):
    """Run the gradient baseline (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = _check(problem, base.resolve_options("sqp", DEFAULTS, options))
    gen, _ = base.generators(rng)
    assignments = _assignments(problem, opts["materials"])
    x0 = _start(problem, opts["start"], gen)
    hist = base.History()
    results = []
    for mats in assignments:
        r = _solve(problem, mats, x0, opts, hist, callback, len(hist.gen))
        results.append(r)
        if r["stopped"]:
            break
    X = np.array([r["x"] for r in results])
    exact = problem.evaluate(X)
    best = int(np.argmax(exact.fitness))
    b = results[best]
    feasible = bool(exact.feasible[best])
    message = (f"{opts['solver']}: {b['return_status'] or 'no solve'} ({_STATUS_WORDS[b['status']]}) after "
               f"{b['nit']} iterations; final design re-evaluated with the exact model: "
               f"{'feasible' if feasible else 'INFEASIBLE'}, fitness {exact.fitness[best]:.6g}")
    if len(results) > 1:
        counts = {w: sum(r["status"] == s for r in results) for s, w in _STATUS_WORDS.items()}
        tally = ", ".join(f"{v} {k}" for k, v in counts.items() if v)
        message += f"; best of {len(results)} material assignments ({tally})"
    extra = {"reevaluated": "exact model (problem.evaluate)", "fitness_model": b["fitness_model"],
             "materials": b["materials"], "return_status": b["return_status"], "solver_calls": b["calls"],
             "start": [float(v) for v in x0], "history_nfev_estimated": True,
             "assignments": [{"materials": r["materials"], "fitness": float(f), "feasible": bool(ok),
                              "status": r["status"], "return_status": r["return_status"], "nfev": r["nfev"],
                              "njev": r["njev"], "nit": r["nit"]}
                             for r, f, ok in zip(results, exact.fitness, exact.feasible)]}
    used = {**base.jsonable_options(opts), "budget": budget, "start": opts["start"] if isinstance(opts["start"], str)
            else [float(v) for v in np.ravel(opts["start"])],
            "materials": opts["materials"] if isinstance(opts["materials"], str)
            else [float(v) for v in np.ravel(opts["materials"])]}
    return base.best_record(problem, "sqp", base.seed_of(rng), b["x"], hist, nfev=sum(r["nfev"] for r in results),
                            njev=sum(r["njev"] for r in results), nit=sum(r["nit"] for r in results),
                            wall=clock.elapsed, status=b["status"], message=message, options=used, extra=extra)
