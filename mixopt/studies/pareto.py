"""Pareto trade-offs of the four objectives: NSGA-II fronts, merged, against the GA's optimum.

``build_study`` makes a few NSGA-II runs (seeds from one study seed, the default budget:
population 100 x 150 generations); each run's record carries its feasible non-dominated
front (designs and raw objectives) and its hypervolume. ``analyse`` merges the fronts into
one non-dominated set (duplicates removed), computes its hypervolume in the same space and
against the same fixed reference point as :mod:`mixopt.optimisers.nsga2` (``1 - normalised
score`` per objective, reference 1.1), scores every front design with the AHP weights, and
places the GA's weighted-sum optimum (the best GA run of ``compare.json``) and the baseline
against the front: how many front designs dominate each, and how the best front design
under the AHP weights compares with the GA's. The study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import spearmanr

from ..fitness.fitness import OBJECTIVES, SENSES
from ..harness.contract import StudyContract
from ..harness.io import fmt as _fmt
from ..harness.io import markdown_table, timing_sentence
from ..harness.plotting import DPI, LABELS, pyplot
from ..harness.records import ok
from ..harness.runner import Study, Task, task_seed
from ..optimisers.base import DEFAULT_BUDGET
from ..optimisers.nsga2 import NORMALISED_REFERENCE, hypervolume, nondominated
from ..problem import MixingArmProblem
from .problem_file import problem_setting, problem_task

DEFAULT_SEEDS = 4
UNITS = {"mass_kg": "kg", "stiffness_n_per_mm": "N/mm", "strength_margin_mpa": "MPa", "efficiency_pct": "%"}


def build_study(root: str | Path, *, seeds: int = DEFAULT_SEEDS, budget: int = DEFAULT_BUDGET, seed: int = 2024,
                options: dict | None = None, problem_file: str | Path | None = None) -> Study:
    """The NSGA-II runs; ``problem_file``: a problem file instead of the default problem (a
    setting: :func:`mixopt.studies.problem_file.problem_setting`)."""
    options = dict(options or {})
    settings = {"study": "pareto", "method": "nsga2", "seeds": int(seeds), "budget": int(budget), "seed": int(seed),
                "options": options}
    if problem_file is not None:
        settings["problem_file"] = problem_setting(problem_file)
    problem, factory = problem_task(problem_file)
    tasks = [Task("nsga2", r, task_seed(seed, "nsga2", r), budget, options, problem) for r in range(seeds)]
    return Study(root, settings, tasks, factory)


# -- geometry of fronts -------------------------------------------------------------------------
def oriented(objectives, senses=SENSES) -> np.ndarray:
    """Objectives turned so that larger is better in every column (``senses``: +1 larger is
    better, -1 smaller; default the default problem's, where mass is negated)."""
    return np.asarray(objectives, float) * np.asarray(senses, float)


def dominated_by(point, front, senses=SENSES) -> int:
    """Number of rows of ``front`` (raw objectives) that Pareto-dominate ``point``."""
    if len(front) == 0:
        return 0
    p, f = oriented(point, senses), oriented(front, senses)
    return int(np.sum(np.all(f >= p, axis=1) & np.any(f > p, axis=1)))


def front_hypervolume(objectives, norm) -> float:
    """Hypervolume as NSGA-II reports it: in ``1 - score`` space against 1.1 per objective."""
    O = np.asarray(objectives, float)
    if len(O) == 0:
        return 0.0
    return hypervolume(1.0 - norm.scores(O), np.full(O.shape[1], NORMALISED_REFERENCE))


def merge_fronts(fronts: list[tuple[np.ndarray, np.ndarray]], senses=SENSES) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge ``(X, objectives)`` fronts into one non-dominated set; returns ``(X, O, origin)``
    with ``origin`` the index of the front each kept design came from (first one for duplicates)."""
    parts = [(np.asarray(X, float), np.asarray(O, float), k) for k, (X, O) in enumerate(fronts) if len(X)]
    if not parts:
        return np.zeros((0, 0)), np.zeros((0, len(senses))), np.zeros(0, int)
    X = np.vstack([p[0] for p in parts])
    O = np.vstack([p[1] for p in parts])
    origin = np.concatenate([np.full(len(p[0]), p[2]) for p in parts])
    _, first = np.unique(np.round(O, 9), axis=0, return_index=True)  # same objectives: one design
    first = np.sort(first)
    X, O, origin = X[first], O[first], origin[first]
    keep = nondominated(oriented(O, senses))
    order = np.argsort(O[keep, 0], kind="stable")  # by the first objective (mass), for readable tables
    keep = keep[order]
    return X[keep], O[keep], origin[keep]


# -- the GA's optimum ---------------------------------------------------------------------------
def ga_optimum(compare_path: str | Path, objectives=OBJECTIVES) -> dict | None:
    """The best GA run of a ``compare.json`` (highest penalised fitness), or None."""
    p = Path(compare_path)
    if not p.exists():
        return None
    doc = json.loads(p.read_text())
    ga = [r for r in doc.get("runs", []) if r.get("method") == "ga" and ok(r)]
    if not ga:
        return None
    r = max(ga, key=lambda r: r["fitness"])
    return {"source": str(p.name), "compare_code_version": doc.get("code_version"), "run": r["task"]["run"],
            "seed": r["task"]["seed"], "x": r["x"], "fitness_stored": r["fitness"],
            "objectives_stored": [r.get("objectives", {}).get(k) for k in objectives], "runs": len(ga)}


def _point(problem, x) -> dict:
    ev = problem.evaluate(np.asarray(x, float)[None, :])
    return {"x": [float(v) for v in x], "objectives": [float(v) for v in ev.objectives[0]],
            "fitness": float(ev.fitness[0]), "feasible": bool(ev.feasible[0])}


# -- analysis -----------------------------------------------------------------------------------
def analyse(records: list[dict], settings: dict, problem: MixingArmProblem, ga: dict | None) -> dict:
    norm, w = problem.normalisation, problem.weights
    names, senses = problem.objective_names, problem.objective_senses
    finished = sorted((r for r in records if ok(r) and "extra" in r), key=lambda r: r["task"]["run"])
    per_seed, fronts = [], []
    for r in finished:
        X = np.asarray(r["extra"]["front_X"], float)
        O = np.asarray(r["extra"]["front_objectives"], float)
        fronts.append((X, O))
        per_seed.append({"run": r["task"]["run"], "seed": r["task"]["seed"], "front_size": len(X),
                         "hypervolume": r["extra"]["hypervolume"], "hypervolume_recomputed": front_hypervolume(O, norm),
                         "best_fitness_on_front": float(np.max(norm.scores(O) @ w)) if len(O) else None,
                         "nfev": r["nfev"], "wall_time_s": r["wall_time_s"]})
    X, O, origin = merge_fronts(fronts, senses)
    F = norm.scores(O) @ w if len(O) else np.zeros(0)
    runs = [r["task"]["run"] for r in finished]
    merged = {"size": len(O), "hypervolume": front_hypervolume(O, norm), "X": X.tolist(), "objectives": O.tolist(),
              "scores": norm.scores(O).tolist() if len(O) else [], "fitness": F.tolist(),
              "origin_run": [int(runs[k]) for k in origin],
              "from_each_run": {str(r): int(np.sum(origin == k)) for k, r in enumerate(runs)},
              "ranges": {k: [float(O[:, i].min()), float(O[:, i].max())] for i, k in enumerate(names)}
              if len(O) else {}}
    if len(O) >= 3:
        rho = spearmanr(O).statistic
        merged["spearman"] = {f"{a}|{b}": float(rho[i, j]) for i, a in enumerate(names)
                              for j, b in enumerate(names) if i < j}
        best_of = np.argmax(oriented(O, senses), axis=0)
        merged["extremes"] = {k: {"index": int(best_of[i]), "objectives": O[int(best_of[i])].tolist(),
                                  "fitness": float(F[int(best_of[i])])}
                              for i, k in enumerate(names)}
    best = int(np.argmax(F)) if len(F) else None
    base = _point(problem, problem.baseline_x)
    base["dominated_by"] = dominated_by(base["objectives"], O, senses)
    ga_doc = None
    if ga is not None:
        pt = _point(problem, ga["x"])
        ga_doc = {**ga, **pt, "dominated_by": dominated_by(pt["objectives"], O, senses),
                  "reevaluation_matches": bool(np.isclose(pt["fitness"], ga["fitness_stored"], rtol=0, atol=1e-9)),
                  "hypervolume_alone": front_hypervolume([pt["objectives"]], norm)}
    out: dict[str, Any] = {"settings": settings, "objectives": list(names), "senses": list(senses),
           "units": {k: UNITS.get(k, "") for k in names},
           "weights": [float(v) for v in w],
           "normalisation": {"min": norm.minimum.tolist(), "max": norm.maximum.tolist()},
           "hv": {"space": "1 - normalised score", "reference": [NORMALISED_REFERENCE] * len(names)},
           "per_seed": per_seed, "failed": len(records) - len(finished), "merged": merged, "baseline": base,
           "ga_optimum": ga_doc,
           "best_on_front": None if best is None else {"index": best, "objectives": O[best].tolist(),
                                                        "fitness": float(F[best]), "x": X[best].tolist(),
                                                        "origin_run": merged["origin_run"][best]}}
    if ga_doc is not None and best is not None:
        out["best_on_front"]["fitness_minus_ga"] = float(F[best] - ga_doc["fitness"])
        out["best_on_front"]["front_designs_above_ga"] = int(np.sum(F > ga_doc["fitness"]))
    return out


# -- outputs ------------------------------------------------------------------------------------
def figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = pyplot()
    from matplotlib.ticker import MaxNLocator  # lazy with pyplot (start-up cost)

    names = doc["objectives"]
    O = np.asarray(doc["merged"]["objectives"], float).reshape(-1, len(names))
    F = np.asarray(doc["merged"]["fitness"], float)
    base = np.asarray(doc["baseline"]["objectives"], float)
    ga = doc.get("ga_optimum")
    ga_o = None if ga is None else np.asarray(ga["objectives"], float)
    best = doc.get("best_on_front")
    n = len(names)
    # a corner plot: each pair once (lower triangle), the distribution of each objective on
    # the diagonal; the empty upper triangle holds the legend and the colour bar
    fig, axes = plt.subplots(n, n, figsize=(10.5, 10))
    sc = None
    for i in range(n):  # row: y objective
        for j in range(n):  # column: x objective
            ax = axes[i, j]
            if j > i:
                ax.axis("off")
                continue
            if i == j:
                if len(O):
                    ax.hist(O[:, j], bins=20, color="#9467bd", alpha=0.7)
                ax.axvline(base[j], color="black", linestyle="--", linewidth=1)
                if ga_o is not None:
                    ax.axvline(ga_o[j], color="red", linewidth=1.2)
                ax.yaxis.tick_right()
                ax.yaxis.set_label_position("right")
                ax.set_ylabel("designs per bin", fontsize=7)
                ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            else:
                if len(O):
                    sc = ax.scatter(O[:, j], O[:, i], c=F, cmap="viridis", s=10, linewidths=0)
                if best is not None:
                    ax.scatter(best["objectives"][j], best["objectives"][i], marker="D", s=40, facecolor="none",
                               edgecolor="#ff7f0e", linewidths=1.4, zorder=4)
                ax.scatter(base[j], base[i], marker="X", s=70, color="black", zorder=5)
                if ga_o is not None:
                    ax.scatter(ga_o[j], ga_o[i], marker="*", s=150, color="red", edgecolor="white", linewidths=0.6,
                               zorder=6)
                if j == 0:
                    ax.set_ylabel(LABELS.get(names[i], names[i]), fontsize=9)
                else:
                    ax.set_yticklabels([])
            ax.tick_params(labelsize=7)
            if i == n - 1:
                ax.set_xlabel(LABELS.get(names[j], names[j]), fontsize=9)
            else:
                ax.set_xticklabels([])
            ax.grid(alpha=0.25)
    for j in range(n):  # one x range per column, one y range per row
        col = [axes[i, j] for i in range(j, n)]
        lo, hi = min(a.get_xlim()[0] for a in col), max(a.get_xlim()[1] for a in col)
        for a in col:
            a.set_xlim(lo, hi)
    for i in range(1, n):
        row = [axes[i, j] for j in range(i)]
        lo, hi = min(a.get_ylim()[0] for a in row), max(a.get_ylim()[1] for a in row)
        for a in row:
            a.set_ylim(lo, hi)
    from matplotlib.lines import Line2D  # lazy with pyplot (start-up cost)

    handles = [Line2D([], [], marker="o", linestyle="none", color="#3b528b", markersize=5,
                      label=f"merged NSGA-II front ({len(O)} designs)"),
               Line2D([], [], marker="X", linestyle="none", color="black", markersize=8,
                      label="baseline (dashed on the histograms)"),
               Line2D([], [], marker="D", linestyle="none", markerfacecolor="none", markeredgecolor="#ff7f0e",
                      markersize=6, label="front design best under the AHP weights")]
    if ga_o is not None:
        handles.append(Line2D([], [], marker="*", linestyle="none", color="red", markersize=11,
                              label="GA weighted-sum optimum, best run of\n"
                                    "the comparison (red line on the histograms)"))
    fig.suptitle(f"Pareto front of the four objectives: {len(doc['per_seed'])} NSGA-II runs merged, "
                 f"hypervolume {doc['merged']['hypervolume']:.4f}", fontsize=11)
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    fig.legend(handles=handles, loc="upper right", fontsize=9, frameon=False, bbox_to_anchor=(0.98, 0.93))
    if sc is not None:
        cax = fig.add_axes((0.62, 0.62, 0.3, 0.018))
        cb = fig.colorbar(sc, cax=cax, orientation="horizontal")
        cb.set_label("fitness F under the AHP weights (-)", fontsize=9)
        cb.ax.tick_params(labelsize=7)
    paths = [out_dir / "pareto_scatter.png"]
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths


def objectives_sentence(names, senses) -> str:
    """The objectives in words: the default problem's as the paper names them, others by metric."""
    if tuple(names) == tuple(OBJECTIVES) and tuple(senses) == tuple(SENSES):
        return "mass (minimised), stiffness, strength margin and energy efficiency (maximised)"
    return ", ".join(f"{k} ({'maximised' if v > 0 else 'minimised'})" for k, v in zip(names, senses))


def report(doc: dict) -> str:
    st, m = doc["settings"], doc["merged"]
    pop = st["options"].get("population", 100)
    names = doc["objectives"]
    L = ["# Pareto trade-offs of the four objectives (NSGA-II)", "",
         f"{st['seeds']} NSGA-II runs (DEAP, constrained domination), budget {st['budget']} evaluations each "
         f"(population {pop} x {st['budget'] // pop} generations), study seed {st['seed']}; code version "
         f"`{doc['code_version']}`; {timing_sentence(doc)}, {doc.get('jobs')} worker "
         f"process(es). Objectives: {objectives_sentence(names, doc['senses'])}. "
         "Each run's final feasible non-dominated set is merged into one non-dominated set (duplicates removed).", "",
         f"Hypervolume: in the space of 1 - normalised score per objective (scores over the stored design-space "
         f"sample, larger better), reference point {NORMALISED_REFERENCE} in every objective (fixed, so runs "
         f"compare; the largest possible value for scores in [0, 1] is {NORMALISED_REFERENCE ** len(names):.4g}).",
         "", "## Per run", ""]
    if st.get("problem_file"):
        L[2:2] = [f"**Problem file** `{st['problem_file']['path']}` (sha256 `{st['problem_file']['sha256'][:16]}`), "
                  "not the default problem; the objectives are that file's.", ""]
    rows = [[s["run"], s["front_size"], _fmt(s["hypervolume"]), _fmt(s["best_fitness_on_front"]), s["nfev"],
             _fmt(s["wall_time_s"], 3)] for s in doc["per_seed"]]
    L += [markdown_table(["run", "front size", "hypervolume", "best F on front (AHP)", "nfev", "wall s"], rows), "",
          f"Merged front: **{m['size']} designs**, hypervolume **{_fmt(m['hypervolume'])}** "
          f"(designs kept from each run: {', '.join(f'{k}: {v}' for k, v in m['from_each_run'].items())}).", "",
          "## Ranges on the merged front", ""]
    if m["ranges"]:
        rows = [[k, _fmt(lo), _fmt(hi), _fmt(doc["baseline"]["objectives"][i]),
                 _fmt(doc["ga_optimum"]["objectives"][i]) if doc["ga_optimum"] else "-"]
                for i, (k, (lo, hi)) in enumerate(m["ranges"].items())]
        L += [markdown_table(["objective", "front min", "front max", "baseline", "GA optimum"], rows), ""]
    if "spearman" in m:
        L += ["Spearman rank correlation between the raw objectives over the front. A pair conflicts (a trade-off) "
              "when improving one worsens the other: a negative rho between two maximised objectives, a positive "
              "one between mass (minimised) and a maximised objective.", ""]
        sense = dict(zip(names, doc["senses"]))
        rows = []
        for k, v in m["spearman"].items():
            a, b = k.split("|")
            rows.append([f"{a} vs {b}", _fmt(v, 3), "yes" if v * sense[a] * sense[b] < 0 else "no"])
        L += [markdown_table(["pair", "rho", "trade-off"], rows), ""]
        L += ["Designs at the ends of the front (best in one objective):", ""]
        rows = [[k, *[_fmt(v) for v in e["objectives"]], _fmt(e["fitness"])] for k, e in m["extremes"].items()]
        L += [markdown_table(["best in", *names, "F (AHP)"], rows), ""]
    L += ["## The GA's weighted-sum optimum and the baseline against the front", ""]
    b = doc["baseline"]
    L.append(f"- Baseline: F = {_fmt(b['fitness'])}, dominated by {b['dominated_by']} of the {m['size']} front "
             "designs.")
    g = doc["ga_optimum"]
    bf = doc["best_on_front"]
    if g is None:
        L.append("- GA optimum: not available (no compare.json with GA runs was given).")
    else:
        L.append(f"- GA optimum (best of {g['runs']} GA runs in `{g['source']}`, run {g['run']}): "
                 f"F = {_fmt(g['fitness'])}"
                 f"{'' if g['reevaluation_matches'] else ' (re-evaluated; stored ' + _fmt(g['fitness_stored']) + ')'}, "
                 f"dominated by {g['dominated_by']} front designs.")
    if bf is not None:
        L.append(f"- Best front design under the AHP weights: F = {_fmt(bf['fitness'])} (objectives "
                 f"{', '.join(_fmt(v) for v in bf['objectives'])})" +
                 (f"; {bf['fitness_minus_ga']:+.4f} against the GA optimum, {bf['front_designs_above_ga']} front "
                  "designs score above the GA optimum." if "fitness_minus_ga" in bf else "."))
    L += ["", "A GA optimum dominated by front designs, or front designs scoring above it under the same weights, "
          "means the GA's run stopped short of the weighted-sum optimum (NSGA-II searches a different way and "
          "keeps the whole front).", "", "## Figures", "",
          "- `pareto_scatter.png`: the merged front in every pair of objectives (colour: F under the AHP weights), "
          "histograms on the diagonal; baseline, GA optimum and the front's best AHP design marked.", ""]
    return "\n".join(L)


STUDY = StudyContract(name="pareto", title="Pareto front (NSGA-II)", analysis=analyse, report=report, outputs=figures,
                      runs=build_study, order=60)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
