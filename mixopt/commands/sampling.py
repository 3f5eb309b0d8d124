"""Latin hypercube sample of the design space: ``python -m benchmarks.sampling``.

Writes ``results/sampling.{json,md}`` in the form of the paper's Tables 2 and 3 (min, max,
mean, std of every gene and metric, beside the paper's values), and with
``--write-normalisation`` the min-max normalisation the fitness uses
(``mixopt/fitness/data/normalisation.json``). ``--convergence`` also runs the
time-sampling convergence study (metrics at 8..128 samples per cycle; the model uses the
smallest resolution whose metrics change by < 0.5 % when it is doubled).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from mixopt.commands.common import RESULTS, atomic_write, check_out, markdown_table, write_json
from mixopt.evaluation import Evaluator, default_config
from mixopt.fitness.fitness import OBJECTIVES, Normalisation, default_settings, stored_normalisation_path
from mixopt.fitness.provenance import model_fingerprint
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.problem.normalisation import cache_path, problem_fingerprint
from mixopt.problem.problem import default_fingerprint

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


def problem_sample(path: str) -> int:
    """Make sure a problem's normalisation sample exists (computed once, cached outside the
    package, keyed by the problem's fingerprint) and print where it is."""
    try:
        problem = load_problem(path)
        fp = problem.fingerprint()
        t0 = time.perf_counter()
        norm = problem.normalisation
    except (ValueError, OSError) as e:
        print(f"sampling: error: {e}", file=sys.stderr)
        return 2
    where = "shipped with the package" if fp == default_fingerprint() else str(cache_path(fp))
    print(f"problem {problem.spec.name!r} (fingerprint {fp}): {problem.settings.samples} designs, "
          f"{time.perf_counter() - t0:.1f} s; sample {where}")
    print(markdown_table(["objective", "min", "max"], [[k, lo, hi] for k, lo, hi in
                                                        zip(norm.objectives, norm.minimum, norm.maximum)]))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt sampling", description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=None, help="sample size (default: the problem file's)")
    ap.add_argument("--seed", type=int, default=None, help="seed (default: the problem file's)")
    ap.add_argument("--write-normalisation", action="store_true", help="store the sample's min/max for the fitness")
    ap.add_argument("--convergence", action="store_true", help="also run the time-sampling convergence study")
    ap.add_argument("--envelope-convergence", action="store_true",
                    help="also run the envelope-grid convergence study (results/envelope_convergence.md)")
    ap.add_argument("--out", default=str(RESULTS), help="output folder (default: results/)")
    ap.add_argument("--problem", default=None,
                    help="a problem file: compute (or check) its normalisation sample in the user cache and stop")
    args = ap.parse_args(argv)
    if args.problem is not None:
        return problem_sample(args.problem)
    settings = default_settings()
    n = settings.samples if args.samples is None else args.samples
    seed = settings.seed if args.seed is None else args.seed
    err = None
    if n < 2:
        err = f"--samples must be >= 2, got {n}"
    elif seed < 0:
        err = f"--seed must be >= 0, got {seed}"
    elif args.write_normalisation and (n, seed) != (settings.samples, settings.seed):
        # the shipped sample is the default problem's, keyed by its fingerprint (which holds its
        # problem file's sample size and seed): another sample would be stored under a false key
        err = (f"--write-normalisation stores the default problem's sample: its size and seed are the problem "
               f"file's ({settings.samples}, {settings.seed}), got ({n}, {seed})")
    else:
        err = check_out(args.out)
    if err:
        print(f"sampling: error: {err}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    problem, X, metrics, constraints = sample(n, seed)
    dt = time.perf_counter() - t0
    names = problem.evaluator.metric_names
    objectives = metrics[:, [names.index(k) for k in OBJECTIVES]]
    # the problem it belongs to: MixingArmProblem refuses it for any other (other arm, space, model)
    norm = Normalisation.from_sample(objectives, {"samples": n, "seed": seed, "model": model_fingerprint(),
                                                 "problem": problem_fingerprint(problem),
                                                 "method": "scipy.stats.qmc.LatinHypercube"})
    if args.write_normalisation:
        write_json(stored_normalisation_path(), norm.to_json())
        print(f"wrote {stored_normalisation_path()}")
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
    feasible = float(ev.feasible.mean())
    out: dict[str, Any] = {"samples": n, "seed": seed, "model": model_fingerprint(), "seconds": dt, "feasible_fraction": feasible,
           "genes": genes, "metrics": mets, "paper_table3": PAPER_TABLE3, "paper_table2": PAPER_TABLE2,
           "baseline": base.row(0), "normalisation": norm.to_json()}
    if args.convergence:
        out["convergence"] = convergence_study()
    write_json(f"{args.out}/sampling.json", out)

    def paper(tab, k):
        return [*tab[k]] if k in tab else ["", "", "", ""]

    rows3 = [[k, *v, *paper(PAPER_TABLE3, k)] for k, v in genes.items()]
    rows2 = [[k, *mets[k], *paper(PAPER_TABLE2, k)] for k in (*OBJECTIVES, "fitness", "energy_j", "f1_hz",
                                                               "min_safety_factor", "deflection_mm")]
    hdr = ["quantity", "min", "max", "mean", "std", "paper min", "paper max", "paper mean", "paper std"]
    md = [f"# Latin hypercube sample of the design space ({n} designs, seed {seed})", "",
          f"Model fingerprint `{model_fingerprint()}`; {dt:.2f} s to evaluate; "
          f"{100 * feasible:.1f} % of the sample is feasible.", "",
          "## Genes (form of the paper's Table 3)", "", markdown_table(hdr, rows3), "",
          "Material strength is the yield strength of the sampled material gene (Table 1).", "",
          "## Metrics (form of the paper's Table 2)", "", markdown_table(hdr, rows2), "",
          "Fitness here is the raw weighted sum F under this sample's own min-max normalisation.", ""]
    if args.convergence:
        conv = out["convergence"]
        md += ["## Time-sampling convergence", "",
               markdown_table(["samples", "doubled to", "max relative change"],
                              [[r["from"], r["to"], r["max_relative_change"]] for r in conv["steps"]]), "",
               f"Smallest resolution whose metrics change by < 0.5 % when doubled: "
               f"{conv['smallest_converged_samples']} (the model uses {conv['model_samples']}).", ""]
    atomic_write(f"{args.out}/sampling.md", "\n".join(md))
    if args.envelope_convergence:
        conv = envelope_convergence_study()
        write_json(f"{args.out}/envelope_convergence.json", conv)
        hdr = ["grid points per axis", "doubled to", "max relative change", *ENVELOPE_METRICS, "tip height change mm"]
        rows = [[r["from"], r["to"], r["max_relative_change"], *r["per_metric_max"].values(),
                 r["tip_height_change_mm"]] for r in conv["steps"]]
        emd = ["# Envelope-grid convergence", "",
               f"{conv['designs']} designs (the baseline and a Latin hypercube sample); the load and boom-angle axes of "
               "the working envelope are sampled with the same number of points, and the intervals double at each "
               "step. Drives are sized over each grid; means use Simpson (odd) or trapezoid (even) weights; worst "
               "cases are over the grid. Relative change of each envelope metric; tip height as an absolute change.",
               "", markdown_table(hdr, rows), "",
               f"Smallest grid whose metrics change by < 0.5 % when doubled: {conv['smallest_converged_points']} points "
               f"per axis (the model uses {conv['model_points']['load']} loads x {conv['model_points']['angle']} "
               "boom angles).", ""]
        atomic_write(f"{args.out}/envelope_convergence.md", "\n".join(emd))
        print("\n".join(emd))
    print("\n".join(md))
    return 0


if __name__ == "__main__":
    sys.exit(main())
