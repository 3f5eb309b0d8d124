"""The GA / PSO / DE / SQP comparison of the paper (section 2.3.5), measured on our model.

``build_study`` makes the tasks (per-run seeds from one study seed; SQP: run 0 from the
baseline, the others from random starts); ``analyse`` turns the run records into the
statistics of :mod:`mixopt.harness.statistics`, the paper's relative differences and a
verdict per claim (C9-C11 of PAPER_FACTS.md); ``write_outputs`` writes JSON, CSV, Markdown
and figures. The study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from ..fitness.fitness import OBJECTIVES
from ..harness import statistics as S
from ..harness.contract import MissingRuns, StudyContract, Verdict, require_finished
from ..harness.io import atomic_write, markdown_table, timing_sentence
from ..harness.io import fmt as _f
from ..harness.records import ok, run_names
from ..harness.runner import Study, Task, task_seed
from ..optimisers.base import DEFAULT_BUDGET
from .claims import claim, rules
from .compare_ecdf import ecdf_section, ecdf_sentence, refresh_ecdf
from .compare_figures import compare_figures
from .problem_file import problem_setting, problem_task
from .reference import load_reference
from .reference_check import check_runs

DEFAULT_METHODS = ("ga", "pso", "de", "sqp")
ALPHA_REPORT = rules("compare")["alpha_report"]
ALPHA_RANKING = rules("compare")["alpha_ranking"]


def method_options(method: str, run: int) -> dict:
    """Per-run options: the paper's settings are the methods' defaults; SQP starts from the
    baseline in run 0 and from a random point (drawn from the run's seed) otherwise."""
    if method == "sqp":
        return {"start": "baseline" if run == 0 else "random"}
    return {}


def build_study(root: str | Path, *, methods=DEFAULT_METHODS, runs: int = 20, budget: int = DEFAULT_BUDGET,
                seed: int = 2024, options: dict | None = None, problem_file: str | Path | None = None) -> Study:
    """The comparison's runs; ``problem_file``: a problem file (:func:`mixopt.load_problem`)
    instead of the default problem; its path and SHA-256, and those of the arm and model files it
    names, are settings (:func:`mixopt.studies.problem_file.problem_setting`), so an edited file
    is another study."""
    options = options or {}
    settings = {"study": "compare", "methods": list(methods), "runs": runs, "budget": budget, "seed": seed,
                "options": options}
    problem, factory = problem_task(problem_file)
    if problem_file is not None:
        settings["problem_file"] = problem_setting(problem_file)
    tasks = [Task(m, r, task_seed(seed, m, r), budget, {**method_options(m, r), **options.get(m, {})}, problem)
             for m in methods for r in range(runs)]
    return Study(root, settings, tasks, factory)


# -- analysis -------------------------------------------------------------------------------
def analyse(records: list[dict], settings: dict, reference=None, *, allow_missing: bool = False) -> dict:
    """Statistics of the runs. ``reference``: a best-known optimum (the path of
    ``reference.json`` from ``python3 tasks.py run reference``, or its loaded document; a
    path that does not exist counts as none): with one, every method's optimality gaps are
    reported and the ECDF targets are fitness levels relative to it.

    Raises :class:`MissingRuns` if any run of the study failed or is absent, unless
    ``allow_missing`` (for diagnosing failures: the statistics then cover the finished runs
    only and must not be reported as the study's)."""
    require_finished(run_names(settings["methods"], settings["runs"]), records, allow_missing=allow_missing)
    ref_doc = load_reference(reference)
    f_ref = float(ref_doc["reference"]["fitness"]) if ref_doc else None
    methods = settings["methods"]
    budget = settings["budget"]
    grid = np.linspace(0, budget, 151)
    per_method, finals, curves = {}, {}, {}
    for m in methods:
        recs = [r for r in records if r["method"] == m and ok(r)]
        failed = [r for r in records if r["method"] == m and not ok(r)]
        fit = np.array([r["fitness"] for r in recs])
        finals[m] = fit
        obj = {k: np.array([r["objectives"][k] for r in recs]) for k in OBJECTIVES}
        gens = [S.convergence_generation(r["history"]["best"], r["fitness"]) for r in recs]
        conv = np.array([c for c in gens if c is not None], float)
        # population mean among feasible members where the method records it (the GA):
        # the penalty of infeasible members would otherwise swamp the measure
        fluct = np.array([S.fluctuation_pct(r["history"]["best"], r["history"].get("extra", {}).get(
            "mean_feasible", r["history"]["mean"])) for r in recs])
        initial = np.array([r["history"]["best"][0] for r in recs if r["history"]["best"]])
        c = np.array([S.step_curve(r["history"]["nfev"], r["history"]["best"], grid) for r in recs]) if recs else \
            np.zeros((0, len(grid)))
        curves[m] = c
        per_method[m] = {
            "runs": len(recs), "failed": len(failed), "failures": [r.get("message", "") for r in failed],
            "fitness": _summary(fit), "fitness_raw": _summary(np.array([r["fitness_raw"] for r in recs])),
            "objectives": {k: _summary(v) for k, v in obj.items()},
            "feasible_rate": float(np.mean([r["feasible"] for r in recs])) if recs else float("nan"),
            "success_rate": float(np.mean([r["success"] for r in recs])) if recs else float("nan"),
            "nfev": _summary(np.array([r["nfev"] for r in recs], float)),
            "njev": _summary(np.array([r["njev"] for r in recs], float)),
            "wall_time_s": _summary(np.array([r["wall_time_s"] for r in recs], float)),
            "initial_fitness": _summary(initial),
            "convergence_generation": _summary(conv),
            "fluctuation_pct": _summary(fluct[np.isfinite(fluct)]),
            "anytime": {"nfev": grid.tolist(),
                        "median": _nanq(c, 50), "q25": _nanq(c, 25), "q75": _nanq(c, 75)},
        }
    rows = S.pairwise(finals)
    rank = S.ranking(finals, rows, ALPHA_RANKING)
    out: dict[str, Any] = {"settings": settings, "per_method": per_method, "pairwise": rows, "ranking": rank,
                           "ecdf": ecdf_section(curves, grid, finals, f_ref)}
    if f_ref is not None and ref_doc:  # one implies the other (f_ref is read from ref_doc)
        check_runs(finals, f_ref, "compare")
        out["reference"] = reference_summary(ref_doc, reference)
        for m in methods:
            per_method[m]["gap"] = optimality_gaps(finals[m], f_ref)
    out["claims"] = paper_comparison(out, records)
    return out


def _summary(v: np.ndarray) -> dict:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    if len(v) == 0:
        return {"n": 0}
    return {"n": int(len(v)), "mean": float(v.mean()), "std": float(v.std(ddof=1)) if len(v) > 1 else 0.0,
            "median": float(np.median(v)), "best": float(v.max()), "worst": float(v.min()),
            "min": float(v.min()), "max": float(v.max())}


def _nanq(c: np.ndarray, q: float) -> list:
    if len(c) == 0:
        return []
    with np.errstate(all="ignore"):
        out = np.full(c.shape[1], np.nan)
        finite = np.isfinite(c).any(0)
        out[finite] = np.nanpercentile(c[:, finite], q, axis=0)
    return [None if not np.isfinite(v) else float(v) for v in out]


#: relative gaps to the reference (fractions) reported as "within" (the ECDF's targets: :mod:`.compare_ecdf`)
GAP_TARGETS = (0.05, 0.01, 0.001)


def gap_pct(fitness, f_ref: float) -> np.ndarray:
    """Optimality gap in %: ``100 (F_ref - F) / |F_ref|`` (negative: better than the reference)."""
    return 100 * (f_ref - np.asarray(fitness, float)) / abs(f_ref)


def optimality_gaps(fitness, f_ref: float) -> dict:
    """Gap summary of a method's final (penalised) fitness values against ``F_ref``: median,
    best (smallest), worst (largest) gap in %, and the fraction of runs within 0.1 %, 1 % and
    5 % of the reference. An infeasible run's penalised fitness (below -1) gives a gap above
    100 %."""
    g = gap_pct(fitness, f_ref)
    g = g[np.isfinite(g)]
    if len(g) == 0:
        return {"n": 0}
    return {"n": int(len(g)), "median_pct": float(np.median(g)), "best_pct": float(g.min()),
            "worst_pct": float(g.max()), "mean_pct": float(g.mean()),
            "within": {f"{100 * t:g}": float(np.mean(g <= 100 * t)) for t in sorted(GAP_TARGETS)},
            "better_than_reference": int(np.sum(g < 0))}


def reference_summary(doc: dict, source=None) -> dict:
    """What the comparison keeps of a reference document."""
    r, p = doc["reference"], doc.get("provenance", {})
    src = None if source is None or isinstance(source, dict) else str(source)
    return {"fitness": float(r["fitness"]), "source": src,
            "materials": p.get("assignment_keys"), "start": p.get("start"), "status": p.get("status"),
            "total_starts": p.get("total_starts"), "n_starts_within": p.get("n_starts_within"),
            "assignments": p.get("assignments"), "quick": bool(doc.get("quick", False)),
            "objectives": r.get("objectives"), "design": r.get("design")}


def _mean(out, m, key, sub=None):
    pm = out["per_method"].get(m)
    if not pm or pm["runs"] == 0:
        return None
    s = pm[key] if sub is None else pm[key][sub]
    return s.get("mean")


def _median(out, m, key):
    pm = out["per_method"].get(m)
    return pm[key].get("median") if pm and pm["runs"] else None


def _pct(a, b):
    return None if a is None or b is None or b == 0 else 100 * (a - b) / abs(b)


def paper_comparison(out: dict, records: list[dict]) -> dict:
    """The paper's relative differences, computed on our runs, and a verdict per claim."""
    res = {}
    methods = out["settings"]["methods"]
    pair = {(r["a"], r["b"]): r for r in out["pairwise"]}

    def test(a, b):
        r = pair.get((a, b)) or pair.get((b, a))
        if r is None:
            return None
        # orient A12 as P(a beats b)
        return {**r, "A12_a_over_b": r["A12"] if r["a"] == a else 1 - r["A12"]}

    if {"ga", "pso"} <= set(methods):
        d = _pct(_mean(out, "ga", "fitness"), _mean(out, "pso", "fitness"))
        t = test("ga", "pso")
        early = _early(out, "ga", "pso")
        verdict = _verdict_direction(d, t, paper=claim("C9")["ga_over_pso_fitness_pct"])
        res["C9"] = {"claim": "GA mean final fitness 5.2 % higher than PSO over 20 runs; PSO faster early",
                     "ga_vs_pso_mean_fitness_pct": d, "test": t, "early": early,
                     "verdict": verdict,
                     "early_verdict": None if early is None else (
                         Verdict.REPRODUCED if early["pso_ahead_at_10pct_budget"] else Verdict.NOT_REPRODUCED)}
    if {"ga", "sqp"} <= set(methods):
        ga_s, sqp_s = _mean(out, "ga", "objectives", "stiffness_n_per_mm"), _mean(out, "sqp", "objectives",
                                                                                      "stiffness_n_per_mm")
        ga_m, sqp_m = _mean(out, "ga", "objectives", "mass_kg"), _mean(out, "sqp", "objectives", "mass_kg")
        d_f = _pct(_mean(out, "ga", "fitness"), _mean(out, "sqp", "fitness"))
        d_s, d_m = _pct(ga_s, sqp_s), _pct(ga_m, sqp_m)
        best = {m: max((r for r in records if r["method"] == m and ok(r)), key=lambda r: r["fitness"], default=None)
                for m in ("ga", "sqp")}
        bb = None
        if best["ga"] and best["sqp"]:
            bb = {"fitness_pct": _pct(best["ga"]["fitness"], best["sqp"]["fitness"]),
                  "stiffness_pct": _pct(best["ga"]["objectives"]["stiffness_n_per_mm"],
                                        best["sqp"]["objectives"]["stiffness_n_per_mm"]),
                  "mass_pct": _pct(best["ga"]["objectives"]["mass_kg"], best["sqp"]["objectives"]["mass_kg"])}
        t = test("ga", "sqp")
        # The paper compares "the optimized results" of each method: one design each. The
        # verdict uses the best design of each method; run means are reported beside it (a
        # mean over SQP runs mixes in infeasible local solutions, whose penalised fitness is
        # on another scale, so percentages of means can be meaningless).
        ref = bb or {}
        c10, similar = claim("C10"), rules("compare")["similar_mass_pct"]
        parts = [_verdict_direction(ref.get("stiffness_pct"), None, paper=c10["ga_over_sqp_stiffness_pct"]),
                 _verdict_direction(ref.get("fitness_pct"), t, paper=c10["ga_over_sqp_fitness_pct"]),
                 Verdict.REPRODUCED if ref.get("mass_pct") is not None and abs(ref["mass_pct"]) < similar
                 else Verdict.NOT_REPRODUCED]
        verdict = Verdict.combine(parts)
        res["C10"] = {"claim": "GA vs SQP: similar mass, GA +6.3 % stiffness, +4.1 % comprehensive fitness",
                      "mean_fitness_pct": d_f, "mean_stiffness_pct": d_s, "mean_mass_pct": d_m,
                      "median_fitness_pct": _pct(_median(out, "ga", "fitness"), _median(out, "sqp", "fitness")),
                      "test": t, "best_vs_best": bb,
                      "verdicts": {"stiffness": parts[0], "fitness": parts[1], "mass": parts[2]},
                      "verdict": verdict}
    if "ga" in methods and out["per_method"]["ga"]["runs"]:
        pm = out["per_method"]["ga"]
        paper = {k: tuple(claim("C11")[k]) for k in ("initial_fitness", "fitness", "convergence_generation",
                                                     "fluctuation_pct")}
        rows = {}
        for k, (lo, hi, mean) in paper.items():
            s = pm[k]
            ours = s.get("mean")
            rows[k] = {"ours": s, "paper_range": [lo, hi], "paper_mean": mean,
                       "verdict": None if ours is None else (Verdict.REPRODUCED if lo <= ours <= hi
                                                             else Verdict.NOT_REPRODUCED)}
        res["C11"] = {"claim": "GA: initial fitness 0.41-0.63 (0.52), final 0.78-0.91 (0.84), convergence "
                               "generation 48-117 (82), fluctuation 9-27 %", "rows": rows,
                      "verdict": Verdict.combine(r["verdict"] for r in rows.values())}
    return res


def _verdict_direction(d, t, paper: float) -> Verdict:
    """reproduced: same sign as the paper, within a factor 2 of its size, and (when a test is
    given) significant at 5 % after Holm; partly: right sign but not the size or not
    significant; not reproduced: a tie or the opposite sign."""
    if d is None:
        return Verdict.NOT_MEASURED
    significant = t is None or t["p_holm"] < ALPHA_REPORT
    if d * paper <= 0 or (t is not None and not significant and abs(d) < 0.5):
        return Verdict.NOT_REPRODUCED
    if significant and paper / 2 <= d <= paper * 2:
        return Verdict.REPRODUCED
    return Verdict.PARTLY


def _early(out, a, b, frac=0.1):
    ca, cb = out["per_method"][a]["anytime"], out["per_method"][b]["anytime"]
    grid = np.array(ca["nfev"])
    i = int(np.argmin(np.abs(grid - frac * grid[-1])))
    va, vb = ca["median"][i] if ca["median"] else None, cb["median"][i] if cb["median"] else None
    if va is None or vb is None:
        return None
    return {"nfev": float(grid[i]), f"{a}_median_best": va, f"{b}_median_best": vb,
            "pso_ahead_at_10pct_budget": bool(vb > va) if b == "pso" else None}


# -- outputs -------------------------------------------------------------------------------
def document(analysis: dict, records: list[dict], *, quick: bool, **extra) -> dict:
    """The study document: the header, ``extra`` (the study key, the timings, the jobs), the
    analysis and every run's record, by method and run."""
    runs = sorted(records, key=lambda r: (r["method"], r["task"]["run"]))
    return STUDY.with_header({**analysis, "runs": runs}, quick=quick, **extra)


def outputs(doc: dict, out: Path) -> list[Path]:
    """``compare.csv`` and the figures."""
    return [atomic_write(out / "compare.csv", _csv(doc["runs"])), *compare_figures(doc, out)]


def _csv(runs: list[dict]) -> str:
    buf = io.StringIO()
    cols = ["method", "run", "seed", "status", "success", "feasible", "fitness", "fitness_raw", *OBJECTIVES,
            "nfev", "njev", "nit", "wall_time_s", "message"]
    w = csv.writer(buf)
    w.writerow(cols)
    for r in runs:
        obj = r.get("objectives", {})
        w.writerow([r["method"], r["task"]["run"], r["task"]["seed"], r.get("status"), r.get("success"),
                    r.get("feasible"), r.get("fitness"), r.get("fitness_raw"), *[obj.get(k) for k in OBJECTIVES],
                    r.get("nfev"), r.get("njev"), r.get("nit"), r.get("wall_time_s"), r.get("message", "")])
    return buf.getvalue()


def report(doc: dict) -> str:
    st = doc["settings"]
    L = [f"# Optimiser comparison: {', '.join(m.upper() for m in st['methods'])}", "",
         f"{st['runs']} runs per method, budget {st['budget']} evaluations per stochastic run (GA population "
         f"100 x {st['budget'] // 100} generations), study seed {st['seed']}; SQP: run 0 from the baseline, the "
         f"others from random starts, materials fixed to the baseline's. Code version `{doc['code_version']}`; "
         f"{timing_sentence(doc, doc['machine']['cpus'])}.", "",
         "Fitness is the penalised AHP-weighted sum F (feasible designs score F; infeasible ones "
         "-1 - violation). Our model is not the paper's: the normalisation comes from our own Latin "
         "hypercube sample, so absolute fitness values are on our scale, not the paper's.", "",
         "## Final fitness per method", ""]
    if st.get("problem_file"):
        L[2:2] = [f"**Problem file** `{st['problem_file']['path']}` (sha256 `{st['problem_file']['sha256'][:16]}`), "
                  "not the default problem: the paper's figures and verdicts below compare another machine with "
                  "the paper's; the gaps to F_ref are " + ("to that problem's own reference.json." if doc.get("reference")
                                                           else "left out (no reference.json of that problem)."), ""]
    hdr = ["method", "runs", "failed", "mean", "std", "median", "best", "worst", "feasible", "nfev (mean)",
           "njev (mean)", "wall s (mean)"]
    rows = []
    for m in st["methods"]:
        p = doc["per_method"][m]
        f = p["fitness"]
        rows.append([m, p["runs"], p["failed"], _f(f.get("mean")), _f(f.get("std")), _f(f.get("median")),
                     _f(f.get("best")), _f(f.get("worst")), _f(p["feasible_rate"]), _f(p["nfev"].get("mean")),
                     _f(p["njev"].get("mean")), _f(p["wall_time_s"].get("mean"))])
    L += [markdown_table(hdr, rows), "", "## Objectives of the final designs (mean +- std)", ""]
    hdr = ["method", *OBJECTIVES]
    rows = [[m, *[f"{_f(doc['per_method'][m]['objectives'][k].get('mean'))} +- "
                  f"{_f(doc['per_method'][m]['objectives'][k].get('std'), 3)}" for k in OBJECTIVES]]
            for m in st["methods"]]
    L += [markdown_table(hdr, rows), "", "## Convergence (paper Table 5 form)", ""]
    hdr = ["method", "initial fitness mean", "convergence generation mean", "std", "min", "max",
           "fluctuation % (median gap best-mean)"]
    rows = []
    for m in st["methods"]:
        p = doc["per_method"][m]
        c = p["convergence_generation"]
        rows.append([m, _f(p["initial_fitness"].get("mean")), _f(c.get("mean")), _f(c.get("std")), _f(c.get("min")),
                     _f(c.get("max")), _f(p["fluctuation_pct"].get("mean"))])
    L += [markdown_table(hdr, rows), "",
          "Convergence generation: the first generation (iteration for SQP) whose best-so-far fitness is within "
          "1 % of the run's final fitness.", "", "## Pairwise tests (final fitness)", ""]
    hdr = ["a", "b", "U", "p", "p (Holm)", "A12 (a over b)", "effect", "better"]
    rows = [[r["a"], r["b"], _f(r["U"]), _f(r["p"], 3), _f(r["p_holm"], 3), _f(r["A12"], 3), r["magnitude"],
             r["better"] or "tie"] for r in doc["pairwise"]]
    L += [markdown_table(hdr, rows), "", "Ranking (by median final fitness; 'beats' = significantly better at "
          f"p < {ALPHA_RANKING} after Holm):", ""]
    for i, r in enumerate(doc["ranking"], 1):
        L.append(f"{i}. **{r['method']}** (median {_f(r['median'])})" +
                 (f", beats {', '.join(r['beats'])}" if r["beats"] else ""))
    if doc.get("reference"):
        L += ["", *_gaps_md(doc)]
    L += ["", "## The paper's claims, measured", ""]
    L += _claims_md(doc["claims"])
    L += ["", "## Figures", "", "- `compare_convergence.png`: median best-so-far fitness with interquartile band "
          "against evaluations.", "- `compare_boxplots.png`: final fitness and each objective per method.",
          "- `compare_ecdf.png`: fraction of (run, target) pairs reached against evaluations (COCO style).", ""]
    return "\n".join(L)


def _gaps_md(doc: dict) -> list[str]:
    """The report section on optimality gaps to the best-known optimum."""
    ref = doc["reference"]
    mats = " / ".join(ref.get("materials") or []) or "-"
    n = ref.get("assignments")
    searched = "every material assignment" if n in (None, 64) else f"{n} material assignments only"
    L = ["## Optimality gap to the best-known optimum", "",
         f"Reference F_ref = {ref['fitness']:.6f} (materials {mats}; `python3 tasks.py run reference`"
         f"{' --quick' if ref.get('quick') else ''}: {searched}, multi-start IPOPT, exact re-evaluation; "
         f"{_f(ref.get('total_starts'))} starts, "
         f"{_f(ref.get('n_starts_within'))} within 1e-4 of it). Gap = (F_ref - F_run) / |F_ref| in %; a negative "
         "gap beats the reference; an infeasible run's penalised fitness gives a gap above 100 %.", ""]
    hdr = ["method", "runs", "median gap %", "best gap %", "worst gap %", "within 0.1 %", "within 1 %", "within 5 %",
           "better than F_ref"]
    rows = []
    for m in doc["settings"]["methods"]:
        g = doc["per_method"][m].get("gap", {})
        w = g.get("within", {})
        rows.append([m, g.get("n", 0), _f(g.get("median_pct"), 3), _f(g.get("best_pct"), 3), _f(g.get("worst_pct"), 3),
                     _f(w.get("0.1"), 3), _f(w.get("1"), 3), _f(w.get("5"), 3), _f(g.get("better_than_reference"))])
    L += [markdown_table(hdr, rows), "",
          ecdf_sentence(doc["ecdf"])]
    return L


def _claims_md(paper: dict) -> list[str]:
    L = []
    if "C9" in paper:
        c = paper["C9"]
        t = c["test"] or {}
        L += [f"- **C9** ({c['claim']}): GA vs PSO mean final fitness {_f(c['ga_vs_pso_mean_fitness_pct'], 3)} % "
              f"(paper +5.2 %), Mann-Whitney p = {_f(t.get('p'), 3)} (Holm {_f(t.get('p_holm'), 3)}), "
              f"A12(GA over PSO) = {_f(t.get('A12_a_over_b'), 3)}: **{c['verdict']}**."]
        if c["early"]:
            e = c["early"]
            L.append(f"  Early phase: at {e['nfev']:.0f} evaluations the median best-so-far is GA "
                     f"{_f(e['ga_median_best'])} vs PSO {_f(e['pso_median_best'])}; 'PSO faster early': "
                     f"**{c['early_verdict']}**.")
    if "C10" in paper:
        c = paper["C10"]
        t = c["test"] or {}
        b = c["best_vs_best"] or {}
        L.append(f"- **C10** ({c['claim']}): best GA design vs best SQP design: mass {_f(b.get('mass_pct'), 3)} %, "
                 f"stiffness {_f(b.get('stiffness_pct'), 3)} % (paper +6.3 %), fitness {_f(b.get('fitness_pct'), 3)} % "
                 f"(paper +4.1 %); over all runs: median fitness {_f(c['median_fitness_pct'], 3)} %, "
                 f"Mann-Whitney p = {_f(t.get('p'), 3)} (Holm {_f(t.get('p_holm'), 3)}); mean mass "
                 f"{_f(c['mean_mass_pct'], 3)} %, mean stiffness {_f(c['mean_stiffness_pct'], 3)} %. Verdicts: mass "
                 f"{c['verdicts']['mass']}, stiffness {c['verdicts']['stiffness']}, fitness {c['verdicts']['fitness']}: "
                 f"**{c['verdict']}**.")
    if "C11" in paper:
        c = paper["C11"]
        L.append(f"- **C11** ({c['claim']}): **{c['verdict']}**.")
        for k, r in c["rows"].items():
            o = r["ours"]
            L.append(f"  - {k}: ours mean {_f(o.get('mean'))} (range {_f(o.get('min'))}-{_f(o.get('max'))}, std "
                     f"{_f(o.get('std'))}); paper {r['paper_range'][0]}-{r['paper_range'][1]} (mean "
                     f"{r['paper_mean']}): {r['verdict']}.")
    L += ["", "Verdict rule: *reproduced* = same direction as the paper, within a factor of two of its size and "
          "significant (p < 0.05 after Holm) where a test applies; *partly reproduced* = right direction only; *not "
          "reproduced* = a tie or the opposite. For C11 a row is reproduced when our mean falls inside the paper's "
          "range."]
    return L


# -- the verdict table's reading of each claim ----------------------------------------------------------
def _c9(d):
    return (f"GA {d['ga_vs_pso_mean_fitness_pct']:+.1f} % over PSO (Holm p = {d['test']['p_holm']:.1e}); PSO ahead "
            f"at 10 % of the budget: {'yes' if d['early']['pso_ahead_at_10pct_budget'] else 'no'}")


def _c10(d):
    return (f"fitness {d['median_fitness_pct']:+.1f} % (median), stiffness {d['mean_stiffness_pct']:+.1f} %, "
            f"mass {d['mean_mass_pct']:+.1f} % (means)")


def _c11(d):
    def span(k):
        o = d["rows"][k]["ours"]
        return f"{o['min']:.3g}-{o['max']:.3g} ({o['mean']:.3g})"
    return (f"initial {span('initial_fitness')}, final {span('fitness')}, convergence generation "
            f"{span('convergence_generation')}, fluctuation {span('fluctuation_pct')} %")


#: the report and figures read the ECDF under today's targets (refresh_ecdf): a document analysed
#: before they changed redraws right (``mixopt compare`` rewrites the JSON)
STUDY = StudyContract(name="compare", title="Optimiser comparison (GA / PSO / DE / SQP)", analysis=analyse,
                      report=report, outputs=outputs, runs=build_study, view=refresh_ecdf,
                      claims={"C9": _c9, "C10": _c10, "C11": _c11},
                      legacy_claims={c: ("paper", c) for c in ("C9", "C10", "C11")}, order=10,
                      tables="Comparison tables")

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results

__all__ = ["DEFAULT_METHODS", "GAP_TARGETS", "STUDY", "MissingRuns", "analyse", "build_study", "document", "gap_pct",
           "figures_from_results", "optimality_gaps", "outputs", "paper_comparison", "reference_summary", "report",
           "write_outputs"]
