"""Latin hypercube sample of the design space, in the form of the paper's Tables 2 and 3.

:func:`sampling_study` draws the sample (min, max, mean, std of every gene and metric beside the
paper's values) and the min-max normalisation the fitness uses; :func:`convergence_study` is the
time-sampling convergence study (metrics at 8..128 samples per cycle; the model uses the smallest
resolution whose metrics change by < 0.5 % when it is doubled). ``python3 tasks.py run sampling``
runs them. The study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..evaluation import Evaluator, default_config
from ..fitness.fitness import OBJECTIVES, Normalisation, default_settings
from ..fitness.provenance import model_fingerprint
from ..harness.contract import StudyContract
from ..harness.io import markdown_table
from ..problem import MixingArmProblem
from ..problem.normalisation import problem_fingerprint

__all__ = ["CONVERGENCE_METRICS", "PAPER_TABLE2", "PAPER_TABLE3", "STUDY", "convergence_study", "document",
           "figures_from_results", "report", "sample", "sampling_study", "stats", "write_outputs"]

PAPER_TABLE3 = {"length_mm": (820, 1460, 1135, 182), "outer_diameter_mm": (110, 245, 176, 31),
                "material_strength_mpa": (340, 815, 576, 129), "joint_range_deg": (25, 170, 102, 42)}
PAPER_TABLE2 = {"mass_kg": (610, 980, 742, 108), "stiffness_n_per_mm": (760, 1120, 927, 121),
                "efficiency_pct": (72, 89, 81, 5.6), "fitness": (0.66, 0.84, 0.76, 0.06)}
CONVERGENCE_METRICS = ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct", "energy_j",
                       "useful_work_j", "f1_hz", "min_safety_factor", "deflection_mm")


def sample(n: int, seed: int):
    problem = MixingArmProblem(normalisation=Normalisation(np.zeros(4), np.ones(4), np.zeros(4), np.ones(4), {}))
    X = problem.space.latin_hypercube(n, seed)
    metrics, constraints = problem.evaluate_metrics(X)
    return problem, X, metrics, constraints


def stats(v: np.ndarray) -> list[float]:
    v = v[np.isfinite(v)]
    return [float(v.min()), float(v.max()), float(v.mean()), float(v.std(ddof=1))]


def convergence_study(n_designs: int = 12, seed: int = 7, resolutions=(8, 16, 32, 64, 128)) -> dict:
    """Relative change of the metrics between successive time resolutions (interpreted model)."""
    base_problem = MixingArmProblem(normalisation=Normalisation(np.zeros(4), np.ones(4), np.zeros(4),
                                                                np.ones(4), {}))
    X = np.vstack([base_problem.baseline_x, base_problem.space.latin_hypercube(n_designs - 1, seed)])
    D = base_problem.space.to_evaluation(X)
    values = {}
    for N in resolutions:
        ev = Evaluator(default_config().replace(samples=N), base_problem.base, compiled=False)
        m, _ = ev.evaluate(D)
        values[N] = m[:, [ev.metric_names.index(k) for k in CONVERGENCE_METRICS]]
    rows = []
    for a, b in zip(resolutions[:-1], resolutions[1:]):
        rel = np.abs(values[b] - values[a]) / np.maximum(np.abs(values[b]), 1e-12)
        rows.append({"from": a, "to": b, "max_relative_change": float(rel.max()),
                     "per_metric_max": dict(zip(CONVERGENCE_METRICS, rel.max(0).tolist()))})
    chosen = next((r["from"] for r in rows if r["max_relative_change"] < 0.005), None)
    return {"designs": n_designs, "resolutions": list(resolutions), "steps": rows,
            "smallest_converged_samples": chosen, "model_samples": default_config().samples}


def sampling_study(n: int, seed: int, *, convergence: bool = False) -> tuple[dict[str, Any], Normalisation]:
    """``(the document's body, the sample's normalisation)`` of an ``n``-design sample drawn
    from ``seed``; ``convergence``: with :func:`convergence_study` under ``convergence``."""
    t0 = time.perf_counter()
    problem, X, metrics, constraints = sample(n, seed)
    dt = time.perf_counter() - t0
    names = problem.evaluator.metric_names
    objectives = metrics[:, [names.index(k) for k in OBJECTIVES]]
    # the problem it belongs to: MixingArmProblem refuses it for any other (other arm, space, model)
    norm = Normalisation.from_sample(objectives, {"samples": n, "seed": seed, "model": model_fingerprint(),
                                                 "problem": problem_fingerprint(problem),
                                                 "method": "scipy.stats.qmc.LatinHypercube"})
    full = MixingArmProblem(normalisation=norm)
    ev = full.evaluate(X)
    base = full.evaluate(full.baseline_x[None])
    S = problem.space.n_seg
    genes = {}
    for k in ("length_mm", "outer_diameter_mm", "wall_thickness_mm"):
        genes[k] = stats(np.concatenate([X[:, problem.var_names.index(f"{k}_{s}")] for s in range(S)]))
    genes["joint_range_deg"] = stats(X[:, problem.var_names.index("joint_range_deg")])
    yields = np.array([m.yield_strength_mpa for m in problem.space.catalogue])
    mat_idx = X[:, problem.space.integrality].astype(int)
    genes["material_strength_mpa"] = stats(yields[mat_idx].ravel())
    mets = {k: stats(metrics[:, names.index(k)]) for k in names}
    mets["fitness"] = stats(ev.fitness_raw)
    out: dict[str, Any] = {"samples": n, "seed": seed, "model": model_fingerprint(), "seconds": dt,
                           "feasible_fraction": float(ev.feasible.mean()), "genes": genes, "metrics": mets,
                           "paper_table3": PAPER_TABLE3, "paper_table2": PAPER_TABLE2, "baseline": base.row(0),
                           "normalisation": norm.to_json()}
    if convergence:
        out["convergence"] = convergence_study()
    return out, norm


def document(body: dict) -> dict:
    """The study document: the header (sample size and seed; a quick study is a smaller sample
    than the problem file's) and the body (:func:`sampling_study`)."""
    settings = {"samples": body["samples"], "seed": body["seed"], "convergence": "convergence" in body}
    return STUDY.with_header(body, settings=settings, quick=body["samples"] < default_settings().samples)


def report(doc: dict) -> str:
    """``sampling.md``."""
    n, seed, genes, mets = doc["samples"], doc["seed"], doc["genes"], doc["metrics"]

    def paper(tab, k):
        return [*tab[k]] if k in tab else ["", "", "", ""]

    rows3 = [[k, *v, *paper(PAPER_TABLE3, k)] for k, v in genes.items()]
    rows2 = [[k, *mets[k], *paper(PAPER_TABLE2, k)] for k in (*OBJECTIVES, "fitness", "energy_j", "f1_hz",
                                                               "min_safety_factor", "deflection_mm")]
    hdr = ["quantity", "min", "max", "mean", "std", "paper min", "paper max", "paper mean", "paper std"]
    md = [f"# Latin hypercube sample of the design space ({n} designs, seed {seed})", "",
          f"Model fingerprint `{doc['model']}`; {doc['seconds']:.2f} s to evaluate; "
          f"{100 * doc['feasible_fraction']:.1f} % of the sample is feasible.", "",
          "## Genes (form of the paper's Table 3)", "", markdown_table(hdr, rows3), "",
          "Material strength is the yield strength of the sampled material gene (Table 1).", "",
          "## Metrics (form of the paper's Table 2)", "", markdown_table(hdr, rows2), "",
          "Fitness here is the raw weighted sum F under this sample's own min-max normalisation.", ""]
    if "convergence" in doc:
        conv = doc["convergence"]
        md += ["## Time-sampling convergence", "",
               markdown_table(["samples", "doubled to", "max relative change"],
                              [[r["from"], r["to"], r["max_relative_change"]] for r in conv["steps"]]), "",
               f"Smallest resolution whose metrics change by < 0.5 % when doubled: "
               f"{conv['smallest_converged_samples']} (the model uses {conv['model_samples']}).", ""]
    return "\n".join(md)


STUDY = StudyContract(name="sampling", title="Latin hypercube sample of the design space (Tables 2-3)",
                      analysis=sampling_study, report=report, order=74, indent=2)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
