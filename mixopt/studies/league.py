"""The extended suite: every method family and the outside libraries on one problem (the league).

``python3 tasks.py run compare --suite extended`` runs, through the resumable runner of
:mod:`mixopt.harness.runner`, the project's methods (``ga`` with ``exact_budget=True`` so that
it spends the whole budget, ``pso``, ``de``, ``sqp``, ``ipopt-enum``, ``minlp``, ``memetic``)
and the library adapters of :data:`mixopt.optimisers.PEER_METHODS`, each at the same budget of
evaluation-equivalents: a gradient (Jacobian) evaluation counts ``cost_ratio`` function
evaluations, the ratio measured on the machine (``benchmarks.cost_ratio``) and stored in the
study's settings.

``analyse`` measures every run against the best-known optimum ``F_ref``
(``results/reference.json``): optimality gaps, COCO-style gap targets log-spaced from 30 %
to 0.01 % (:func:`mixopt.harness.statistics.gap_targets`), ERT and ECDFs against
evaluation-equivalents and against wall time, the best fitness each run had reached at the
paper GA's median wall time, and the gradient-vs-evolutionary answer
(:func:`family_answer`). :mod:`.league_report` writes ``league.json`` / ``league.md``,
:mod:`.league_figures` the figures.

Wall-time axis: the gradient methods record the wall time of each history entry
(``history.extra["wall_s"]``); the other methods' histories have no time column, so their
time is interpolated linearly in ``nfev`` from 0 to the run's wall time (evaluation cost
dominates and is the same per design all run long; a library's start-up cost is spread
over the run).

Runs: 15 per method (:data:`DEFAULT_RUNS`, :data:`DEFAULT_PEER_RUNS`; fewer cannot name a
champion, :data:`MIN_CHAMPION_RUNS`), 20 for ``ipopt-enum`` (:data:`RUN_FLOORS`: issue 11's
"within 0.1 % of F_ref in 19 of 20 runs" is checked on it).
"""

from __future__ import annotations

import importlib.metadata as md
from typing import Any

import numpy as np

from ..harness import statistics as S
from ..harness.contract import require_finished
from ..harness.records import ok, run_names
from ..harness.runner import Study, Task, task_seed
from ..optimisers.base import DEFAULT_BUDGET, PEER_METHODS
from ..problem import MixingArmProblem
from .reference import load_reference
from .reference_check import check_runs

#: the project's methods in the extended suite
CORE_METHODS = ("ga", "pso", "de", "sqp", "ipopt-enum", "minlp", "memetic")
#: adapters left out of the league by default, with the reason (``--methods`` still runs them)
LEFT_OUT = {"egobox:Egor": "a kriging refit per evaluation: 2 runs at 300 evaluations had not ended after 12 minutes "
                           "each here (2026-12-22), so 15 runs would take hours; it belongs to a small-budget suite"}
EXTENDED_METHODS = CORE_METHODS + tuple(m for m in PEER_METHODS if m not in LEFT_OUT)
#: methods that take ``cost_ratio`` (gradient evaluations converted to evaluation-equivalents);
#: NLopt's gradient algorithms call the same counted CasADi model as ours
GRADIENT_OPTION_METHODS = ("ipopt-enum", "minlp", "memetic", "nlopt:MMA", "nlopt:SLSQP")
#: the method families of the answer; ``memetic`` (a GA with gradient polishing) is neither
FAMILIES = {"gradient": ("sqp", "ipopt-enum", "minlp", "nlopt:MMA", "nlopt:SLSQP"), "hybrid": ("memetic",)}
#: runs per project method and per library adapter by default (the module docstring gives
#: the measurement behind them)
DEFAULT_RUNS = 15
DEFAULT_PEER_RUNS = 15
#: a method is named its family's champion only on at least this many runs (fewer cannot
#: carry a ranking); the others are listed, and the report says they were not eligible
MIN_CHAMPION_RUNS = 15
#: budgets (evaluations) that an adapter's own cost per evaluation caps, with the reason: each
#: such run ends there, and the report says so. optuna's TPE refits its Parzen estimators on
#: every past trial at each new one (hours a run at 15,000); egobox caps itself at its
#: MAX_BUDGET (a kriging refit per evaluation); nevergrad's NGOpt asks and tells one design at
#: a time (minutes a run); optuna's CMA-ES sampler rereads every past trial at each new one (its
#: cost per trial grows with the trials: about 25 minutes a run at 15,000) and its NSGA-II costs
#: about 10 ms a trial. The measurements are in the commit that set each cap.
BUDGET_CAPS = {"optuna:TPE": 1000, "egobox:Egor": 300, "nevergrad:NGOpt": 2000, "optuna:CmaEs": 2000,
               "optuna:NSGAII": 2000}
#: the league's settings that say which runs it holds, not how one is computed: a league with
#: other methods, runs or caps reuses every finished run of the same task (Study ``composition``);
#: so does one with another cost ratio, which the tasks of the methods that take one carry in
#: their options (the other methods' tasks are the same under any ratio, and the analysis
#: applies its own ratio to every record's gradient evaluations)
COMPOSITION = ("methods", "runs", "budget_caps", "min_champion_runs", "cost_ratio")
#: the adapters whose runs take longest (their own overhead): their runs start first, so that
#: the other core works through the short ones meanwhile
SLOW_FIRST = ("nevergrad:NGOpt", "optuna:TPE", "optuna:CmaEs", "optuna:NSGAII", "egobox:Egor", "pygmo:sade",
              "pygmo:ihs")
#: more runs than the default for a method whose claim needs them: issue 11's acceptance is
#: "within 0.1 % of F_ref in at least 19 of 20 runs", checked on ipopt-enum, the method that
#: reaches F_ref (20 runs of 10-25 s each, about 2.5 minutes more on 2 cores)
RUN_FLOORS = {"ipopt-enum": 20}
#: ``--suite extended --quick``: a smoke test (written to results/quick/)
QUICK: dict[str, Any] = {"methods": ("ga", "sqp", "ipopt-enum", "pymoo:DE"), "runs": 2, "peer_runs": 2, "budget": 1000}
#: the CI ranking check of the extended suite (tests/test_ranking.py): a quick variant (four
#: methods of the three families that the committed league separates, fewer runs, an
#: independent seed) at the full budget, checked against the committed results/league.json
CI_CHECK = {"methods": ("ga", "sqp", "ipopt-enum", "pymoo:DE"), "runs": 3, "peer_runs": 3, "budget": DEFAULT_BUDGET,
            "seed": 1}
#: options that cripple a method (its search switched off), for the sabotage test of the CI check
#: (the GA without variation on 4 designs keeps the best of 4 random designs; IPOPT stops after
#: one iteration per assignment, without continuation)
CRIPPLED = {"ga": {"pc": 0.0, "pm": 0.0, "population": 4}, "ipopt-enum": {"max_iter": 1, "continuation": ()}}
#: gap targets of the ECDF and ERT (fractions of |F_ref|): 13 log-spaced, 30 % -> 0.01 %
N_TARGETS, LARGEST_GAP, SMALLEST_GAP = 13, 0.30, 1e-4
#: the gaps whose ERT the report tabulates
ERT_GAPS = (0.01, 0.001)
#: the method whose median wall time sets the equal-wall-time comparison (the paper's GA)
WALL_REFERENCE = "ga"


def family(method: str) -> str:
    for fam, ms in FAMILIES.items():
        if method in ms:
            return fam
    return "evolutionary"


def library_of(method: str) -> tuple[str, str]:
    """``(library, version)``: the adapter's package for ``lib:Name``, else mixopt itself."""
    lib = method.split(":", 1)[0] if ":" in method and "." not in method.split(":", 1)[0] else "mixopt"
    try:
        return lib, md.version(lib)
    except md.PackageNotFoundError:
        return lib, "unknown"


def method_options(method: str, run: int, cost_ratio: float) -> dict:
    """Per-run options: the GA spends the whole budget; SQP as in the paper suite (baseline
    start in run 0, random starts after), and so ``ipopt-enum`` and ``minlp`` (their runs would
    otherwise repeat one deterministic run); the gradient methods convert Jacobians with the
    machine's ``cost_ratio``."""
    if method == "ga":
        return {"exact_budget": True}
    if method == "sqp":
        return {"start": "baseline" if run == 0 else "random"}
    if method in ("ipopt-enum", "minlp"):  # like SQP: the baseline's geometry in run 0, random starts after
        return {"cost_ratio": float(cost_ratio), "start": "baseline" if run == 0 else "random"}
    if method in GRADIENT_OPTION_METHODS:
        return {"cost_ratio": float(cost_ratio)}
    return {}


def build_study(root, *, cost_ratio: float, methods=EXTENDED_METHODS, runs: int = DEFAULT_RUNS,
                peer_runs: int = DEFAULT_PEER_RUNS, budget: int = DEFAULT_BUDGET, seed: int = 2024,
                options: dict | None = None, factory=MixingArmProblem, min_champion_runs: int = MIN_CHAMPION_RUNS) -> Study:
    """The extended study: ``runs`` runs of each project method, ``peer_runs`` of each library
    adapter (any ``lib:Name`` method), all at ``budget`` evaluation-equivalents (capped by
    :data:`BUDGET_CAPS`). ``min_champion_runs``: the runs a method needs to be named its
    family's champion (:data:`MIN_CHAMPION_RUNS`; a test of the answer's code may lower it)."""
    if not (np.isfinite(cost_ratio) and cost_ratio > 0):
        raise ValueError(f"league: cost_ratio must be a positive number, got {cost_ratio!r}")
    for name, v in (("runs", runs), ("peer_runs", peer_runs), ("budget", budget)):
        if isinstance(v, bool) or int(v) != v or v < 1:
            raise ValueError(f"league: {name} must be an integer >= 1, got {v!r}")
    options = options or {}
    n_runs = {m: max(int(peer_runs if ":" in m else runs), RUN_FLOORS.get(m, 0) if runs >= DEFAULT_RUNS else 0)
              for m in methods}
    caps = {m: BUDGET_CAPS[m] for m in methods if m in BUDGET_CAPS and BUDGET_CAPS[m] < int(budget)}
    settings = {"study": "league", "methods": list(methods), "runs": n_runs, "budget": int(budget), "seed": seed,
                "cost_ratio": float(cost_ratio), "options": options,
                "problem": f"{factory.__module__}.{factory.__qualname__}", **({"budget_caps": caps} if caps else {}),
                **({} if min_champion_runs == MIN_CHAMPION_RUNS else {"min_champion_runs": int(min_champion_runs)})}
    tasks = [Task(m, r, task_seed(seed, m, r), min(int(budget), caps.get(m, int(budget))),
                  {**method_options(m, r, cost_ratio), **options.get(m, {})})
             for m in sorted(methods, key=lambda m: m not in SLOW_FIRST) for r in range(n_runs[m])]
    return Study(root, settings, tasks, factory, composition=COMPOSITION)


# -- analysis -------------------------------------------------------------------------------------
def cost_axes(rec: dict, cost_ratio: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(evaluation-equivalents, wall seconds, best-so-far)`` along a run's history, with the
    run's final point appended (its totals and final fitness)."""
    h = rec["history"]
    nfev = np.asarray(h["nfev"], float)
    njev = np.asarray(h.get("extra", {}).get("njev", np.zeros(len(nfev))), float)
    best = np.asarray(h["best"], float)
    total_nfev, total_njev = float(rec["nfev"]), float(rec.get("njev") or 0)
    eq = S.evaluation_equivalents(nfev, njev, cost_ratio)
    total_eq = float(S.evaluation_equivalents(total_nfev, total_njev, cost_ratio))
    wall_total = float(rec["wall_time_s"])
    # a history without a time column: wall time linear in nfev (module docstring)
    wall = np.asarray(h["extra"]["wall_s"], float) if "wall_s" in h.get("extra", {}) else wall_total * nfev / max(total_nfev, 1.0)
    eq = np.append(eq, max(total_eq, eq[-1] if len(eq) else 0.0))
    wall = np.append(wall, max(wall_total, wall[-1] if len(wall) else 0.0))
    best = np.append(best, max(float(rec["fitness"]), best.max() if len(best) else -np.inf))
    # one order for both axes (a history's clock and counters never run backwards; the
    # appended totals are at least the last entry)
    return np.maximum.accumulate(eq), np.maximum.accumulate(wall), np.maximum.accumulate(best)


def best_within(cost, best, limit: float) -> float:
    """Best-so-far fitness reached at cost ``limit`` (-inf if the run had nothing by then)."""
    i = np.searchsorted(np.asarray(cost, float), limit, side="right") - 1
    return float(best[i]) if i >= 0 else -np.inf


def _summary(v) -> dict:
    v = np.asarray(v, float)
    v = v[np.isfinite(v)]
    if not len(v):
        return {"n": 0}
    return {"n": int(len(v)), "median": float(np.median(v)), "mean": float(v.mean()), "best": float(v.max()),
            "worst": float(v.min())}


def gap_pct(f, f_ref: float) -> np.ndarray:
    """The gap to ``f_ref`` in percent of it (positive: short of the reference)."""
    return 100 * (f_ref - np.asarray(f, float)) / abs(f_ref)


def analyse(records: list[dict], settings: dict, reference, *, allow_missing: bool = False) -> dict:
    """Statistics of the league (module docstring). ``reference``: the path of
    ``reference.json`` or its loaded document (required: every measure is a gap to F_ref)."""
    require_finished(run_names(settings["methods"], settings["runs"]), records, allow_missing=allow_missing)
    doc = load_reference(reference)
    if not doc:
        raise ValueError(f"league: no reference optimum at {reference!r}: run python3 tasks.py run reference first")
    f_ref = float(doc["reference"]["fitness"])
    if f_ref == 0 or not np.isfinite(f_ref):
        raise ValueError(f"league: the reference fitness must be finite and non-zero (gaps are relative), got {f_ref}")
    ratio, budget = float(settings["cost_ratio"]), float(settings["budget"])
    gaps, targets = S.gap_targets(f_ref, N_TARGETS, LARGEST_GAP, SMALLEST_GAP)
    by_m = {m: [r for r in records if r["method"] == m and ok(r)] for m in settings["methods"]}
    axes = {m: [cost_axes(r, ratio) for r in rs] for m, rs in by_m.items()}
    walls = [float(r["wall_time_s"]) for rs in by_m.values() for r in rs]
    ref_runs = by_m.get(WALL_REFERENCE) or []
    t_equal = float(np.median([r["wall_time_s"] for r in ref_runs])) if ref_runs else float(np.median(walls))
    eq_grid = np.geomspace(1.0, budget * 1.001, 200)
    lo = max(min(walls) / 100, 1e-4) if walls else 1e-4
    wall_grid = np.geomspace(lo, max(walls) * 1.001 if walls else 1.0, 200)
    per, finals, ecdf_eq, ecdf_wall = {}, {}, {}, {}
    for m, rs in by_m.items():
        fit = np.array([r["fitness"] for r in rs], float)
        finals[m] = fit
        g = gap_pct(fit, f_ref)
        totals_eq = np.array([a[0][-1] for a in axes[m]])
        totals_wall = np.array([a[1][-1] for a in axes[m]])
        at_t = np.array([best_within(a[1], a[2], t_equal) for a in axes[m]])
        ert = {}
        for gap in ERT_GAPS:
            tgt = f_ref - gap * abs(f_ref)
            ert[f"{100 * gap:g}"] = {
                "eq": S.ert([S.runtime_to_target(a[0], a[2], tgt) for a in axes[m]], totals_eq) if rs else None,
                "wall_s": S.ert([S.runtime_to_target(a[1], a[2], tgt) for a in axes[m]], totals_wall) if rs else None}
        ttt = time_to_target(axes[m], f_ref)
        wall = np.array([r["wall_time_s"] for r in rs], float)
        evt = np.array([r.get("eval_time_s", np.nan) for r in rs], float)
        nfev = np.array([r["nfev"] for r in rs], float)
        lib, ver = library_of(m)
        handling = sorted({str((r.get("extra") or {}).get("constraint_handling")) for r in rs} - {"None"})
        per[m] = {"family": family(m), "library": lib, "library_version": ver, "runs": len(rs),
                  "constraint_handling": "/".join(handling) or None,
                  "failed": settings["runs"][m] - len(rs), "feasible": int(sum(bool(r["feasible"]) for r in rs)),
                  "fitness": _summary(fit), "gap_pct": {"median": _med(g), "best": _min(g), "worst": _max(g)},
                  "within": {f"{100 * t:g}": float(np.mean(g <= 100 * t)) if len(g) else None for t in ERT_GAPS},
                  "ert": ert, "time_to_target": ttt, "wall_s": _summary(wall), "eval_time_s": _summary(evt),
                  "evaluation_equivalents": _summary(totals_eq),
                  "overhead_per_eval_s": _med((wall - evt) / np.maximum(nfev, 1)),
                  "at_equal_wall": {"fitness": _summary(at_t), "gap_pct_median": _med(gap_pct(at_t, f_ref))}}
        ecdf_eq[m] = S.ecdf_runtimes([(a[0], a[2]) for a in axes[m]], targets, eq_grid).tolist()
        ecdf_wall[m] = S.ecdf_runtimes([(a[1], a[2]) for a in axes[m]], targets, wall_grid).tolist()
    check_runs(finals, f_ref, "league")
    rows = S.pairwise(finals)
    out = {"settings": settings, "reference_fitness": f_ref, "cost_ratio": ratio, "equal_wall_s": t_equal,
           "per_method": per, "pairwise": rows,
           "ecdf": {"target_gaps_pct": (100 * gaps).tolist(), "targets": targets.tolist(),
                    "eq": {"grid": eq_grid.tolist(), "fraction": ecdf_eq},
                    "wall": {"grid": wall_grid.tolist(), "fraction": ecdf_wall}}}
    out["answer"] = family_answer(out, by_m, axes, f_ref, t_equal, int(settings.get("min_champion_runs", MIN_CHAMPION_RUNS)))
    return out


def time_to_target(run_axes: list[tuple], f_ref: float, gaps=ERT_GAPS) -> dict:
    """Per gap target: the median over runs of the wall seconds and evaluation-equivalents at
    which a run first came within ``gap`` of F_ref (``inf`` for a run that never did, so the
    median is ``inf`` when half the runs miss), and the fraction of runs that got there.

    ``run_axes``: :func:`cost_axes` of each run. Every run of a study is one process on one
    core, so its wall time is single-core time."""
    out = {}
    for gap in gaps:
        tgt = f_ref - gap * abs(f_ref)
        wall = np.array([S.runtime_to_target(a[1], a[2], tgt) for a in run_axes], float)
        eq = np.array([S.runtime_to_target(a[0], a[2], tgt) for a in run_axes], float)
        out[f"{100 * gap:g}"] = {"median_wall_s": float(np.median(wall)) if len(wall) else None,
                                 "median_eq": float(np.median(eq)) if len(eq) else None,
                                 "reached": float(np.mean(np.isfinite(wall))) if len(wall) else None,
                                 "runs": int(len(wall))}
    return out


def _med(v):
    v = np.asarray(v, float)
    v = v[~np.isnan(v)]
    return float(np.median(v)) if len(v) else None


def _min(v):
    return float(np.min(v)) if len(v) else None


def _max(v):
    return float(np.max(v)) if len(v) else None


#: what a family's champion carries from its method's summary (:func:`method_summary`)
CHAMPION_FIELDS = ("median_gap_pct", "within_0.1", "runs")


def method_summary(method: str, fitness: np.ndarray, f_ref: float) -> dict:
    """One method's runs in a contest: its family, median gap to ``f_ref`` (percent; a failed
    run's non-finite fitness is left out of it), the share of runs within 0.1 %, the runs."""
    gap = gap_pct(fitness, f_ref)
    return {"family": family(method), "median_gap_pct": _med(gap), "within_0.1": float(np.mean(gap <= 0.1)),
            "runs": int(len(fitness))}


def family_contest(rows: dict[str, dict], test, min_runs: int) -> dict:
    """The family contest of the league and of every suite cell, from per-method summaries:
    each family's champion is its method with at least ``min_runs`` runs and the smallest median
    gap (ties: the first in ``rows``' order); the gradient and evolutionary champions are
    compared by median gap (percentage points) and by ``test(gradient, evolutionary)``, which
    gives the two-sided Mann-Whitney ``p`` and ``A12`` of the gradient champion's runs against
    the other's. ``rows``: method -> ``{"family", "median_gap_pct", "runs"}`` and any further
    fields (a champion carries those of :data:`CHAMPION_FIELDS`). Where one family runs alone (no CasADi model:
    no gradient method), there is no contest and ``only_family`` names it."""
    champs: dict[str, dict[str, Any]] = {}
    for fam in ("gradient", "evolutionary", "hybrid"):
        ms = [m for m, r in rows.items() if r["family"] == fam and r["runs"] >= min_runs
              and r["median_gap_pct"] is not None]
        if ms:
            c = min(ms, key=lambda m: rows[m]["median_gap_pct"])
            champs[fam] = {"method": c, **{k: rows[c][k] for k in CHAMPION_FIELDS if k in rows[c]}}
    res: dict[str, Any] = {"champions": champs, "winner": None, "margin_pct_points": None, "p": None,
                           "min_runs": int(min_runs),
                           "not_eligible": sorted(m for m, r in rows.items() if r["runs"] < min_runs)}
    if "gradient" in champs and "evolutionary" in champs:
        g, e = champs["gradient"], champs["evolutionary"]
        d = e["median_gap_pct"] - g["median_gap_pct"]
        t = test(g["method"], e["method"])
        res.update(winner="tie" if d == 0 else ("gradient" if d > 0 else "evolutionary"), margin_pct_points=abs(d),
                   p=t["p"], a12_gradient=t["A12"])
    elif len(champs) == 1:
        (fam, _), = champs.items()
        res.update(only_family=fam)
    return res


def contest_of_samples(samples: dict[str, np.ndarray], f_ref: float, min_runs: int) -> dict:
    """:func:`family_contest` on the final (or best-by-a-time) fitness of every run of each
    method (``samples``: method -> fitness per run; a failed run's non-finite fitness ranks
    last in the test and is left out of the median gap)."""
    rows = {m: method_summary(m, v, f_ref) for m, v in samples.items() if len(v)}

    def test(g: str, e: str) -> dict:
        x, y = samples[g], samples[e]
        p = S.pairwise({"g": np.where(np.isfinite(x), x, -1e300), "e": np.where(np.isfinite(y), y, -1e300)})[0]
        return {"p": p["p"], "A12": p["A12"] if p["a"] == "g" else 1 - p["A12"]}
    return family_contest(rows, test, min_runs)


def family_answer(out: dict, by_m: dict, axes: dict, f_ref: float, t_equal: float,
                  min_runs: int = MIN_CHAMPION_RUNS) -> dict:
    """Which family wins, at equal evaluation-equivalents (final fitness: every run spends at
    most the budget) and at equal wall time (best fitness reached by ``t_equal``)
    (:func:`contest_of_samples` on each axis)."""
    res = {}
    for axis in ("equal_evaluations", "equal_wall_time"):
        samples = {}
        for m, rs in by_m.items():
            if not rs:
                continue
            if axis == "equal_evaluations":
                samples[m] = np.array([r["fitness"] for r in rs], float)
            else:
                samples[m] = np.array([best_within(a[1], a[2], t_equal) for a in axes[m]], float)
        res[axis] = contest_of_samples(samples, f_ref, min_runs)
    return res
