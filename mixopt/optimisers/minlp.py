"""Bonmin on the whole hybrid problem: materials one-hot, through CasADi's ``nlpsol("bonmin")``.

The mixed-integer NLP::

    maximise    F(z; p(b))
    subject to  g(z; p(b)) <= -margin,   sum_k b[s, k] = 1  (each integer gene s),
                0 <= z <= 1,  b[s, k] in {0, 1}
    with        p_e(b) = sum_k b[s, k] * p_e(value k of gene s)   (entry e of gene s)

where ``p(m) = problem.material_parameters(m)``. The linear form is *exactly* ``p`` at every
one-hot point when each entry of ``p`` depends on one integer gene only (the mixing arm:
each segment's five material properties); :func:`one_hot_encoding` builds it and verifies it
on every assignment (a sample beyond 4,096), and refuses a problem where it fails. Between
the vertices the model sees blended properties, which is the relaxation branch-and-bound
works on; off the simplex (an iterate before ``sum_k b = 1`` holds) the properties scale and
stay positive, where an offset form from the lowest assignment extrapolated to negative
densities and gave Bonmin NaN (see :func:`one_hot_encoding`).

* **Bonmin** (Bonami et al. 2008), algorithm ``B-BB`` by default: NLP-based branch-and-bound,
  each node a continuous relaxation solved by IPOPT (limited-memory Hessian). For a
  non-convex NLP, such as the mixing arm's, Bonmin's bounds are local, so B-BB is a heuristic
  there (it can fathom a node whose relaxation IPOPT solved to a local optimum only); its
  result is re-evaluated exactly, like every method's. ``node_limit`` caps the tree.
* **Nodes.** CasADi's ``stats()`` for Bonmin hold no node count, so Bonmin's own log is read
  (captured from the C stdout): the ``Cbc0001I``/``Cbc0005I`` line "took N iterations and
  M nodes" gives ``extra["nodes"]``; ``extra["nlp_solves"]`` counts its NLP solves
  (``NLP0014I`` lines).
* **Budget and counting** as :mod:`~mixopt.optimisers.ipopt_enum`: the model is called through
  a counting callback that refuses evaluations beyond the budget (Bonmin then stops with a
  failure; the record says so).
* **Crashes.** Bonmin does not always survive the refused (NaN) evaluations: depending on
  where in the tree the budget runs out, it raises or it dies of a segmentation fault inside
  Cbc (seen in the league once gradient evaluations cost 66 evaluation-equivalents). So on
  POSIX systems the solve runs in a forked child process (:func:`isolated`): a crash ends that
  solve only, as a failed Bonmin run, with the whole budget counted as spent (the child's
  counts die with it), and the run goes on to its exact re-evaluation like any other failure.
* **Polish.** The assignment Bonmin returns is re-solved by ``ipopt-enum``'s parametric
  solver through the smoothing ``continuation`` levels (warm-started), each stage exactly
  re-evaluated; the best exactly-feasible design is the result. Like ``ipopt-enum``, it
  works on the KS-smoothed model throughout, without the reference study's exact stage (see
  :mod:`mixopt.optimisers.ipopt_enum`).

A failing Bonmin run (infeasible, node or budget limit without an integer solution, an
exception) gives a non-success record with Bonmin's status; it never raises.

Reference: Bonami et al., "An algorithmic framework for convex mixed integer nonlinear
programs", Discrete Optimization 5 (2008).
"""

from __future__ import annotations

import contextlib
import io
import itertools
import os
import pickle
import re
import sys
import tempfile
from typing import Any

import casadi as ca
import numpy as np

from . import base
from .gradient_model import CountedModel, Ledger, continuous_bounds, model_functions, parameter_jacobian
from .ipopt_enum import assemble, check_common, entry, ipopt_options, solve, solver_cache, starts
from .sqp import c_flush

DEFAULTS = dict(smooth=100.0, continuation=(1e3, 1e4), algorithm="B-BB", node_limit=1000, max_iter=500,
                tol=1e-8, constraint_margin=1e-6, cost_ratio=None, start="baseline", bonmin_options=None)
ALGORITHMS = ("B-BB", "B-OA", "B-QG", "B-Hyb", "B-Ecp", "B-iFP")
FULL_CHECK = 4096


# -- the one-hot encoding ------------------------------------------------------------------------------
def one_hot_encoding(problem) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """``(values, c, H)``: the values of each integer gene and the affine form ``p = c + H @ b``
    that is ``problem.material_parameters`` at every one-hot ``b``.

    An entry of ``p`` that depends on one integer gene ``s`` only (the mixing arm: each
    segment's five material properties) is the combination ``sum_k b[s, k] p(value k)`` of
    that gene's values (its row of ``c`` is 0): between the vertices it blends the materials'
    properties, and off the simplex (``sum_k b[s, k] != 1``, which IPOPT's iterates visit
    before the equality holds) it scales them, so positive properties stay positive. The
    offset form ``p(m0) + sum_k b[s, k] (p(value k) - p(m0))`` that this replaces
    extrapolated there: a density ``7850 - 6250 b_1 - 5150 b_2`` went negative, and the
    natural frequency's square root gave Bonmin a NaN. An entry of no gene is constant (``c``);
    an entry of several genes keeps the offset form. Raises ValueError naming an assignment
    where the form is not exact.
    """
    xl, xu, integ = base.bounds(problem)
    values = [np.arange(int(a), int(b) + 1, dtype=float) for a, b in zip(xl[integ], xu[integ])]
    m0 = np.array([v[0] for v in values])
    p0 = np.asarray(problem.material_parameters(m0), float)
    cols = []
    for s, vals in enumerate(values):
        for v in vals:
            m = m0.copy()
            m[s] = v
            cols.append(np.asarray(problem.material_parameters(m), float) - p0)
    D = np.column_stack(cols) if cols else np.zeros((len(p0), 0))
    offsets = np.cumsum([0] + [len(v) for v in values])
    c, H = p0.copy(), D.copy()
    for e in range(len(p0)):
        genes = [s for s in range(len(values)) if np.any(D[e, offsets[s]:offsets[s + 1]] != 0)]
        if len(genes) == 1:
            s = genes[0]
            c[e], H[e, offsets[s]:offsets[s + 1]] = 0.0, p0[e] + D[e, offsets[s]:offsets[s + 1]]
    combos = list(itertools.product(*[range(len(v)) for v in values]))
    if len(combos) > FULL_CHECK:
        pick = np.random.default_rng(0).choice(len(combos), FULL_CHECK, replace=False)
        combos = [combos[i] for i in pick]
    for combo in combos:
        b = np.zeros(D.shape[1])
        b[[offsets[s] + k for s, k in enumerate(combo)]] = 1.0
        assignment = [values[s][k] for s, k in enumerate(combo)]
        if not np.allclose(c + H @ b, problem.material_parameters(assignment), rtol=1e-12, atol=1e-12):
            raise ValueError(f"minlp: material_parameters is not separable by integer gene (assignment {assignment}); the "
                             "one-hot form p = c + H b would not be exact")
    return values, c, H


def one_hot_functions(problem, smooth):
    """``fn(w, []) -> (F, g)`` and its Jacobian for ``w = (z, b)``, ``p = c + H b`` (cached): the
    model functions of :mod:`~mixopt.optimisers.gradient_model`,
    composed with the one-hot encoding, the material derivatives by the chain rule."""

    def build():
        values, c, H = one_hot_encoding(problem)
        fg, jac = model_functions(problem, smooth)
        jac_p = parameter_jacobian(problem, smooth)
        nz, Dm = fg.size1_in(0), ca.DM(H)
        w = ca.MX.sym("w", nz + H.shape[1])
        z, b = w[:nz], w[nz:]
        p = ca.DM(c) + Dm @ b
        Fw, gw = fg(z, p)
        dFz, dgz = jac(z, p)
        dFp, dgp = jac_p(z, p)
        none = ca.MX.sym("none", 0)
        fn = ca.Function("mixopt_minlp_fg", [w, none], [Fw, gw])
        jw = ca.Function("mixopt_minlp_jac", [w, none], [ca.horzcat(dFz, dFp @ Dm), ca.horzcat(dgz, dgp @ Dm)])
        return values, fn, jw

    return solver_cache(problem, ("one-hot", smooth), build)


def _nlp(problem, smooth):
    values, fn, jac = one_hot_functions(problem, smooth)
    model = CountedModel("mixopt_minlp_model", fn, jac)
    w = ca.MX.sym("w", model.nw)
    F, g = model(w, ca.MX(0, 1))
    nz = model.nw - sum(len(v) for v in values)
    offsets = np.cumsum([nz] + [len(v) for v in values])
    sums = [ca.sum1(w[int(offsets[s]):int(offsets[s + 1])]) for s in range(len(values))]
    return values, model, {"x": w, "f": -F, "g": ca.vertcat(g, *sums)}, nz, model.ng


def solve_relaxation(problem, *, smooth=100.0, max_iter: int = 500, tol: float = 1e-10) -> dict:
    """The continuous relaxation of the one-hot MINLP (weights in the simplex), by IPOPT.

    Returns the weights per integer gene, the assignment their rounding gives (the largest
    weight of each gene) and the relaxed optimum ``F``. A local solve: the relaxation's global
    optimum only when that relaxation is convex.
    """
    values, model, nlp, nz, ng = _nlp(problem, smooth)
    solver = ca.nlpsol("mixopt_relaxation", "ipopt", nlp, ipopt_options(max_iter, tol))
    w0 = np.concatenate([np.full(nz, 0.5), np.concatenate([np.full(len(v), 1.0 / len(v)) for v in values])])
    res = solver(x0=w0, lbx=0.0, ubx=1.0, lbg=np.r_[np.full(ng, -np.inf), np.ones(len(values))],
                 ubg=np.r_[np.zeros(ng), np.ones(len(values))])
    w = np.array(res["x"], float).ravel()
    offsets = np.cumsum([nz] + [len(v) for v in values])
    weights = [w[offsets[s]:offsets[s + 1]] for s in range(len(values))]
    return {"weights": [x.tolist() for x in weights], "rounded": [float(values[s][int(np.argmax(x))])
                                                                  for s, x in enumerate(weights)],
            "fitness_model": -float(res["f"]), "return_status": str(solver.stats().get("return_status", ""))}


# -- a solve that may crash ------------------------------------------------------------------------------
class SolverCrashed(RuntimeError):
    """The child process running a solve died (a signal or a non-zero exit) before replying."""


def isolated(call):
    """``call()`` in a forked child process, its picklable result returned here.

    An exception in the child is raised here as ``RuntimeError`` with its message; a child
    that dies without replying (a segmentation fault in a solver's C code) raises
    :class:`SolverCrashed`. The child's stdout, C-level and Python's, goes where this
    process's goes (its Python-level text is replayed here). Without ``os.fork`` (Windows),
    ``call()`` runs in this process.
    """
    if not hasattr(os, "fork"):
        return call()
    sys.stdout.flush()
    c_flush()
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: reply, then leave without running the parent's clean-up
        code = 0
        try:
            os.close(r)
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                try:
                    reply: tuple = ("ok", call())
                except BaseException as e:  # noqa: BLE001 - sent to the parent, raised there
                    reply = ("error", f"{type(e).__name__}: {e}")
            c_flush()
            with os.fdopen(w, "wb") as fh:
                fh.write(pickle.dumps((*reply, out.getvalue())))
        except BaseException:  # noqa: BLE001 - nothing may escape a forked child
            code = 1
        finally:
            os._exit(code)
    os.close(w)
    with os.fdopen(r, "rb") as fh:
        data = fh.read()
    _, status = os.waitpid(pid, 0)
    if not data:
        how = (f"signal {os.WTERMSIG(status)}" if os.WIFSIGNALED(status) else f"exit status {os.WEXITSTATUS(status)}")
        raise SolverCrashed(f"the solver's process died ({how})")
    kind, value, text = pickle.loads(data)
    sys.stdout.write(text)
    if kind == "error":
        raise RuntimeError(value)
    return value


# -- Bonmin's log -------------------------------------------------------------------------------------
@contextlib.contextmanager
def captured_stdout(sink: list):
    """Capture stdout for the block; its text is appended to ``sink``.

    Both streams: CasADi sends its solvers' messages to Python's ``sys.stdout``, while a
    plugin may write to the C-level stdout (file descriptor 1) directly.
    """
    sys.stdout.flush()
    c_flush()
    saved = os.dup(1)
    text = io.StringIO()
    with tempfile.TemporaryFile(mode="w+") as tmp:
        try:
            os.dup2(tmp.fileno(), 1)
            with contextlib.redirect_stdout(text):
                yield
        finally:
            c_flush()
            sys.stdout.flush()
            os.dup2(saved, 1)
            os.close(saved)
            tmp.seek(0)
            sink.append(text.getvalue() + tmp.read())


def parse_log(text: str) -> dict:
    """Nodes and NLP solves from Bonmin's log (None where the log does not say)."""
    m = re.findall(r"took (\d+) iterations and (\d+) nodes", text)
    return {"nodes": int(m[-1][1]) if m else None, "lp_iterations": int(m[-1][0]) if m else None,
            "nlp_solves": len(re.findall(r"NLP0014I", text))}


# -- the run -------------------------------------------------------------------------------------------
@base.register("minlp")
def run_minlp(problem, *, budget: int, rng=None, callback=None, **options):
    """Run Bonmin on the one-hot MINLP (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = check_common("minlp", problem, base.resolve_options("minlp", DEFAULTS, options))
    if opts["algorithm"] not in ALGORITHMS:
        raise ValueError(f"minlp: option 'algorithm' must be one of {list(ALGORITHMS)}, got {opts['algorithm']!r}")
    opts["node_limit"] = base.check_positive_int("minlp", "node_limit", opts["node_limit"])
    if not ca.has_nlpsol("bonmin"):
        raise RuntimeError("minlp: this CasADi build has no Bonmin plugin (casadi.has_nlpsol('bonmin') is False)")
    xl, _, integ = base.bounds(problem)
    ledger = Ledger(budget, opts["cost_ratio"], getattr(problem, "deadline", None))
    hist = base.History()
    z0 = starts(problem, 1, opts["start"], base.generators(rng)[0])[0]
    m_start = np.asarray(problem.baseline_x, float)[integ] if opts["start"] == "baseline" else xl[integ]
    log: list[str] = []
    bon: dict[str, Any] = {"status": base.STATUS_ERROR, "return_status": "", "materials": [float(v) for v in m_start], "z": z0,
           "fitness_model": None}
    n0f, n0j = ledger.nfev, ledger.njev
    model = None
    try:
        values, model, nlp, nz, ng = _nlp(problem, opts["smooth"])
        b0 = np.concatenate([(v == m).astype(float) for v, m in zip(values, m_start)])
        so = {"discrete": [False] * nz + [True] * (model.nw - nz), "print_time": False, "error_on_fail": False,
              "bonmin.algorithm": opts["algorithm"], "bonmin.node_limit": opts["node_limit"],
              "bonmin.hessian_approximation": "limited-memory", "bonmin.max_iter": opts["max_iter"],
              "bonmin.tol": float(opts["tol"]), "bonmin.bb_log_level": 1, "bonmin.nlp_log_level": 1}
        so.update({f"bonmin.{k}": v for k, v in (opts["bonmin_options"] or {}).items()})

        def bonmin() -> dict:  # in the child: the counts come back with the outcome, whatever it is
            try:
                res = solver(x0=np.r_[z0, b0], lbx=0.0, ubx=1.0, lbg=np.r_[np.full(ng, -np.inf), np.ones(len(values))],
                             ubg=np.r_[np.full(ng, -float(opts["constraint_margin"])), np.ones(len(values))])
                st = solver.stats()
                out = {"x": np.array(res["x"], float).ravel(), "f": float(res["f"]), "success": bool(st.get("success")),
                       "return_status": str(st.get("return_status", "")), "error": None}
            except Exception as e:  # noqa: BLE001 - raised again in the parent, after the counts
                out = {"error": f"{type(e).__name__}: {e}"}
            return {**out, "nfev": ledger.nfev, "njev": ledger.njev, "refused": model.refused}

        with captured_stdout(log):
            solver = ca.nlpsol("mixopt_bonmin", "bonmin", nlp, so)
            model.start(ledger, reserve=1)
            try:
                out = isolated(bonmin)
            except SolverCrashed:  # its counts died with it: the whole budget counts as spent
                ledger.nfev = max(ledger.nfev, int(np.floor(ledger.budget - 1 - (ledger.ratio or 0) * ledger.njev)))
                model.refused = True
                raise
            finally:
                model.start(None, 0)
        ledger.nfev, ledger.njev, model.refused = out["nfev"], out["njev"], out["refused"]
        if out["error"] is not None:
            raise RuntimeError(out["error"])
        w = out["x"]
        bon["return_status"] = out["return_status"]
        if out["success"] and np.all(np.isfinite(w)):
            offsets = np.cumsum([nz] + [len(v) for v in values])
            bon["materials"] = [float(values[s][int(np.argmax(w[offsets[s]:offsets[s + 1]]))])
                                for s in range(len(values))]
            bon["z"], bon["fitness_model"], bon["status"] = np.clip(w[:nz], 0, 1), -out["f"], base.STATUS_SUCCESS
        else:
            bon["status"] = base.STATUS_MAX_ITER if model.refused else base.STATUS_FAILED
            if model.refused:
                bon["return_status"] += " (budget exhausted)"
    except Exception as e:  # noqa: BLE001 - a failing Bonmin run is a record, never an exception
        bon["return_status"] = f"{type(e).__name__}: {e}"
        if model is not None and model.refused:  # Bonmin gives up on the refused (NaN) evaluations
            bon["status"], bon["return_status"] = base.STATUS_MAX_ITER, "budget exhausted: " + bon["return_status"]
    parsed = parse_log("".join(log))
    # Bonmin's own point, exactly re-evaluated (the slot held back above)
    ledger.take(n_f=1)
    lo, hi = continuous_bounds(problem)
    x = assemble(problem, lo + bon["z"] * (hi - lo), bon["materials"])
    ev = problem.evaluate(x[None, :])
    first = dict(bon, smooth=opts["smooth"], x=x, fitness=float(ev.fitness[0]), feasible=bool(ev.feasible[0]),
                 nit=0, nfev=ledger.nfev - n0f, njev=ledger.njev - n0j, stage=0)
    results = [first]
    stopped = False
    hist.record(0, ledger.nfev, first["fitness"], first["fitness"], njev=ledger.njev, wall_s=clock.elapsed,
                equivalents=np.nan if ledger.equivalents is None else ledger.equivalents)
    if callback is not None and callback(hist):
        stopped = True
    r = first
    if bon["status"] == base.STATUS_SUCCESS:
        for i, level in enumerate(opts["continuation"]):
            if stopped:
                break
            nxt = solve(problem, bon["materials"], r["z"], smooth=level, max_iter=opts["max_iter"], tol=opts["tol"],
                        margin=opts["constraint_margin"], ledger=ledger)
            if nxt is None:
                break
            nxt["stage"] = i + 1
            results.append(nxt)
            r = nxt
            hist.record(len(hist.gen), ledger.nfev, max(q["fitness"] for q in results), nxt["fitness"],
                        njev=ledger.njev, wall_s=clock.elapsed,
                        equivalents=np.nan if ledger.equivalents is None else ledger.equivalents)
            if callback is not None and callback(hist):
                stopped = True
    feas = [q for q in results if q["feasible"]]
    b = max(feas or results, key=lambda q: q["fitness"])
    status = base.STATUS_STOPPED if stopped else bon["status"]
    if status == base.STATUS_SUCCESS and (not b["feasible"] or b["status"] not in (base.STATUS_SUCCESS, base.STATUS_MAX_ITER)):
        status = base.STATUS_FAILED if not b["feasible"] else b["status"]
    message = (f"bonmin {opts['algorithm']}: {bon['return_status'] or 'no solve'}; materials "
               f"{'-'.join(f'{m:g}' for m in bon['materials'])}, {parsed['nodes']} nodes, {parsed['nlp_solves']} NLP "
               f"solves; best design at KS rho {b['smooth']:g}, exact model: "
               f"{'feasible' if b['feasible'] else 'INFEASIBLE'}, fitness {b['fitness']:.6g}")
    extra = {"reevaluated": "exact model (problem.evaluate), counted in nfev", "materials": b["materials"],
             "bonmin_status": bon["return_status"], "bonmin_fitness_model": bon["fitness_model"], **parsed,
             "cost_ratio": ledger.ratio, "evaluation_equivalents": ledger.equivalents,
             "stages": [entry(q) | {"stage": q["stage"]} for q in results]}
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "minlp", base.seed_of(rng), b["x"], hist, nfev=ledger.nfev, njev=ledger.njev,
                            nit=sum(q["nit"] for q in results), wall=clock.elapsed, status=status, message=message,
                            options=used, extra=extra)
