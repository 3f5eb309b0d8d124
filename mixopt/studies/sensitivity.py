"""Operator sensitivity of the GA: crossover rate ``pc`` x mutation rate ``pm`` (claim C12).

The paper (section 2.3.5) reports that pc 0.80-0.85 with pm 0.07-0.08 works best, that
pm < 0.05 converges prematurely to suboptimal designs, that pm > 0.1 converges more slowly,
and that the recommended settings converge in about 78 generations to a fitness above 0.83.

``build_study`` makes one GA run per (cell, seed) of a ``pc x pm`` grid, everything else at
the GA's defaults (the paper's settings). Every cell uses the same seeds, so the cells start
from the same initial populations and differ only through their operators (common random
numbers). ``analyse`` summarises each cell (mean final fitness, mean convergence generation:
the first generation within 1 % of the run's final fitness) and ``check_c12`` turns the cells
into a verdict per part of the claim, with two-sided Mann-Whitney U tests, Vargha-Delaney A12
and Holm's correction over the family of tests (:mod:`mixopt.harness.statistics`). The
study's contract is :data:`STUDY`.
"""

from __future__ import annotations

import itertools
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import kruskal, mannwhitneyu

from ..harness import statistics as S
from ..harness.contract import StudyContract, Verdict
from ..harness.io import fmt as _fmt
from ..harness.io import markdown_table, timing_sentence
from ..harness.records import ok
from ..harness.runner import Study, Task, task_seed
from ..optimisers.base import DEFAULT_BUDGET
from .claims import claim, rules
from .problem_file import problem_setting, problem_task
from .sensitivity_figures import figures

DEFAULT_PC = (0.70, 0.75, 0.80, 0.85, 0.90)
DEFAULT_PM = (0.02, 0.04, 0.06, 0.08, 0.10)
DEFAULT_SEEDS = 10
#: the paper's claim C12 and our reading of it (data/claims.toml)
PAPER_PC = tuple(claim("C12")["pc"])
PAPER_PM = tuple(claim("C12")["pm"])
PAPER_CONVERGENCE_GENERATION = claim("C12")["convergence_generation"]
PAPER_CONVERGENCE_TOLERANCE = rules("sensitivity")["convergence_tolerance"]  # one std of Table 5
PAPER_FITNESS = claim("C12")["fitness"]
LOW_PM = claim("C12")["low_pm"]  # "pm < 0.05: premature convergence"
HIGH_PM = claim("C12")["high_pm"]  # "pm > 0.1: slower"
ALPHA = rules("sensitivity")["alpha"]
SMALL_EFFECT = rules("sensitivity")["small_effect"]  # |A12 - 0.5| of a small effect (Vargha & Delaney 2000)
_EPS = 1e-9


def build_study(root: str | Path, *, pc=DEFAULT_PC, pm=DEFAULT_PM, seeds: int = DEFAULT_SEEDS,
                budget: int = DEFAULT_BUDGET, seed: int = 2024, options: dict | None = None,
                problem_file: str | Path | None = None) -> Study:
    """One GA task per (pc, pm, seed); run indices are unique over the study (file names).
    ``problem_file``: a problem file instead of the default problem (a setting:
    :func:`mixopt.studies.problem_file.problem_setting`)."""
    options = dict(options or {})
    pc, pm = [float(v) for v in pc], [float(v) for v in pm]
    settings = {"study": "sensitivity", "pc": pc, "pm": pm, "seeds": int(seeds), "budget": int(budget),
                "seed": int(seed), "options": options}
    if problem_file is not None:
        settings["problem_file"] = problem_setting(problem_file)
    problem, factory = problem_task(problem_file)
    tasks = [Task("ga", i * seeds + s, task_seed(seed, "ga", s), budget, {**options, "pc": a, "pm": b}, problem)
             for i, (a, b) in enumerate(itertools.product(pc, pm)) for s in range(seeds)]
    return Study(root, settings, tasks, factory)


# -- analysis -----------------------------------------------------------------------------------
def run_summary(rec: dict, seeds: int) -> dict:
    """The numbers of one run that the study keeps (its full record stays in the run file)."""
    t = rec["task"]
    out = {"pc": t["options"]["pc"], "pm": t["options"]["pm"], "seed_index": t["run"] % seeds, "seed": t["seed"],
           "ok": ok(rec)}
    if not out["ok"]:
        return {**out, "message": rec.get("message", "")}
    h = rec["history"]
    ex = h.get("extra", {})
    pm_hist = np.asarray(ex.get("pm", []), float)
    return {**out, "fitness": rec["fitness"], "feasible": rec["feasible"],
            "convergence_generation": S.convergence_generation(h["best"], rec["fitness"]),
            "initial_fitness": h["best"][0] if h["best"] else None,
            "final_variance": ex["variance"][-1] if ex.get("variance") else None,
            # share of generations in which the adaptive rule had raised pm above its base value
            "boosted_share": float(np.mean(pm_hist > t["options"]["pm"] + _EPS)) if len(pm_hist) else None,
            "generations": len(h["gen"]), "nfev": rec["nfev"], "wall_time_s": rec["wall_time_s"]}


def _mean(v) -> float | None:
    v = np.asarray([x for x in v if x is not None], float)
    v = v[np.isfinite(v)]
    return float(v.mean()) if len(v) else None


def _std(v) -> float | None:
    v = np.asarray([x for x in v if x is not None], float)
    v = v[np.isfinite(v)]
    return float(v.std(ddof=1)) if len(v) > 1 else None


def analyse(records: list[dict], settings: dict) -> dict:
    seeds = settings["seeds"]
    pcs, pms = settings["pc"], settings["pm"]
    runs = sorted((run_summary(r, seeds) for r in records), key=lambda r: (r["pc"], r["pm"], r["seed_index"]))
    shape = (len(pcs), len(pms))
    grid = {k: np.full(shape, np.nan) for k in ("mean_fitness", "std_fitness", "median_fitness",
                                                  "mean_convergence_generation", "std_convergence_generation",
                                                  "feasible_rate", "boosted_share", "mean_initial_fitness")}
    n_ok, n_failed = np.zeros(shape, int), np.zeros(shape, int)
    cells, curves = [], {}
    for (i, a), (j, b) in itertools.product(enumerate(pcs), enumerate(pms)):
        rs = [r for r in runs if np.isclose(r["pc"], a) and np.isclose(r["pm"], b)]
        done = [r for r in rs if r["ok"]]
        n_ok[i, j], n_failed[i, j] = len(done), len(rs) - len(done)
        fit = [r["fitness"] for r in done]
        conv = [r["convergence_generation"] for r in done]
        for k, v in (("mean_fitness", _mean(fit)), ("std_fitness", _std(fit)),
                     ("median_fitness", float(np.median(fit)) if fit else None),
                     ("mean_convergence_generation", _mean(conv)), ("std_convergence_generation", _std(conv)),
                     ("feasible_rate", _mean([float(r["feasible"]) for r in done])),
                     ("boosted_share", _mean([r["boosted_share"] for r in done])),
                     ("mean_initial_fitness", _mean([r["initial_fitness"] for r in done]))):
            grid[k][i, j] = np.nan if v is None else v
        cells.append({"pc": a, "pm": b, "fitness": fit, "convergence_generation": [c for c in conv if c is not None]})
        hist = [rec["history"]["best"] for rec in records if ok(rec) and np.isclose(rec["task"]["options"]["pc"], a)
                and np.isclose(rec["task"]["options"]["pm"], b)]
        if hist:
            n = min(len(h) for h in hist)
            curves[f"{i},{j}"] = np.mean([np.maximum.accumulate(h[:n]) for h in hist], axis=0).tolist()
    return {"settings": settings, "runs": runs, "n_runs": n_ok.tolist(), "n_failed": n_failed.tolist(),
            "grid": {k: _nan_to_none(v) for k, v in grid.items()}, "curves": curves,
            "claims": {"C12": check_c12(cells, budget=settings["budget"],
                                        population=settings["options"].get("population", 100))}}


def _nan_to_none(a: np.ndarray) -> list:
    return [[None if not np.isfinite(v) else float(v) for v in row] for row in a]


# -- claim C12 ------------------------------------------------------------------------------------
def _test(x, y) -> dict:
    """Two-sided Mann-Whitney U and A12 (x over y)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) == 0 or len(y) == 0:
        return {"n_x": len(x), "n_y": len(y), "U": None, "p": None, "A12": None}
    if np.all(x == x[0]) and np.all(y == x[0]):
        p, u = 1.0, len(x) * len(y) / 2
    else:
        res = mannwhitneyu(x, y, alternative="two-sided")
        p, u = float(res.pvalue), float(res.statistic)
    return {"n_x": len(x), "n_y": len(y), "U": u, "p": p, "A12": S.a12(x, y),
            "median_x": float(np.median(x)), "median_y": float(np.median(y)),
            "mean_x": float(np.mean(x)), "mean_y": float(np.mean(y))}


def _direction(t: dict | None, larger: bool) -> Verdict:
    """reproduced: significant (Holm) in the claimed direction; partly: the claimed direction
    with at least a small effect but not significant; not reproduced: otherwise."""
    if t is None or t.get("A12") is None:
        return Verdict.NOT_MEASURED
    d = t["A12"] - 0.5 if larger else 0.5 - t["A12"]
    if d > 0 and t["p_holm"] < ALPHA:
        return Verdict.REPRODUCED
    if d >= SMALL_EFFECT:
        return Verdict.PARTLY
    return Verdict.NOT_REPRODUCED


def _combine(parts: list[Verdict]) -> Verdict:
    """:meth:`~mixopt.harness.contract.Verdict.combine` of the parts that were measured."""
    return Verdict.combine(p for p in parts if p != Verdict.NOT_MEASURED)


def _in(v: float, lo_hi) -> bool:
    return lo_hi[0] - _EPS <= v <= lo_hi[1] + _EPS


def _pool(cells, key, pred) -> list:
    return [v for c in cells if pred(c) for v in c[key]]


def check_c12(cells: list[dict], *, budget: int | None = None, population: int = 100) -> dict:
    """Verdicts on the four parts of claim C12 from per-cell samples.

    ``cells``: dicts with ``pc``, ``pm``, ``fitness`` (final fitness per run) and
    ``convergence_generation`` (per run). Parts:

    * **best** - "pc 0.80-0.85 and pm 0.07-0.08 best": the cell with the highest mean final
      fitness against the recommended region (its cells pooled; the nearest cell if no grid
      cell lies inside), and the region against all other cells. Reproduced when the best
      cell lies in the region (or is not significantly better than it) and the region beats
      the rest significantly; not reproduced when the best cell is significantly better than
      the region or the region is below the rest by at least a small effect (A12 <= 0.44);
      partly otherwise (a flat response: the region is as good as the rest, no better).
    * **low_pm** - "pm < 0.05 converges prematurely to suboptimal designs": cells with
      pm < 0.05 against those with pm >= 0.05, pooled; lower final fitness and an earlier
      convergence generation, each judged by :func:`_direction`, combined.
    * **high_pm** - "pm > 0.1 is slower": convergence generation of the cells with pm > 0.1
      (or, when the grid stops at 0.1, of those at pm = 0.1: a proxy, flagged) against the
      cells with pm in 0.07-0.08.
    * **recommended** - "about 78 generations with fitness > 0.83": the region's mean
      convergence generation within 78 +- 19 and its mean final fitness above 0.83.

    The p-values of the family of tests are Holm-corrected; a Kruskal-Wallis test over all
    cells says whether the settings matter at all.
    """
    cells = [c for c in cells if len(c["fitness"])]
    if not cells:
        return {"verdict": Verdict.NOT_MEASURED, "parts": {}}
    means = np.array([np.mean(c["fitness"]) for c in cells])
    conv_means = np.array([np.mean(c["convergence_generation"]) if len(c["convergence_generation"]) else np.nan
                           for c in cells])
    best = cells[int(np.argmax(means))]
    region = [c for c in cells if _in(c["pc"], PAPER_PC) and _in(c["pm"], PAPER_PM)]
    region_exact = bool(region)
    if not region:  # the nearest cell, in units of the grid's spread
        target = np.array([np.mean(PAPER_PC), np.mean(PAPER_PM)])
        pts = np.array([[c["pc"], c["pm"]] for c in cells])
        scale = np.where(np.ptp(pts, axis=0) > 0, np.ptp(pts, axis=0), 1.0)
        region = [cells[int(np.argmin(np.linalg.norm((pts - target) / scale, axis=1)))]]

    def in_region(c):
        return any(c is r for r in region)

    best_in_region = in_region(best)
    rank = sorted(range(len(cells)), key=lambda k: -means[k])
    region_rank = min(rank.index(k) for k, c in enumerate(cells) if in_region(c)) + 1

    tests = {}
    if not best_in_region:
        tests["best_vs_region_fitness"] = _test(best["fitness"], _pool(region, "fitness", lambda c: True))
    rest = _pool(cells, "fitness", lambda c: not in_region(c))
    if rest:
        tests["region_vs_rest_fitness"] = _test(_pool(region, "fitness", lambda c: True), rest)

    def low(c):
        return c["pm"] < LOW_PM - _EPS

    if any(low(c) for c in cells) and any(not low(c) for c in cells):
        tests["low_vs_other_pm_fitness"] = _test(_pool(cells, "fitness", low),
                                                 _pool(cells, "fitness", lambda c: not low(c)))
        tests["low_vs_other_pm_convergence"] = _test(_pool(cells, "convergence_generation", low),
                                                     _pool(cells, "convergence_generation", lambda c: not low(c)))
    above = [c for c in cells if c["pm"] > HIGH_PM + _EPS]
    high_proxy = not above
    high = above or [c for c in cells if np.isclose(c["pm"], HIGH_PM)]
    rec_pm = [c for c in cells if _in(c["pm"], PAPER_PM)]
    if high and rec_pm:
        tests["high_vs_recommended_pm_convergence"] = _test(_pool(high, "convergence_generation", lambda c: True),
                                                            _pool(rec_pm, "convergence_generation", lambda c: True))
    names = [k for k, t in tests.items() if t["p"] is not None]
    for k, p in zip(names, S.holm([tests[k]["p"] for k in names]) if names else []):
        tests[k]["p_holm"] = p
    for t in tests.values():
        t.setdefault("p_holm", None)
        t["magnitude"] = None if t["A12"] is None else S.a12_magnitude(t["A12"])

    kw: dict[str, dict[str, Any]] = {}
    for key in ("fitness", "convergence_generation"):
        groups = [c[key] for c in cells if len(c[key])]
        flat = np.concatenate(groups) if groups else np.zeros(0)
        if len(groups) >= 2 and len(np.unique(flat)) > 1:
            res = kruskal(*groups)
            kw[key] = {"H": float(res.statistic), "p": float(res.pvalue), "groups": len(groups)}
        else:
            kw[key] = {"H": None, "p": None, "groups": len(groups)}

    # part "best"
    t_bvr = tests.get("best_vs_region_fitness")
    t_rvr = tests.get("region_vs_rest_fitness")
    region_not_worse = best_in_region or (t_bvr is not None and t_bvr["p_holm"] >= ALPHA)
    region_beats_rest = t_rvr is not None and t_rvr["A12"] > 0.5 and t_rvr["p_holm"] < ALPHA
    region_below_rest = t_rvr is not None and t_rvr["A12"] <= 0.5 - SMALL_EFFECT
    if not region_not_worse or region_below_rest:
        v_best = Verdict.NOT_REPRODUCED
    elif region_beats_rest or (t_rvr is None and best_in_region):
        v_best = Verdict.REPRODUCED
    else:  # not worse than the best cell, not better than the rest: a flat response
        v_best = Verdict.PARTLY
    # part "low_pm"
    v_low_fit = _direction(tests.get("low_vs_other_pm_fitness"), larger=False)
    v_low_conv = _direction(tests.get("low_vs_other_pm_convergence"), larger=False)
    v_low = _combine([v_low_fit, v_low_conv])
    # part "high_pm"
    v_high = _direction(tests.get("high_vs_recommended_pm_convergence"), larger=True)
    # part "recommended"
    reg_fit = _pool(region, "fitness", lambda c: True)
    reg_conv = _pool(region, "convergence_generation", lambda c: True)
    m_conv = float(np.mean(reg_conv)) if reg_conv else None
    m_fit = float(np.mean(reg_fit)) if reg_fit else None
    ok_conv = m_conv is not None and abs(m_conv - PAPER_CONVERGENCE_GENERATION) <= PAPER_CONVERGENCE_TOLERANCE
    ok_fit = m_fit is not None and m_fit > PAPER_FITNESS
    v_rec = (Verdict.REPRODUCED if ok_conv and ok_fit else Verdict.PARTLY if ok_conv or ok_fit
             else Verdict.NOT_REPRODUCED)

    parts = {
        "best": {"claim": "pc 0.80-0.85 and pm 0.07-0.08 best", "verdict": v_best,
                 "best_cell": {"pc": best["pc"], "pm": best["pm"], "mean_fitness": float(means[rank[0]]),
                               "mean_convergence_generation": _f(conv_means[rank[0]])},
                 "region_cells": [{"pc": c["pc"], "pm": c["pm"]} for c in region], "region_on_grid": region_exact,
                 "best_in_region": best_in_region, "region_best_rank": region_rank, "cells": len(cells),
                 "region_mean_fitness": m_fit, "rest_mean_fitness": float(np.mean(rest)) if rest else None,
                 "worst_cell": {"pc": cells[rank[-1]]["pc"], "pm": cells[rank[-1]]["pm"],
                                "mean_fitness": float(means[rank[-1]])}},
        "low_pm": {"claim": "pm < 0.05: premature convergence to suboptimal designs", "verdict": v_low,
                   "verdicts": {"lower_fitness": v_low_fit, "earlier_convergence": v_low_conv}},
        "high_pm": {"claim": "pm > 0.1: slower convergence", "verdict": v_high,
                    "pm_tested": sorted({c["pm"] for c in high}),
                    "proxy": high_proxy and bool(high),
                    "note": "the grid stops at pm = 0.1, so the cells at pm = 0.1 stand in for pm > 0.1"
                    if high_proxy and high else None},
        "recommended": {"claim": "about 78 generations to a fitness above 0.83 at the recommended settings",
                        "verdict": v_rec, "mean_convergence_generation": m_conv,
                        "std_convergence_generation": float(np.std(reg_conv, ddof=1)) if len(reg_conv) > 1 else None,
                        "mean_fitness": m_fit, "convergence_ok": ok_conv, "fitness_ok": ok_fit,
                        "paper_convergence_generation": PAPER_CONVERGENCE_GENERATION,
                        "tolerance_generations": PAPER_CONVERGENCE_TOLERANCE, "paper_fitness": PAPER_FITNESS,
                        "generations_available": None if budget is None else budget // population},
    }
    return {"claim": "pc 0.80-0.85 and pm 0.07-0.08 best; pm < 0.05 premature convergence; pm > 0.1 slower; "
                     "mean convergence about 78 generations, fitness > 0.83",
            "verdict": _combine([p["verdict"] for p in parts.values()]), "parts": parts, "tests": tests,
            "kruskal_wallis": kw}


def _f(v):
    return None if v is None or not np.isfinite(v) else float(v)


# -- outputs --------------------------------------------------------------------------------------
def _grid_table(doc, key, nd=4) -> str:
    st = doc["settings"]
    rows = [[f"{pc:g}", *[_fmt(v, nd) for v in doc["grid"][key][i]]] for i, pc in enumerate(st["pc"])]
    return markdown_table(["pc \\ pm", *[f"{v:g}" for v in st["pm"]]], rows)


def _test_md(name, t) -> str:
    if t is None:
        return f"- {name}: not measured"
    return (f"- {name}: means {_fmt(t.get('mean_x'))} vs {_fmt(t.get('mean_y'))} (n = {t['n_x']} vs {t['n_y']}), "
            f"U = {_fmt(t['U'])}, p = {_fmt(t['p'], 3)}, Holm p = {_fmt(t['p_holm'], 3)}, A12 = {_fmt(t['A12'], 3)} "
            f"({t['magnitude']})")


def _reused(doc: dict) -> str:
    n = doc.get("runs_reused") or 0
    return f"; {n} runs reused from an earlier invocation, so the wall time covers the rest only" if n else ""


def report(doc: dict) -> str:
    st, c = doc["settings"], doc["claims"]["C12"]
    pop = st["options"].get("population", 100)
    P = c["parts"]
    L = ["# GA operator sensitivity (claim C12)", "",
         f"Grid pc {', '.join(f'{v:g}' for v in st['pc'])} x pm {', '.join(f'{v:g}' for v in st['pm'])}; "
         f"{st['seeds']} seeds per cell (the same seeds in every cell: each cell starts from the same initial "
         f"populations); budget {st['budget']} evaluations (population {pop} x {st['budget'] // pop} generations); "
         f"every other GA setting at its default (the paper's: hybrid selection at 0.74, elite 2, non-uniform "
         f"mutation with the adaptive rate). Study seed {st['seed']}, code version `{doc['code_version']}`; "
         f"{timing_sentence(doc)}, {doc.get('jobs')} worker process(es) on "
         f"{doc['machine']['cpus']} CPUs ({sum(map(sum, doc['n_runs']))} runs, "
         f"{sum(map(sum, doc['n_failed']))} failed{_reused(doc)}).", "",
         "Fitness is the penalised AHP-weighted sum F on our model and our normalisation (not the paper's scale). "
         "Convergence generation: the first generation whose best-so-far fitness is within 1 % of the run's final "
         "fitness.", "", "## Mean final fitness", "", _grid_table(doc, "mean_fitness"), "",
         "## Standard deviation of the final fitness", "", _grid_table(doc, "std_fitness", 3), "",
         "## Mean convergence generation", "", _grid_table(doc, "mean_convergence_generation", 3), "",
         "## Share of generations with the adaptive mutation rate raised above pm", "",
         _grid_table(doc, "boosted_share", 2), "", "## Claim C12, measured", "",
         f"**Verdict: {c['verdict']}.** ({c['claim']})", ""]
    if st.get("problem_file"):  # another machine: say which, and what the verdict then means
        pf = st["problem_file"]
        L[2:2] = [f"**Problem file** `{pf['path']}` (sha256 `{pf['sha256'][:16]}`): the grid runs on that problem; "
                  "the C12 verdict reads the paper's claim, made for its mixing arm, on this machine (the absolute "
                  "figures, fitness > 0.83 and about 78 generations, are the paper's scale).", ""]
    b = P["best"]
    cells_txt = ", ".join(f"pc {r['pc']:g}/pm {r['pm']:g}" for r in b["region_cells"])
    L.append(f"- **best settings** ({b['claim']}): best mean fitness at pc {b['best_cell']['pc']:g}, pm "
             f"{b['best_cell']['pm']:g} ({_fmt(b['best_cell']['mean_fitness'])}); worst at pc "
             f"{b['worst_cell']['pc']:g}, pm {b['worst_cell']['pm']:g} ({_fmt(b['worst_cell']['mean_fitness'])}); the "
             f"recommended cells ({cells_txt}"
             f"{'' if b['region_on_grid'] else ', the nearest grid cell'}) rank {b['region_best_rank']} of "
             f"{b['cells']} at best, mean {_fmt(b['region_mean_fitness'])} vs {_fmt(b['rest_mean_fitness'])} for the "
             f"other cells: **{b['verdict']}**.")
    lo = P["low_pm"]
    L.append(f"- **pm < 0.05** ({lo['claim']}): lower final fitness {lo['verdicts']['lower_fitness']}, earlier "
             f"convergence {lo['verdicts']['earlier_convergence']}: **{lo['verdict']}**.")
    hi = P["high_pm"]
    if hi["pm_tested"]:
        L.append(f"- **pm > 0.1** ({hi['claim']}): tested at pm {', '.join(f'{v:g}' for v in hi['pm_tested'])} "
                 f"against pm 0.07-0.08{' (' + hi['note'] + ')' if hi['note'] else ''}: **{hi['verdict']}**.")
    else:
        L.append(f"- **pm > 0.1** ({hi['claim']}): the grid has no cell at pm >= 0.1: **{hi['verdict']}**.")
    r = P["recommended"]
    L.append(f"- **recommended settings** ({r['claim']}): mean convergence generation "
             f"{_fmt(r['mean_convergence_generation'], 3)} (std {_fmt(r['std_convergence_generation'], 3)}; "
             "paper about "
             f"78, accepted within +-{r['tolerance_generations']:g}; the runs have {r['generations_available']} "
             f"generations), mean final fitness {_fmt(r['mean_fitness'])} (paper > 0.83): **{r['verdict']}**.")
    L += ["", "Tests (two-sided Mann-Whitney U, A12 = P(first sample beats second), Holm over the family):", ""]
    names = {"best_vs_region_fitness": "final fitness, best cell vs recommended cells",
             "region_vs_rest_fitness": "final fitness, recommended cells vs all other cells",
             "low_vs_other_pm_fitness": "final fitness, pm < 0.05 vs pm >= 0.05",
             "low_vs_other_pm_convergence": "convergence generation, pm < 0.05 vs pm >= 0.05",
             "high_vs_recommended_pm_convergence": "convergence generation, pm >= 0.1 vs pm 0.07-0.08"}
    L += [_test_md(v, c["tests"].get(k)) for k, v in names.items()]
    kw = c["kruskal_wallis"]
    L += ["", f"Kruskal-Wallis over all {kw['fitness']['groups']} cells: final fitness H = "
          f"{_fmt(kw['fitness']['H'])}, p = {_fmt(kw['fitness']['p'], 3)}; convergence generation H = "
          f"{_fmt(kw['convergence_generation']['H'])}, p = {_fmt(kw['convergence_generation']['p'], 3)}.", "",
          "Verdict rules: a directional part is *reproduced* when the test is significant (Holm p < 0.05) in the "
          "claimed direction, *partly reproduced* when the direction is right with at least a small effect (|A12 - 0.5| >= 0.06) "
          "but not significant, *not reproduced* otherwise; 'best settings' is reproduced when no cell is "
          "significantly better than the recommended ones and they beat the rest, not reproduced when a cell is "
          "significantly better or they fall below the rest (A12 <= 0.44), partly otherwise (a flat response); "
          "'recommended settings' needs both the generation count (78 +- 19) and the "
          "fitness (> 0.83). The overall verdict is reproduced only if every part is. Picking the best of "
          f"{b['cells']} cells by its mean favours it (winner's curse), so the best-vs-recommended test is lenient "
          "towards the claim.", "", "## Figures", "",
          "- `sensitivity_heatmaps.png`: mean final fitness and mean convergence generation per cell.",
          "- `sensitivity_convergence.png`: mean best-so-far fitness per generation for each pm.", ""]
    return "\n".join(L)


def _c12(d):
    best = d["parts"]["best"]["best_cell"]
    return (f"best cell pc {best['pc']:g}, pm {best['pm']:g}; final fitness flat over the grid "
            f"(Kruskal-Wallis p = {d['kruskal_wallis']['fitness']['p']:.2f})")


STUDY = StudyContract(name="sensitivity", title="GA rate sensitivity (C12)", analysis=analyse, report=report, outputs=figures,
                      runs=build_study, claims={"C12": _c12}, legacy_claims={"C12": ("c12",)}, order=50)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
