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

The reference is the best of all of them, with its provenance; the number of starts that
reach within ``within`` (1e-4) of it, the per-assignment bests and a local sampling check
around it (random designs in a small box, exact model) document how settled it is.
"""

from __future__ import annotations

import itertools
import json
import time
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from ..harness.io import atomic_write, markdown_table
from ..optimisers.gradient_model import CountedModel, model_functions, scaled_graph
from ..problem import MixingArmProblem

DEFAULTS = dict(starts=16, seed=2024, smooth=100.0, continuation=(1e3, 1e4), max_iter=500, tol=1e-8,
                constraint_margin=1e-6, hessian="limited-memory", within=1e-4, local_samples=2000,
                local_box=0.005)
QUICK = dict(starts=1, continuation=(), local_samples=200)
QUICK_ASSIGNMENTS = ((0, 0, 0), (3, 3, 3))


def quick_assignments(problem) -> tuple[tuple[int, ...], ...]:
    """The quick run's two assignments: every segment's first choice, then every segment's
    last (:data:`QUICK_ASSIGNMENTS` for the default problem: all Q345 and all CFRP)."""
    choices = problem.space.segment_materials
    return tuple(c for c in ((0,) * len(choices), tuple(len(m) - 1 for m in choices)))


class ParametricSolver:
    """IPOPT on the scaled parametric NLP: ``max F(z; p)`` s.t. ``g(z; p) <= -margin``, ``0 <= z <= 1``."""

    def __init__(self, problem, smooth: float, *, max_iter: int = 500, tol: float = 1e-8,
                 hessian: str = "limited-memory", constraint_margin: float = 1e-6):
        t0 = time.perf_counter()
        integ = np.asarray(problem.integrality, bool)
        self.lo, self.hi = np.asarray(problem.xl, float)[~integ], np.asarray(problem.xu, float)[~integ]
        opts: dict[str, Any] = {"print_time": False, "error_on_fail": False, "ipopt.max_iter": int(max_iter),
                "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.tol": float(tol),
                "ipopt.hessian_approximation": hessian}
        # the solver before the callback in this object's attributes: they are released in that
        # order, and a callback freed first would leave the solver a dangling pointer
        self.solver: Any = None
        self.model = None
        if hessian == "limited-memory":  # the model functions, built once per process: first derivatives
            fn, jac = model_functions(problem, smooth)
            self.model = CountedModel(f"reference_model_{smooth:g}", fn, jac)
            z, p = ca.MX.sym("z", self.model.nw), ca.MX.sym("p", self.model.np)
            Fz, gz = self.model(z, p)
            nlp: dict[str, Any] = {"x": z, "p": p, "f": -Fz, "g": gz}
        else:  # the exact Hessian: CasADi derives it on the SX graph
            zs, ps, Fs, gs = scaled_graph(problem, smooth)
            nlp = {"x": zs, "p": ps, "f": -Fs, "g": gs}
        self.solver = ca.nlpsol(f"reference_{smooth:g}", "ipopt", nlp, opts)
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
                    "time_s": time.perf_counter() - t0}
        except Exception as e:  # noqa: BLE001 - a failing solve is a record, never an exception
            return {"z": np.asarray(z0, float), "fitness_smooth": float("nan"), "status": f"{type(e).__name__}: {e}",
                    "success": False, "iterations": 0, "time_s": time.perf_counter() - t0}


def _assemble(problem, x_cont, materials) -> np.ndarray:
    integ = np.asarray(problem.integrality, bool)
    x = np.empty(len(integ))
    x[~integ] = x_cont
    x[integ] = materials
    return np.clip(x, problem.xl, problem.xu)


def best_known_optimum(problem=None, *, assignments=None, progress=None, **settings) -> dict:
    """Run the enumeration (see the module docstring); returns the document of ``reference.json``.

    ``settings``: :data:`DEFAULTS`; ``assignments``: a subset of material assignments (tuples of
    catalogue indices; default all of them).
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
    for ai, mats in enumerate(assignments):
        pv = problem.material_parameters(mats)
        for name, z0 in starts:
            z = z0
            stages: list[dict[str, Any]] = []
            for solver in solvers:
                r = solver.solve(pv, z)
                x = _assemble(problem, solver.to_x(r["z"]), mats)
                ev = problem.evaluate(x[None, :])
                stages.append({"smooth": solver.smooth, "status": r["status"], "success": r["success"],
                               "iterations": r["iterations"], "fitness_smooth": r["fitness_smooth"],
                               "fitness": float(ev.fitness[0]), "fitness_raw": float(ev.fitness_raw[0]),
                               "feasible": bool(ev.feasible[0]), "time_s": r["time_s"], "x": x.tolist()})
                if np.all(np.isfinite(r["z"])):
                    z = r["z"]
            ok = [i for i, s in enumerate(stages) if s["feasible"]]
            best = max(ok, key=lambda i: stages[i]["fitness"]) if ok else None
            solves.append({"assignment": list(mats), "keys": keys_of(mats), "start": name,
                           "stages": stages, "best_stage": best,
                           "fitness": stages[best]["fitness"] if best is not None else None,
                           "iterations": int(sum(s["iterations"] for s in stages)),
                           "time_s": float(sum(s["time_s"] for s in stages))})
        done = [s["fitness"] for s in solves if s["fitness"] is not None]
        say(f"[{ai + 1}/{len(assignments)}] {'-'.join(keys_of(mats))}: best "
            f"{max((s['fitness'] for s in solves[-len(starts):] if s['fitness'] is not None), default=float('nan')):.6f}"
            f"; overall {max(done, default=float('nan')):.6f}")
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
        per_assign.append({"assignment": list(mats), "keys": keys_of(mats), "best_fitness": b,
                           "feasible_starts": len(fs),
                           "converged_first_stage": sum(s["stages"][0]["success"] for s in rs),
                           "starts_within_1e-4_of_own_best": sum(f >= b - within for f in fs) if b is not None else 0,
                           "best_start": max((s for s in rs if s["fitness"] is not None),
                                             key=lambda s: s["fitness"])["start"] if fs else None})
    per_assign.sort(key=lambda r: -np.inf if r["best_fitness"] is None else -r["best_fitness"])
    local = local_check(problem, x_ref, f_ref, n=int(st["local_samples"]), box=float(st["local_box"]), seed=st["seed"])
    gain = [s["stages"][-1]["fitness"] - s["stages"][0]["fitness"] for s in solves
            if s["stages"][0]["feasible"] and s["stages"][-1]["feasible"]]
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
                       "total_solves": len(solves) * len(solvers), "total_starts": len(solves),
                       "assignments": len(assignments), "assignments_in_space": len(every),
                       "starts_per_assignment": len(starts),
                       "feasible_starts": len(feasible), "wall_time_s": wall, "build_time_s": build_time,
                       "solve_time_s": solve_time},
        "settings": {**st, "continuation": list(st["continuation"]), "smoothing_levels": levels,
                     "random_starts": "uniform in the bounds, numpy default_rng(seed), the same points for "
                                      "every assignment"},
        "effort": {"iterations": {"total": int(sum(iters)), "median_per_start": float(np.median(iters)),
                                  "max_per_start": int(max(iters))},
                   "first_stage_converged": int(sum(s["stages"][0]["success"] for s in solves)),
                   "continuation_gain": {"median": float(np.median(gain)) if gain else None,
                                         "max": float(np.max(gain)) if gain else None,
                                         "min": float(np.min(gain)) if gain else None},
                   "seconds_per_solve": solve_time / max(1, len(solves) * len(solvers))},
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


def report(doc: dict) -> str:
    """``reference.md``."""
    r, p, s, e = doc["reference"], doc["provenance"], doc["settings"], doc["effort"]

    def f(v, nd=6):
        return "-" if v is None else (f"{v:.{nd}g}" if isinstance(v, float) else str(v))

    d = r["design"]
    every = p["assignments"] == p.get("assignments_in_space", 4 ** 3)
    pf = doc.get("problem_file")
    L = ["# Best-known optimum of the full design problem", "",
         *([f"**Problem file** `{pf['path']}` (sha256 `{pf['sha256'][:16]}`), not the default problem.", ""]
           if pf else []),
         f"**F_ref = {r['fitness']:.6f}** (exact model, feasible: {r['feasible']}), materials "
         f"{' / '.join(p['assignment_keys'])}, from start `{p['start']}`.", "",
         f"Method: {'every material assignment (' if every else ''}{p['assignments']} "
         f"assignment{'s' if p['assignments'] != 1 else ''}{')' if every else ' (a subset)'} x "
         f"{p['starts_per_assignment']} starts (the baseline's continuous genes + "
         f"{p['starts_per_assignment'] - 1} random points from seed {s['seed']}, the same for every assignment); "
         f"IPOPT ({s['hessian']} Hessian, tol {s['tol']:g}, max_iter {s['max_iter']}) on one parametric CasADi graph "
         f"per smoothing level (KS rho = {', '.join(f'{v:g}' for v in s['smoothing_levels'])}, each level "
         "warm-started from the previous); every stage re-evaluated with the exact model, infeasible designs "
         "discarded. See `mixopt/studies/reference.py`.", "",
         "## The design", "",
         markdown_table(["segment", "length mm", "outer diameter mm", "wall mm", "material"],
                        [[g["name"], f(g["length_mm"]), f(g["outer_diameter_mm"]), f(g["wall_thickness_mm"]),
                          g["material"]] for g in d["segments"]]), "",
         f"Joint range {f(d['joint_range_deg'])} deg. Objectives: " + ", ".join(
             f"{k} {f(v)}" for k, v in r["objectives"].items()) + ".", "",
         "Active constraints (g > -1e-4): " + (", ".join(k for k, v in r["constraints"].items() if v > -1e-4) or
                                               "none") + ".", "",
         "## Provenance", "",
         markdown_table(["field", "value"], [
             ["assignment", " / ".join(p["assignment_keys"])], ["start", p["start"]],
             ["solver status (best stage)", p["status"]], ["stage of the best design (KS rho)", f(p["stage_smooth"])],
             ["iterations (all stages of that start)", p["iterations"]],
             ["exact fitness", f(r["fitness"])], ["smooth fitness (that stage)", f(r["fitness_smooth"])],
             [f"starts within {p['starts_within']:g} of F_ref", f"{p['n_starts_within']} of {p['total_starts']} "
              f"({p['n_starts_within_same_assignment']} in the same assignment)"],
             ["assignments with a start within that", ", ".join(p["assignments_within"])],
             ["total solves (starts x stages)", p["total_solves"]], ["feasible starts", p["feasible_starts"]],
             ["wall time s (build / solves)", f"{p['wall_time_s']:.1f} ({p['build_time_s']:.1f} / "
                                              f"{p['solve_time_s']:.1f})"],
             ["s per solve", f(e["seconds_per_solve"], 3)],
         ]), "",
         "Stages of the reference's start:", "",
         markdown_table(["KS rho", "status", "iterations", "smooth F", "exact F", "feasible"],
                        [[f(t["smooth"]), t["status"], t["iterations"], f(t["fitness_smooth"]), f(t["fitness"]),
                          t["feasible"]] for t in p["stages"]]), "",
         "## Effort and why a better optimum is unlikely", "",
         f"- {p['total_starts']} starts, {e['iterations']['total']} IPOPT iterations in all (median "
         f"{f(e['iterations']['median_per_start'])} per start over all stages), {e['first_stage_converged']} first "
         f"stages converged (Solve_Succeeded).",
         "- Smoothing continuation raised the exact fitness of a start by median "
         f"{f(e['continuation_gain']['median'], 3)} (max {f(e['continuation_gain']['max'], 3)}); at the reference's "
         f"stage (KS rho = {f(p['stage_smooth'])}) its smooth and exact fitness differ by "
         f"{f(r['fitness'] - r['fitness_smooth'], 2)}.",
         f"- {p['n_starts_within']} starts reached within {p['starts_within']:g} of F_ref"
         f" ({p['n_starts_within_same_assignment']} of the {p['starts_per_assignment']} of its assignment).",
         ]
    lc = doc["local_check"]
    if lc.get("samples"):
        L.append(f"- Local check: {lc['samples']} random designs within +-{100 * lc['box_fraction_of_range']:g} % of "
                 f"each gene's range around the reference (exact model): {lc['feasible']} feasible, best "
                 f"{f(lc['best_feasible'])}, {lc['better_than_reference']} better than F_ref (best improvement "
                 f"{f(lc['best_improvement'], 3)}).")
    n_all = len(doc["per_assignment"])
    agree = sum(a["starts_within_1e-4_of_own_best"] == a["feasible_starts"] for a in doc["per_assignment"])
    n_space = p.get("assignments_in_space", 4 ** 3)  # documents before it was recorded: the default problem's
    if p["assignments"] == n_space:
        L.append("- Every material assignment was searched, so the categorical part is exhaustive; what remains is "
                 "local to the continuous genes of each assignment (a non-convex NLP, multi-started): in "
                 f"{agree} of the {n_all} assignments every start ended within 1e-4 of that assignment's best.")
    else:
        L.append(f"- Only {p['assignments']} of the {n_space} material assignments were searched (a quick run).")
    L += ["",
          "## Best per material assignment", "",
          markdown_table(["rank", "materials", "best F", "feasible starts", "within 1e-4 of own best", "best start"],
                         [[i + 1, " / ".join(a["keys"]), f(a["best_fitness"]), a["feasible_starts"],
                           a["starts_within_1e-4_of_own_best"], a["best_start"]]
                          for i, a in enumerate(doc["per_assignment"])]), ""]
    return "\n".join(L)


__all__ = ["DEFAULTS", "ParametricSolver", "QUICK", "QUICK_ASSIGNMENTS", "best_known_optimum", "load_reference",
           "local_check", "quick_assignments", "report"]


def figures_from_results(results_dir) -> list:
    """Rebuild ``reference.md`` from ``<results_dir>/reference.json`` (the study has no figure)."""
    d = Path(results_dir)
    src = d / "reference.json"
    if not src.exists():
        return []
    return [atomic_write(d / "reference.md", report(json.loads(src.read_text())))]
