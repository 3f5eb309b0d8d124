"""Envelope-grid convergence: how the envelope metrics change as the condition grid doubles.

``python3 tasks.py run sampling --envelope-convergence`` runs :func:`envelope_convergence_study`
and writes ``envelope_convergence.json`` and ``.md``. The study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import numpy as np

from ..evaluation import Evaluator, default_config
from ..fitness.fitness import Normalisation
from ..harness.contract import StudyContract
from ..harness.io import markdown_table
from ..problem import MixingArmProblem
from .sampling import CONVERGENCE_METRICS

__all__ = ["ENVELOPE_METRICS", "STUDY", "document", "envelope_convergence_study", "figures_from_results", "report",
           "write_outputs"]

ENVELOPE_METRICS = CONVERGENCE_METRICS + ("reach_m", "worst_direction_stiffness_n_per_mm")


def envelope_convergence_study(n_designs: int = 12, seed: int = 7, points=(2, 3, 5, 9)) -> dict:
    """Change of the envelope metrics as the condition grid doubles (interpreted model).

    Each step doubles the intervals per axis (2 -> 3 -> 5 -> 9 points on both the load and the
    boom-angle axis); the drives are sized over each grid and the metrics aggregated over it
    (means by Simpson/trapezoid weights, worst cases over the grid). Relative change per metric;
    the tip height (near 0 m) by its absolute change in mm.
    """
    base_problem = MixingArmProblem(normalisation=Normalisation(np.zeros(4), np.ones(4), np.zeros(4),
                                                                np.ones(4), {}))
    X = np.vstack([base_problem.baseline_x, base_problem.space.latin_hypercube(n_designs - 1, seed)])
    D = base_problem.space.to_evaluation(X)
    ev = Evaluator(default_config(), base_problem.base, compiled=False)
    values, tips = {}, {}
    for k in points:
        m, _ = ev.evaluate(D, envelope=ev.config.envelope(load_points=k, angle_points=k))
        values[k] = m[:, [ev.metric_names.index(n) for n in ENVELOPE_METRICS]]
        tips[k] = m[:, ev.metric_names.index("tip_height_m")]
    rows = []
    for a, b in zip(points[:-1], points[1:]):
        rel = np.abs(values[b] - values[a]) / np.maximum(np.abs(values[b]), 1e-12)
        rows.append({"from": a, "to": b, "max_relative_change": float(rel.max()),
                     "per_metric_max": dict(zip(ENVELOPE_METRICS, rel.max(0).tolist())),
                     "tip_height_change_mm": float(1e3 * np.abs(tips[b] - tips[a]).max())})
    chosen = next((r["from"] for r in rows if r["max_relative_change"] < 0.005), None)
    cfg = default_config()
    return {"designs": n_designs, "points": list(points), "steps": rows, "smallest_converged_points": chosen,
            "model_points": {"load": cfg.envelope_load_points, "angle": cfg.envelope_angle_points}}


def document(body: dict) -> dict:
    """The study document: the header (designs and grids) and the body (:func:`envelope_convergence_study`)."""
    return STUDY.with_header(body, settings={"designs": body["designs"], "points": body["points"]}, quick=False)


def report(doc: dict) -> str:
    """``envelope_convergence.md``."""
    hdr = ["grid points per axis", "doubled to", "max relative change", *ENVELOPE_METRICS, "tip height change mm"]
    rows = [[r["from"], r["to"], r["max_relative_change"], *r["per_metric_max"].values(),
             r["tip_height_change_mm"]] for r in doc["steps"]]
    emd = ["# Envelope-grid convergence", "",
           f"{doc['designs']} designs (the baseline and a Latin hypercube sample); the load and boom-angle axes of "
           "the working envelope are sampled with the same number of points, and the intervals double at each "
           "step. Drives are sized over each grid; means use Simpson (odd) or trapezoid (even) weights; worst "
           "cases are over the grid. Relative change of each envelope metric; tip height as an absolute change.",
           "", markdown_table(hdr, rows), "",
           f"Smallest grid whose metrics change by < 0.5 % when doubled: {doc['smallest_converged_points']} points "
           f"per axis (the model uses {doc['model_points']['load']} loads x {doc['model_points']['angle']} "
           "boom angles).", ""]
    return "\n".join(emd)


STUDY = StudyContract(name="envelope_convergence", title="Envelope-grid convergence",
                      analysis=envelope_convergence_study, report=report,
                      command="python3 tasks.py run sampling --envelope-convergence", order=75, indent=2)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
