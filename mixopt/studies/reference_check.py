"""Does the reference hold? Independent local solves, and every committed run, against F_ref.

A best-known optimum holds only while nothing beats it. :func:`check_reference` tries two ways:

* **independent local solves**: scipy's SLSQP on the exact model as a user would run it:
  ``problem.evaluate`` (the compiled evaluation, not the gradient model's CasADi graph), with
  forward-difference gradients over the continuous genes (one batch of ``n + 1`` designs per
  gradient), materials fixed, from the baseline's geometry, from the reference design itself
  and from random points, in the reference's assignment and the next best ones;
* **the committed studies**: every run of ``compare.json`` and ``league.json`` in a results
  folder (its final fitness, penalised, so an infeasible run cannot count).

Anything above ``F_ref (1 + tolerance)`` (:data:`TOLERANCE`, 1e-6 relative) beats the
reference: the check fails and says what, where and by how much. The study's contract is
:data:`STUDY`.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

from ..harness.contract import StudyContract

__all__ = ["FD_STEP", "STUDY", "TOLERANCE", "ReferenceBeaten", "beaten_by", "check_reference", "check_runs",
           "committed_runs", "figures_from_results", "slsqp_exact", "write_outputs"]

#: how far (relative) a solve or a run may exceed F_ref before the reference is beaten: the
#: solvers' own stopping tolerances are about 1e-8 in F, and a real better optimum is found by
#: far more (the KS reference this replaced was beaten by 5.6e-4)
TOLERANCE = 1e-6
#: forward-difference step in the scaled genes (each gene's range is 1)
FD_STEP = 1e-7


def beaten_by(fitness: float, f_ref: float, tolerance: float = TOLERANCE) -> float | None:
    """The relative margin by which ``fitness`` beats ``f_ref``, or None if it does not (beyond ``tolerance``)."""
    margin = (float(fitness) - f_ref) / abs(f_ref)
    return margin if np.isfinite(margin) and margin > tolerance else None


class ReferenceBeaten(ValueError):
    """A study's run beats F_ref by more than :data:`TOLERANCE`: the reference does not hold."""


def check_runs(finals: dict, f_ref: float, study: str, tolerance: float = TOLERANCE) -> None:
    """Raise :class:`ReferenceBeaten`, naming the best offender and its margin, if any final
    (penalised) fitness of ``finals`` (method -> values) beats ``f_ref`` beyond ``tolerance``."""
    worst = None
    for m, values in finals.items():
        for v in np.asarray(values, float):
            margin = beaten_by(float(v), f_ref, tolerance)
            if margin is not None and (worst is None or margin > worst[1]):
                worst = (m, margin, float(v))
    if worst is not None:
        raise ReferenceBeaten(f"{study}: a run of {worst[0]} reached F = {worst[2]:.9f}, {worst[1]:.2e} (relative) above "
                              f"F_ref = {f_ref:.9f}: the reference does not hold; recompute it (python -m "
                              "benchmarks.reference) before reading any gap")


def slsqp_exact(problem, x0, *, maxiter: int = 200, fd_step: float = FD_STEP) -> dict[str, Any]:
    """SLSQP from ``x0`` (a full gene vector; its materials are kept) on ``problem.evaluate``."""
    integ = np.asarray(problem.integrality, bool)
    xl, xu = np.asarray(problem.xl, float)[~integ], np.asarray(problem.xu, float)[~integ]
    base = np.asarray(x0, float).copy()
    n = len(xl)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}
    count = [0]

    def design(z):
        x = base.copy()
        x[~integ] = xl + np.clip(z, 0.0, 1.0) * (xu - xl)
        return x

    def at(z):
        key = np.asarray(z, float).tobytes()
        if key not in cache:
            Z = np.vstack([z, z + fd_step * np.eye(n)])
            ev = problem.evaluate(np.array([design(v) for v in Z]))
            count[0] += len(Z)
            f, g = np.asarray(ev.fitness_raw, float), np.atleast_2d(np.asarray(ev.constraints, float))
            cache.clear()  # SLSQP asks for one point's values and gradients at a time
            cache[key] = (f[0], g[0], (f[1:] - f[0]) / fd_step, ((g[1:] - g[0]) / fd_step).T)
        return cache[key]

    z0 = np.clip((base[~integ] - xl) / (xu - xl), 0.0, 1.0)
    t0 = time.perf_counter()
    res = minimize(lambda z: -at(z)[0], z0, jac=lambda z: -at(z)[2], method="SLSQP", bounds=[(0.0, 1.0)] * n,
                   constraints=[{"type": "ineq", "fun": lambda z: -at(z)[1], "jac": lambda z: -at(z)[3]}],
                   options={"maxiter": maxiter, "ftol": 1e-12})
    x = design(res.x)
    ev = problem.evaluate(x[None, :])
    return {"x": x.tolist(), "fitness": float(ev.fitness[0]), "feasible": bool(ev.feasible[0]),
            "max_constraint": float(np.max(ev.constraints[0])), "status": int(res.status), "message": str(res.message),
            "iterations": int(res.nit), "evaluations": count[0], "time_s": time.perf_counter() - t0}


def committed_runs(results_dir) -> list[dict[str, Any]]:
    """Every run of the committed studies in ``results_dir`` that records a final fitness."""
    out = []
    for name in ("compare.json", "league.json"):
        path = Path(results_dir) / name
        if not path.exists():
            continue
        doc = json.loads(path.read_text())
        for r in doc.get("runs", []):
            if isinstance(r.get("fitness"), int | float):
                out.append({"study": name, "method": r.get("method"), "seed": r.get("seed"),
                            "fitness": float(r["fitness"]), "feasible": r.get("feasible")})
    return out


def _starts(problem, ref: dict, assignment, n_random: int, rng) -> list[tuple[str, np.ndarray]]:
    integ = np.asarray(problem.integrality, bool)
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    baseline = np.asarray(problem.baseline_x, float).copy()
    baseline[integ] = assignment
    starts = [("baseline geometry", baseline)]
    x_ref = np.asarray(ref["reference"]["x"], float)
    if np.array_equal(np.rint(x_ref[integ]), np.asarray(assignment, float)):
        starts.append(("reference design", x_ref))
    for i in range(n_random):
        x = baseline.copy()
        x[~integ] = xl[~integ] + rng.random(int((~integ).sum())) * (xu - xl)[~integ]
        starts.append((f"random-{i + 1}", x))
    return starts


def check_reference(problem, ref: dict, *, results_dir=None, assignments: int = 3, random_starts: int = 4,
                    seed: int = 7, tolerance: float = TOLERANCE, progress=None) -> dict[str, Any]:
    """Run both checks of the module docstring against the reference document ``ref``.

    ``assignments``: how many of the best material assignments (by the reference's own
    per-assignment bests) get independent solves; ``random_starts``: random starts in each
    besides the baseline geometry (and the reference design, in its own assignment)."""
    say = progress or (lambda msg: None)
    f_ref = float(ref["reference"]["fitness"])
    ranked = [a["assignment"] for a in ref.get("per_assignment", []) if a.get("best_fitness") is not None]
    chosen = ranked[:max(1, int(assignments))] or [ref["provenance"]["assignment"]]
    rng = np.random.default_rng(seed)
    solves = []
    for mats in chosen:
        for name, x0 in _starts(problem, ref, mats, int(random_starts), rng):
            r = slsqp_exact(problem, x0)
            r.update({"assignment": list(mats), "start": name, "beats_by": beaten_by(r["fitness"], f_ref, tolerance)
                      if r["feasible"] else None})
            solves.append(r)
            say(f"SLSQP {'-'.join(map(str, mats))} from {name}: F {r['fitness']:.7f} "
                f"(feasible {r['feasible']}, {r['iterations']} iterations)")
    runs = committed_runs(results_dir) if results_dir is not None else []
    for r in runs:
        r["beats_by"] = beaten_by(r["fitness"], f_ref, tolerance)
    beaten = [{"what": f"SLSQP in {'-'.join(map(str, s['assignment']))} from {s['start']}", "fitness": s["fitness"],
               "beats_by": s["beats_by"], "x": s["x"]} for s in solves if s["beats_by"] is not None]
    beaten += [{"what": f"{r['study']} run of {r['method']} (seed {r['seed']})", "fitness": r["fitness"],
                "beats_by": r["beats_by"]} for r in runs if r["beats_by"] is not None]
    best = max((s for s in solves if s["feasible"]), key=lambda s: s["fitness"], default=None)
    return {"reference_fitness": f_ref, "tolerance": tolerance, "holds": not beaten, "beaten": beaten,
            "independent": {"method": "scipy SLSQP on problem.evaluate (exact model), forward differences "
                                      f"(step {FD_STEP:g} in the scaled genes), ftol 1e-12",
                            "solves": solves, "best_fitness": best["fitness"] if best else None,
                            "best_relative_to_reference": (best["fitness"] - f_ref) / abs(f_ref) if best else None},
            "committed_runs": {"checked": len(runs),
                               "best_fitness": max((r["fitness"] for r in runs), default=None)}}


def report(doc: dict) -> str:
    """``reference_check.md``."""
    ind, runs = doc["independent"], doc["committed_runs"]
    verdict = "**holds**" if doc["holds"] else "**is beaten**"
    L = ["# Does the reference hold?", "",
         f"F_ref = {doc['reference_fitness']:.9f} {verdict} (tolerance {doc['tolerance']:g} relative).", "",
         f"- Independent local solves ({ind['method']}): {len(ind['solves'])}, best "
         f"{ind['best_fitness']:.9f} ({ind['best_relative_to_reference']:+.2e} relative to F_ref)."
         if ind["best_fitness"] is not None else "- Independent local solves: none feasible.",
         f"- Committed runs checked: {runs['checked']}, best {runs['best_fitness']}.", ""]
    for b in doc["beaten"]:
        L.append(f"- BEATEN by {b['what']}: F {b['fitness']:.9f}, {b['beats_by']:.2e} above F_ref.")
    L += ["", "| assignment | start | F | feasible | iterations | evaluations |", "|---|---|---|---|---|---|"]
    L += [f"| {'-'.join(map(str, s['assignment']))} | {s['start']} | {s['fitness']:.9f} | {s['feasible']} | "
          f"{s['iterations']} | {s['evaluations']} |" for s in ind["solves"]]
    return "\n".join(L) + "\n"


STUDY = StudyContract(name="reference_check", title="Does the reference hold? (independent solves, committed runs)",
                      analysis=check_reference, report=report,
                      command="python3 tasks.py run check_reference", order=13)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
