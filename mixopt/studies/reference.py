"""A best-known optimum of the full design problem: every material assignment, multi-start IPOPT.

The mixed problem (10 continuous genes, 3 material genes over 4 materials) is solved by
enumerating its 4^3 = 64 material assignments and, for each, running IPOPT (exact first
derivatives through CasADi; limited-memory Hessian) on the continuous genes from several
starts:

* **One solver for all assignments.** :meth:`MixingArmProblem.casadi_model_parametric`
  gives one CasADi graph with the material properties as a parameter ``p``; one IPOPT solver
  is built on it once per smoothing level and re-used with ``p = material_parameters(a)`` for
  every assignment ``a`` (12-20 s to build per level, then 0.15-0.3 s per solve on this
  2-core machine, against about 8 s per assignment when the graph and solver are rebuilt).
* **Starts.** For every assignment the baseline's continuous genes and ``starts - 1`` random
  points, uniform in the bounds, drawn once from ``seed`` (the same points for every
  assignment).
* **Scaling and margin** as the ``sqp`` adapter: the solver sees ``z = (x - xl) / (xu - xl)``
  in ``[0, 1]`` and the constraints as ``g <= -1e-6``.
* **Smoothing continuation.** The peaks over the mixing cycle are Kreisselmeier-Steinhauser
  aggregates of parameter ``rho``; the KS max over-estimates the true max, so the smooth
  optimum lies slightly inside the exact feasible set and under-states the objectives. Each
  start is solved at ``rho = 100`` and then warm-started at ``rho = 1e3`` and ``1e4``
  (``continuation``): the smooth model approaches the exact one, and the exact fitness of
  the final design rises by a few 1e-4.
* **Exact re-evaluation.** After every stage the design is evaluated with the exact,
  non-smooth model (``problem.evaluate``); only designs feasible there count, and a start's
  result is its best exactly-feasible stage.
* **Exact stage** (``exact_polish``). The KS stages stop at an optimum of the smoothed model,
  which is not one of the exact problem: an independent SLSQP on the exact model once beat a
  KS-only reference by 5.6e-4 relative. So each assignment's best start is solved once more on
  the exact model (true maxima, ``smooth=None``; IPOPT to ``exact_tol`` with ``g <= 0`` and
  IPOPT's bound relaxation off, so the design ends on its active constraints rather than 1e-6
  inside them). From the KS optimum the exact model is smooth wherever each maximum is
  attained by one sample, so this converges in a few iterations.
* **Certificate.** The reference design, and the best design of every assignment, get a KKT
  certificate on the exact model (:mod:`mixopt.studies.certificate`: stationarity residual,
  active set and multipliers, and a check of the derivatives against central differences of
  the compiled evaluation). :mod:`mixopt.studies.reference_check` then tries to beat the
  reference with independent solves and reads every committed run against it.

The reference is the best of all of them, with its provenance; the number of starts that
reach within ``within`` (1e-4) of it, the per-assignment bests and a local sampling check
around it (random designs in a small box, exact model) document how settled it is. The
study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import itertools
import json
import time
import warnings
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import write_json
from ..harness.study_lock import set_aside
from ..optimisers.gradient_model import CountedModel, model_functions, scaled_graph
from ..problem import MixingArmProblem
from .certificate import kkt_certificate, summary
from .reference_report import label, report

DEFAULTS = dict(starts=16, seed=2024, smooth=100.0, continuation=(1e3, 1e4), max_iter=500, tol=1e-8,
                constraint_margin=1e-6, hessian="limited-memory", within=1e-4, local_samples=2000,
                local_box=0.005, exact_polish=True, exact_tol=1e-10)
QUICK = dict(starts=1, continuation=(), local_samples=200)
QUICK_ASSIGNMENTS = ((0, 0, 0), (3, 3, 3))


def quick_assignments(problem) -> tuple[tuple[int, ...], ...]:
    """The quick run's two assignments: every segment's first choice, then every segment's
    last (:data:`QUICK_ASSIGNMENTS` for the default problem: all Q345 and all CFRP)."""
    choices = problem.space.segment_materials
    return tuple(c for c in ((0,) * len(choices), tuple(len(m) - 1 for m in choices)))


class ParametricSolver:
    """IPOPT on the scaled parametric NLP: ``max F(z; p)`` s.t. ``g(z; p) <= -margin``, ``0 <= z <= 1``."""

    def __init__(self, problem, smooth: float | None, *, max_iter: int = 500, tol: float = 1e-8,
                 hessian: str = "limited-memory", constraint_margin: float = 1e-6, strict_bounds: bool = False):
        t0 = time.perf_counter()
        integ = np.asarray(problem.integrality, bool)
        self.lo, self.hi = np.asarray(problem.xl, float)[~integ], np.asarray(problem.xu, float)[~integ]
        opts: dict[str, Any] = {"print_time": False, "error_on_fail": False, "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": float(tol),
                "ipopt.hessian_approximation": hessian}
        if strict_bounds:  # IPOPT relaxes every bound by 1e-8 by default: g would end up to 1e-8 above 0
            opts.update({"ipopt.bound_relax_factor": 0.0, "ipopt.honor_original_bounds": "yes"})
        # the solver before the callback in this object's attributes: they are released in that
        # order, and a callback freed first would leave the solver a dangling pointer
        self.solver: Any = None
        self.model = None
        if hessian == "limited-memory":  # the model functions, built once per process: first derivatives
            fn, jac = model_functions(problem, smooth)
            self.model = CountedModel(f"reference_model_{label(smooth)}", fn, jac)
            z, p = ca.MX.sym("z", self.model.nw), ca.MX.sym("p", self.model.np)
            Fz, gz = self.model(z, p)
            nlp: dict[str, Any] = {"x": z, "p": p, "f": -Fz, "g": gz}
        else:  # the exact Hessian: CasADi derives it on the SX graph
            zs, ps, Fs, gs = scaled_graph(problem, smooth)
            nlp = {"x": zs, "p": ps, "f": -Fs, "g": gs}
        self.solver = ca.nlpsol(f"reference_{label(smooth)}", "ipopt", nlp, opts)
        self.smooth, self.margin = smooth, float(constraint_margin)
        self.build_time_s = time.perf_counter() - t0

    def to_z(self, x_cont) -> np.ndarray:
        return np.clip((np.asarray(x_cont, float) - self.lo) / (self.hi - self.lo), 0.0, 1.0)

    def to_x(self, z) -> np.ndarray:
        return np.clip(self.lo + np.asarray(z, float) * (self.hi - self.lo), self.lo, self.hi)

    def solve(self, p_value, z0) -> dict:
        t0 = time.perf_counter()
        try:
            res = self.solver(x0=z0, p=p_value, lbx=0.0, ubx=1.0, lbg=-np.inf, ubg=-self.margin)
            st = self.solver.stats()
            z = np.array(res["x"], float).ravel()
            return {"z": z, "fitness_smooth": -float(res["f"]), "status": str(st.get("return_status", "")),
                    "success": bool(st.get("success", False)), "iterations": int(st.get("iter_count", 0)),
                    "time_s": time.perf_counter() - t0, "lam_g": np.array(res["lam_g"], float).ravel(),
                    "g": np.array(res["g"], float).ravel()}
        except Exception as e:  # noqa: BLE001 - a failing solve is a record, never an exception
            return {"z": np.asarray(z0, float), "fitness_smooth": float("nan"), "status": f"{type(e).__name__}: {e}",
                    "success": False, "iterations": 0, "time_s": time.perf_counter() - t0}


def _stage(problem, solver: ParametricSolver, r: dict, mats) -> dict[str, Any]:
    """One stage's record: the solve ``r`` re-evaluated with the exact model."""
    x = _assemble(problem, solver.to_x(r["z"]), mats)
    ev = problem.evaluate(x[None, :])
    return {"smooth": solver.smooth, "status": r["status"], "success": r["success"],
            "iterations": r["iterations"], "fitness_smooth": r["fitness_smooth"],
            "fitness": float(ev.fitness[0]), "fitness_raw": float(ev.fitness_raw[0]),
            "feasible": bool(ev.feasible[0]), "time_s": r["time_s"], "x": x.tolist()}


def _best_stage(stages: list[dict]) -> int | None:
    ok = [i for i, s in enumerate(stages) if s["feasible"]]
    return max(ok, key=lambda i: stages[i]["fitness"]) if ok else None


def polish(problem, solves: list[dict], assignments, s0: ParametricSolver, st: dict, say) -> None:
    """The exact stage: per assignment, its best start's best design solved again on the exact
    model (true maxima, ``smooth=None``; IPOPT to ``exact_tol`` with ``g <= 0`` and no bound
    relaxation), appended to that start's stages (in place).

    The KS stages stop inside the exact feasible set (a KS max over-estimates the max) and at a
    point of the smoothed objective; from there the exact model is smooth wherever each of its
    maxima is attained by one sample, so IPOPT converges in a few iterations to a KKT point
    of the exact problem (:func:`mixopt.studies.certificate.kkt_certificate` checks it)."""
    exact = ParametricSolver(problem, None, max_iter=st["max_iter"], tol=st["exact_tol"], hessian="limited-memory",
                             constraint_margin=0.0, strict_bounds=True)
    say(f"exact-model solver built in {exact.build_time_s:.1f} s; polishing each assignment's best start")
    for ai, mats in enumerate(assignments):
        rs = [s for s in solves if tuple(s["assignment"]) == mats and s["fitness"] is not None]
        if not rs:
            continue
        best = max(rs, key=lambda s: s["fitness"])
        x0 = np.asarray(best["stages"][best["best_stage"]]["x"], float)
        integ = np.asarray(problem.integrality, bool)
        r = exact.solve(problem.material_parameters(mats), s0.to_z(x0[~integ]))
        best["stages"].append(_stage(problem, exact, r, mats))
        best["best_stage"] = _best_stage(best["stages"])
        best["fitness"] = best["stages"][best["best_stage"]]["fitness"]
        best["iterations"] += r["iterations"]
        best["time_s"] += r["time_s"]
        say(f"[{ai + 1}/{len(assignments)}] exact stage: {r['status']}, F {best['stages'][-1]['fitness']:.7f} "
            f"(feasible {best['stages'][-1]['feasible']})")


def _assemble(problem, x_cont, materials) -> np.ndarray:
    integ = np.asarray(problem.integrality, bool)
    x = np.empty(len(integ))
    x[~integ] = x_cont
    x[integ] = materials
    return np.clip(x, problem.xl, problem.xu)


def _checkpoint_file(folder: Path, mats: tuple[int, ...]) -> Path:
    return folder / f"assignment-{'-'.join(map(str, mats))}.json"


def _load_checkpoint(folder: Path | None, mats: tuple[int, ...], n_starts: int) -> list[dict] | None:
    """The finished starts of assignment ``mats`` from an earlier, interrupted run (None: not
    there; a damaged or foreign file is renamed aside, with a warning, and the assignment redone)."""
    if folder is None:
        return None
    path = _checkpoint_file(folder, mats)
    try:
        data = json.loads(path.read_bytes().decode("utf-8"))
    except FileNotFoundError:
        return None
    except ValueError as e:
        data, why = None, f"{type(e).__name__}: {e}"
    else:
        why = "not the starts of this assignment"
    if (isinstance(data, list) and len(data) == n_starts
            and all(isinstance(r, dict) and r.get("assignment") == list(mats) and "stages" in r for r in data)):
        return data
    aside = set_aside(path)
    if aside is not None:
        warnings.warn(f"damaged reference checkpoint {path} ({why}) moved to {aside.name}; the assignment is solved "
                      "again", RuntimeWarning, stacklevel=2)
    return None


def best_known_optimum(problem=None, *, assignments=None, progress=None, checkpoint: str | Path | None = None,
                       **settings) -> dict:
    """Run the enumeration (see the module docstring); returns the document of ``reference.json``.

    ``settings``: :data:`DEFAULTS`; ``assignments``: a subset of material assignments (tuples of
    catalogue indices; default all of them). ``checkpoint``: a folder that keeps each finished
    assignment's starts (one JSON file each), so that an interrupted run resumes where it
    stopped; the caller keys it by everything the solves depend on (the command: the settings,
    the problem file and the code).
    """
    st = {**DEFAULTS, **settings}
    unknown = set(st) - set(DEFAULTS)
    if unknown:
        raise TypeError(f"unknown settings {sorted(unknown)}; valid: {sorted(DEFAULTS)}")
    if int(st["starts"]) < 1:
        raise ValueError(f"starts must be >= 1, got {st['starts']}")
    say = progress or (lambda msg: None)
    clock = time.perf_counter()
    problem = problem or MixingArmProblem()
    integ = np.asarray(problem.integrality, bool)
    # gene value k of segment s is its k-th material choice (a problem file may restrict them)
    choices = problem.space.segment_materials
    every = list(itertools.product(*(range(len(c)) for c in choices)))
    if assignments is None:
        assignments = every
    assignments = [tuple(int(m) for m in a) for a in assignments]

    def keys_of(mats: tuple[int, ...]) -> list[str]:
        return [choices[s][m] for s, m in enumerate(mats)]

    levels = [float(st["smooth"]), *[float(r) for r in st["continuation"]]]
    solvers = []
    for rho in levels:
        solvers.append(ParametricSolver(problem, rho, max_iter=st["max_iter"], tol=st["tol"], hessian=st["hessian"],
                                        constraint_margin=st["constraint_margin"]))
        say(f"solver rho={rho:g} built in {solvers[-1].build_time_s:.1f} s")
    build_time = sum(s.build_time_s for s in solvers)
    s0 = solvers[0]
    rng = np.random.default_rng(st["seed"])
    starts = [("baseline", s0.to_z(np.asarray(problem.baseline_x, float)[~integ]))]
    starts += [(f"random-{i}", z) for i, z in enumerate(rng.random((int(st["starts"]) - 1, len(s0.lo))), 1)]

    solves: list[dict[str, Any]] = []
    t_solve = time.perf_counter()
    folder = None if checkpoint is None else Path(checkpoint)
    resumed = 0
    for ai, mats in enumerate(assignments):
        saved = _load_checkpoint(folder, mats, len(starts))
        if saved is not None:
            solves += saved
            resumed += 1
            say(f"[{ai + 1}/{len(assignments)}] {'-'.join(keys_of(mats))}: finished earlier ({folder})")
            continue
        pv = problem.material_parameters(mats)
        for name, z0 in starts:
            z = z0
            stages: list[dict[str, Any]] = []
            for solver in solvers:
                r = solver.solve(pv, z)
                stages.append(_stage(problem, solver, r, mats))
                if np.all(np.isfinite(r["z"])):
                    z = r["z"]
            best = _best_stage(stages)
            solves.append({"assignment": list(mats), "keys": keys_of(mats), "start": name,
                           "stages": stages, "best_stage": best,
                           "fitness": stages[best]["fitness"] if best is not None else None,
                           "iterations": int(sum(s["iterations"] for s in stages)),
                           "time_s": float(sum(s["time_s"] for s in stages))})
        if folder is not None:
            write_json(_checkpoint_file(folder, mats), solves[-len(starts):])
        done = [s["fitness"] for s in solves if s["fitness"] is not None]
        say(f"[{ai + 1}/{len(assignments)}] {'-'.join(keys_of(mats))}: best "
            f"{max((s['fitness'] for s in solves[-len(starts):] if s['fitness'] is not None), default=float('nan')):.6f}"
            f"; overall {max(done, default=float('nan')):.6f}")
    if st["exact_polish"]:
        polish(problem, solves, assignments, s0, st, say)
    solve_time = time.perf_counter() - t_solve

    feasible = [s for s in solves if s["fitness"] is not None]
    if not feasible:
        raise RuntimeError("no start reached a design feasible in the exact model")
    ref = max(feasible, key=lambda s: s["fitness"])
    stage = ref["stages"][ref["best_stage"]]
    x_ref = np.array(stage["x"])
    ev = problem.evaluate(x_ref[None, :])
    f_ref = float(ev.fitness[0])
    row = ev.row(0)
    within = float(st["within"])
    near = [s for s in feasible if s["fitness"] >= f_ref - within]
    per_assign = []
    for mats in assignments:
        rs = [s for s in solves if tuple(s["assignment"]) == mats]
        fs = [s["fitness"] for s in rs if s["fitness"] is not None]
        b = max(fs) if fs else None
        top = max((s for s in rs if s["fitness"] is not None), key=lambda s: s["fitness"]) if fs else None
        per_assign.append({"assignment": list(mats), "keys": keys_of(mats), "best_fitness": b,
                           "feasible_starts": len(fs),
                           "converged_first_stage": sum(s["stages"][0]["success"] for s in rs),
                           "starts_within_1e-4_of_own_best": sum(f >= b - within for f in fs) if b is not None else 0,
                           "best_start": top["start"] if top else None,
                           "best_stage": label(top["stages"][top["best_stage"]]["smooth"]) if top else None,
                           "certificate": (summary(kkt_certificate(problem, top["stages"][top["best_stage"]]["x"]))
                                           if top and st["exact_polish"] else None)})
    per_assign.sort(key=lambda r: np.inf if r["best_fitness"] is None else -r["best_fitness"])
    local = local_check(problem, x_ref, f_ref, n=int(st["local_samples"]), box=float(st["local_box"]), seed=st["seed"])
    gain = [s["stages"][len(solvers) - 1]["fitness"] - s["stages"][0]["fitness"] for s in solves
            if s["stages"][0]["feasible"] and s["stages"][len(solvers) - 1]["feasible"]]
    # the exact stage over the best KS stage of the same start
    exact_gain = [s["stages"][-1]["fitness"] - max((t["fitness"] for t in s["stages"][:-1] if t["feasible"]),
                                                   default=np.nan)
                  for s in solves if len(s["stages"]) > len(solvers) and s["stages"][-1]["feasible"]]
    exact_gain = [v for v in exact_gain if np.isfinite(v)]
    iters = [s["iterations"] for s in solves]
    wall = time.perf_counter() - clock
    return {
        "reference": {"fitness": f_ref, "fitness_raw": float(ev.fitness_raw[0]), "feasible": bool(ev.feasible[0]),
                      "fitness_smooth": stage["fitness_smooth"], "smooth": stage["smooth"], "x": x_ref.tolist(),
                      "var_names": list(problem.var_names), "design": problem.describe(x_ref),
                      "objectives": {k: float(v) for k, v in zip(problem.objective_names, ev.objectives[0])},
                      "constraints": {k: float(v) for k, v in zip(problem.constraint_names, ev.constraints[0])},
                      "metrics": {k: v for k, v in row.items() if not k.startswith("g_")}},
        "provenance": {"assignment": ref["assignment"], "assignment_keys": ref["keys"], "start": ref["start"],
                       "solver": "ipopt", "hessian": st["hessian"], "status": stage["status"],
                       "stage_smooth": stage["smooth"], "iterations": ref["iterations"],
                       "stages": [{k: v for k, v in s.items() if k != "x"} for s in ref["stages"]],
                       "starts_within": within, "n_starts_within": len(near),
                       "n_starts_within_same_assignment": sum(s["assignment"] == ref["assignment"] for s in near),
                       "assignments_within": sorted({"-".join(s["keys"]) for s in near}),
                       "total_solves": sum(len(s["stages"]) for s in solves), "total_starts": len(solves),
                       "assignments": len(assignments), "assignments_in_space": len(every),
                       "starts_per_assignment": len(starts),
                       "feasible_starts": len(feasible), "wall_time_s": wall, "build_time_s": build_time,
                       "solve_time_s": solve_time, "assignments_resumed": resumed},
        "settings": {**st, "continuation": list(st["continuation"]), "smoothing_levels": levels,
                     "random_starts": "uniform in the bounds, numpy default_rng(seed), the same points for "
                                      "every assignment"},
        "effort": {"iterations": {"total": int(sum(iters)), "median_per_start": float(np.median(iters)),
                                  "max_per_start": int(max(iters))},
                   "first_stage_converged": int(sum(s["stages"][0]["success"] for s in solves)),
                   "continuation_gain": {"median": float(np.median(gain)) if gain else None,
                                         "max": float(np.max(gain)) if gain else None,
                                         "min": float(np.min(gain)) if gain else None},
                   "exact_stage_gain": {"polished": len(exact_gain),
                                        "median": float(np.median(exact_gain)) if exact_gain else None,
                                        "max": float(np.max(exact_gain)) if exact_gain else None,
                                        "min": float(np.min(exact_gain)) if exact_gain else None},
                   # the solves' own times: a resumed run's wall time lacks the assignments it read back
                   "seconds_per_solve": sum(t["time_s"] for r in solves for t in r["stages"][:len(solvers)])
                   / max(1, len(solves) * len(solvers))},
        "certificate": kkt_certificate(problem, x_ref) if st["exact_polish"] else None,
        "per_assignment": per_assign,
        "local_check": local,
        "solves": [{k: v for k, v in s.items() if k != "stages"} | {
            "status": [t["status"] for t in s["stages"]], "stage_fitness": [t["fitness"] for t in s["stages"]],
            "stage_feasible": [t["feasible"] for t in s["stages"]]} for s in solves],
    }


def local_check(problem, x_ref, f_ref: float, *, n: int, box: float, seed: int) -> dict:
    """Random designs in a box of +-``box`` (fraction of each continuous gene's range) around
    the reference, materials fixed, exact model: does any feasible one beat it?"""
    if n <= 0:
        return {"samples": 0}
    integ = np.asarray(problem.integrality, bool)
    rng = np.random.default_rng(seed + 1)
    span = (np.asarray(problem.xu) - np.asarray(problem.xl)) * box
    X = np.tile(x_ref, (n, 1))
    X[:, ~integ] += (2 * rng.random((n, int((~integ).sum()))) - 1) * span[~integ]
    X = np.clip(X, problem.xl, problem.xu)
    ev = problem.evaluate(X)
    f = ev.fitness[ev.feasible]
    return {"samples": n, "box_fraction_of_range": box, "feasible": int(ev.feasible.sum()),
            "best_feasible": float(f.max()) if len(f) else None,
            "better_than_reference": int(np.sum(f > f_ref)),
            "best_improvement": float(f.max() - f_ref) if len(f) else None}


def load_reference(reference) -> dict | None:
    """A reference document from a path (None if it does not exist) or a dict (as is)."""
    if reference is None or isinstance(reference, dict):
        return reference
    p = Path(reference)
    if not p.exists():
        return None
    return json.loads(p.read_text())


def document(result: dict, *, quick: bool, **extra) -> dict:
    """The study document: the header (the solver settings of :func:`best_known_optimum`'s
    ``result``), the result, then ``extra`` (the problem file of another problem)."""
    return {**STUDY.with_header(result, quick=quick), **extra}


STUDY = StudyContract(name="reference", title="Best-known optimum (every material assignment, multi-start IPOPT)",
                      analysis=best_known_optimum, report=report, order=12)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results

__all__ = ["DEFAULTS", "STUDY", "ParametricSolver", "QUICK", "QUICK_ASSIGNMENTS", "best_known_optimum", "document",
           "figures_from_results", "load_reference", "local_check", "quick_assignments", "report", "write_outputs"]
