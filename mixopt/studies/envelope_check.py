"""Do the optimised designs serve the whole working envelope? ``python3 tasks.py run envelope_check``.

The baseline, the best run of every method in the committed comparison (``compare.json``) and
league (``league.json``) and the best-known optimum (``reference.json``), each evaluated as
built (drives sized over the envelope) on a grid ``density`` times denser than the
optimisation grid on both axes, every constraint at every condition. The study's contract is
:data:`STUDY`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import markdown_table
from ..spec.problem import default_problem_path

__all__ = ["STUDY", "check_envelope", "designs", "figures_from_results", "report", "write_outputs"]


def designs(results: Path, problem) -> list[tuple[str, str, np.ndarray]]:
    """``(name, source, x)`` of the baseline, each method's best run and the F_ref design."""
    base = "the shipped reference arm" if problem.spec.source == str(default_problem_path()) else "the problem's base arm"
    out = [("baseline", base, problem.baseline_x)]
    for fname in ("compare.json", "league.json"):
        p = Path(results) / fname
        if not p.is_file():
            continue
        doc = json.loads(p.read_text())
        runs = [r for r in doc.get("runs", []) if "x" in r and "fitness" in r]
        for m in sorted({r["method"] for r in runs}):
            best = max((r for r in runs if r["method"] == m), key=lambda r: r["fitness"])
            out.append((f"{m} ({fname.split('.')[0]})", f"best run of {fname}: fitness {best['fitness']:.4f}",
                        np.asarray(best["x"], float)))
    p = Path(results) / "reference.json"
    if p.is_file():
        ref = json.loads(p.read_text())["reference"]
        out.append(("F_ref", f"reference.json: fitness {ref['fitness']:.4f}", np.asarray(ref["x"], float)))
    return out


def check_envelope(problem, results: Path, *, density: int) -> dict[str, Any]:
    """The check of every design of :func:`designs` (the document's body)."""
    env = problem.envelope
    cases = designs(results, problem)
    checks = problem.envelope_check(np.vstack([x for _, _, x in cases]), density=density)
    return {"density": density, "optimisation_grid": {"angles": env.shape[0], "loads": env.shape[1]},
            "envelope": {"boom_angle_deg": [float(np.degrees(a)) for a in (env.angles_rad[0], env.angles_rad[-1])],
                         "mixing_resistance_n": list(env.load_range_n)},
            "designs": [{"name": name, "source": source, "x": x.tolist(), **c} for (name, source, x), c in
                        zip(cases, checks)]}


def report(doc: dict) -> str:
    """``envelope_check.md``."""
    rows = [[d["name"], "yes" if d["feasible"] else "NO", d["conditions"], len(d["failing"]), d["worst_constraint"],
             f"{d['worst_value']:.4g}", f"{d['worst_at']['boom_angle_deg']:.2f} deg, "
                                        f"{d['worst_at']['mixing_resistance_n']:.0f} N"] for d in doc["designs"]]
    fine = doc["designs"][0]
    md = ["# Every design against the whole working envelope", "",
          f"Each design as built (drives sized over the envelope) on a grid {doc['density']}x denser than the "
          f"optimisation grid per axis: {len(fine['angles_deg'])} boom angles "
          f"{fine['angles_deg'][0]:.2f}-{fine['angles_deg'][-1]:.2f} deg x {len(fine['loads_n'])} mean mixing "
          f"resistances {fine['loads_n'][0]:.0f}-{fine['loads_n'][-1]:.0f} N = {fine['conditions']} conditions; "
          "every constraint at every condition (`<= 0` met). Made by `python3 tasks.py run envelope_check` from "
          "the committed compare.json, league.json and reference.json.", "",
          markdown_table(["design", "serves the envelope", "conditions", "failing", "worst constraint", "value",
                          "at"], rows), ""]
    if doc.get("problem_file"):  # another problem's check says which, as its studies do
        md[2:2] = [f"**Problem file** `{doc['problem_file']['path']}` (sha256 `{doc['problem_file']['sha256'][:16]}`), "
                   "not the default problem.", ""]
    return "\n".join(md)


STUDY = StudyContract(name="envelope_check", title="Every design against the whole working envelope",
                      analysis=check_envelope, report=report, order=14, indent=2)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
