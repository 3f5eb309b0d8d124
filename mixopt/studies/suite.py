"""The benchmark suite: every method on several problems at log-spaced budgets (the winner map).

The league (:mod:`.league`) answers "gradient or evolutionary?" on one problem at one budget.
The suite asks it per problem and per budget, and aggregates over problems the way COCO does
(runtime ECDFs over (problem, target) pairs):

* **Problems** (:data:`~mixopt.studies.suite_problems.PROBLEMS`, beside the factory of the
  suite's runs, which is part of each run's code version): the mixing arm on its envelope
  (the default), its variants whose optimum lies elsewhere (problem files in
  ``mixopt/studies/data/suite/``, each number with its reason), the pump boom, and outside
  instances with published optima (pymoo's CEC 2006 G problems through
  :class:`~mixopt.problem.external.ExternalProblem`). Each has its own reference:
  ``results/reference.json`` for the default problem, ``results/problems/<file>/reference.json``
  (``python3 tasks.py run reference --problem``) for a problem file, the published optimum for
  an outside instance.
* **Budgets** (:data:`BUDGETS`): 300 to 50,000 evaluation-equivalents. An *anytime* method
  (:data:`ANYTIME`: its run does not depend on its budget, so the first ``b`` evaluations of a
  run at the largest budget are a run at ``b``; ``tests/test_suite.py`` checks this for each)
  runs once per seed at the largest budget and serves every smaller one through its history;
  every other method runs at each budget.
* **Methods**: the league's. A method that needs a problem's CasADi model (the gradient
  family, ``memetic``) is listed as not applicable on a problem without one, never dropped
  silently.

Each (problem, budget) cell is its own resumable :class:`~mixopt.harness.runner.Study`
(anytime methods: one study per problem), so ``--jobs`` and ``--scheduler`` work as for every
study, and an interrupted suite loses no finished run. :func:`analyse` measures every run
against its problem's reference and gives, per cell, the winning family (the champions'
median gaps, Mann-Whitney p), and over the suite the ECDF of (problem, target) pairs reached
against evaluation-equivalents. :mod:`.suite_report` writes ``suite.json``, ``suite.md`` and
the figures.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from ..harness import statistics as S
from ..harness.records import ok
from ..harness.runner import Study, Task, task_seed
from ..optimisers.peers import NATIVE_METHODS
from . import league as L
from .reference import load_reference
from .reference_check import check_runs
from .suite_problems import PROBLEMS, has_model, suite_problem

#: budgets in evaluation-equivalents, log-spaced (the issue's axis)
BUDGETS = (300, 1000, 3000, 10_000, 30_000, 50_000)
#: methods whose run does not depend on its budget (their operators and schedules never read
#: it; they stop when the counter refuses): one run at the largest budget serves all.
#: ``tests/test_suite.py`` checks each (the best-so-far curves of a run at a small budget and of
#: one at a larger budget, same seed, agree up to the small one) and that the check catches
#: the paper GA (generations from the budget), pygmo's ``ihs`` and ``gaco`` (schedules over their
#: generations) and NGOpt (which picks its optimiser by budget). The gradient methods and
#: ``memetic`` size their solves, reserves and schedules by the budget: they run at every budget.
ANYTIME = frozenset({"pso", "de", "nsga2", "pymoo:GA", "pymoo:DE", "pymoo:PSO", "pymoo:MixedVariableGA", "pymoo:CMAES",
                     "pygmo:sade", "pygmo:pso_gen", "cma:bipop", "optuna:TPE", "optuna:CmaEs", "optuna:NSGAII",
                     "nlopt:ISRES", "nlopt:COBYLA"})
#: runs per (method, problem): 15, and 20 on the default problem (the issue's floor)
DEFAULT_RUNS, DEFAULT_PROBLEM_RUNS = 15, 20
#: methods that need the problem's CasADi model (``casadi_model_parametric``)
NEEDS_MODEL = frozenset({"sqp", "ipopt-enum", "minlp", "memetic", "nlopt:MMA", "nlopt:SLSQP"})
#: ``--quick``: under 10 minutes on 2 cores (three cheap outside problems and the default
#: problem at the small budgets; 3 runs)
QUICK: dict[str, Any] = {"problems": ("mixing_arm", "g6", "g9", "g4"), "budgets": (300, 1000, 3000),
                         "methods": ("ga", "de", "pso", "pymoo:DE", "ipopt-enum"), "runs": 3}
#: the CI check of the suite (tests/test_suite_ranking.py): a quick variant on cheap outside
#: instances, 8 runs (the fewest whose Mann-Whitney p can pass Holm at 0.01 over a cell's
#: pairs), an independent seed, checked against the committed results/suite.json
CI_CHECK: dict[str, Any] = {"problems": ("g6", "g9"), "budgets": (1000, 3000), "methods": ("ga", "de", "pymoo:DE"),
                            "runs": 8, "seed": 1}
#: options that cripple a method for the sabotage test of the CI check (the league's)
CRIPPLED = L.CRIPPLED
#: settings of a cell's study that say which runs it holds, not how one is computed: a cell
#: with other methods, runs or caps reuses every finished run of the same task; so does one with
#: another cost ratio (measured per code version, so it moves a little with any edit), which
#: the tasks of the methods that take one carry in their options (as the league's)
COMPOSITION = ("methods", "runs", "budget_caps", "cost_ratio")


def reference_path(name: str, results: Path) -> Path | None:
    """Where the reference of a mixing-arm-type problem lives (None for an outside instance)."""
    p = PROBLEMS[name]
    if p.kind == "default":
        return results / "reference.json"
    if p.kind == "file":
        return results / "problems" / Path(p.source).stem / "reference.json"
    return None


def reference_fitness(name: str, results: Path) -> tuple[float, str]:
    """``(F_ref, where from)`` of problem ``name``: its reference study's optimum, or, for an
    outside instance, the fitness of its published optimum. Raises ValueError, naming the
    command that computes it, when a reference study has not been run."""
    path = reference_path(name, results)
    if path is None:
        problem = suite_problem(name)
        if problem.known_optimum is None:
            raise ValueError(f"suite: {name} has no published optimum")
        notes = "".join(f"; note: {n}" for n in problem.optimum_notes)  # why the reference is what it is
        return (float(problem.optimum_fitness),
                f"published optimum f* = {problem.known_optimum} ({problem.reference_source}){notes}")
    doc = load_reference(path)
    if not doc:
        hint = "" if PROBLEMS[name].kind == "default" else f" --problem {PROBLEMS[name].source}"
        raise ValueError(f"suite: no reference for {name} at {path}: run python3 tasks.py run reference{hint}")
    # named from the results folder's parent (results/reference.json), not by this machine's path
    return float(doc["reference"]["fitness"]), str(path.relative_to(results.parent))


def applicable(method: str, problem: str) -> bool:
    return method not in NEEDS_MODEL or has_model(problem)


def _seed(seed: int, problem: str, method: str, run: int) -> int:
    # one stream per (problem, method, run): the same method on two problems draws independently
    salt = int(hashlib.sha256(problem.encode()).hexdigest()[:6], 16)
    return task_seed(seed + salt, method, run)


def build_studies(root, *, problems: Iterable[str], methods: Iterable[str], budgets: Iterable[int],
                  runs: int | None = None, seed: int = 2024, cost_ratios: dict[str, float] | None = None,
                  options: dict | None = None, native: bool = True) -> list[tuple[dict, Study]]:
    """The suite's studies: ``(cell, study)`` with ``cell = {"problem", "budget", "variant"}``
    (``budget`` None: the anytime methods' study, at the largest budget; ``variant``
    ``"native"``: the adapters of :data:`~mixopt.optimisers.peers.NATIVE_METHODS` run with
    their library's own constraint handling, ``constraints="native"``, beside their default
    penalty runs, when ``native``). ``runs`` per (method, problem) (default
    :data:`DEFAULT_RUNS`, :data:`DEFAULT_PROBLEM_RUNS` on the default problem);
    ``cost_ratios``: per problem with a model, a gradient evaluation in evaluation-equivalents."""
    problems, methods = list(problems), list(methods)
    budgets = sorted(int(b) for b in budgets)
    for name, v in (("budgets", budgets), ("problems", problems), ("methods", methods)):
        if not v:
            raise ValueError(f"suite: {name} is empty")
    for b in budgets:
        if b < 100:
            raise ValueError(f"suite: every budget must be >= 100 evaluation-equivalents, got {b}")
    for p in problems:
        if p not in PROBLEMS:
            raise ValueError(f"suite: unknown problem {p!r}; the suite's problems: {list(PROBLEMS)}")
    if runs is not None and (isinstance(runs, bool) or int(runs) != runs or runs < 1):
        raise ValueError(f"suite: runs must be an integer >= 1, got {runs!r}")
    cost_ratios, options = cost_ratios or {}, options or {}
    out = []
    for p in problems:
        n = int(runs) if runs is not None else (DEFAULT_PROBLEM_RUNS if PROBLEMS[p].kind == "default" else DEFAULT_RUNS)
        ratio = float(cost_ratios.get(p, 1.0))
        ms = [m for m in methods if applicable(m, p)]
        variants: list[tuple[str | None, list[str]]] = [(None, ms)]
        if native:
            variants.append(("native", [m for m in ms if m in NATIVE_METHODS]))
        for variant, vms in variants:
            extra = {"constraints": "native"} if variant else {}
            groups: list[tuple[int | None, list[str]]] = [(None, [m for m in vms if m in ANYTIME])]
            groups += [(b, [m for m in vms if m not in ANYTIME]) for b in budgets]
            for at, group in groups:
                if at is not None:  # a budget-dependent method capped below this budget does not run here
                    group = [m for m in group if L.BUDGET_CAPS.get(m, at) >= at]
                if not group:
                    continue
                budget = budgets[-1] if at is None else at
                caps = {m: L.BUDGET_CAPS[m] for m in group if m in L.BUDGET_CAPS and L.BUDGET_CAPS[m] < budget}
                settings = {"study": "suite", "problem": p, "problem_source": _source_digest(p), "methods": group,
                            "runs": {m: n for m in group}, "budget": budget, "anytime": at is None, "seed": seed,
                            "cost_ratio": ratio, "options": options, **({"variant": variant} if variant else {}),
                            **({"budget_caps": caps} if caps else {})}
                tasks = [Task(m, r, _seed(seed, p, m, r), min(budget, caps.get(m, budget)),
                              {**L.method_options(m, r, ratio), **extra, **options.get(m, {})}, {"name": p})
                         for m in sorted(group, key=lambda m: m not in L.SLOW_FIRST) for r in range(n)]
                out.append(({"problem": p, "budget": at, "variant": variant},
                            Study(root, settings, tasks, suite_problem, composition=COMPOSITION)))
    return out


def compute(root, *, jobs: int = 1, progress: bool = False, **build) -> list[tuple[dict, list[dict], dict]]:
    """Run every study of :func:`build_studies` (``build``: its arguments) in this process
    and return ``(cell, records, settings)`` per study, the input of :func:`analyse` (the
    command runs the same studies one by one, with its interrupt handling)."""
    return [(c, s.run(jobs=jobs, progress=progress), s.settings) for c, s in build_studies(root, **build)]


def _source_digest(name: str) -> str | None:
    """The problem file's digest (a changed file is another problem), None for the others."""
    p = PROBLEMS[name]
    return hashlib.sha256(Path(p.source).read_bytes()).hexdigest()[:16] if p.kind == "file" else None


# -- analysis -------------------------------------------------------------------------------------
def at_budget(rec: dict, budget: float, cost_ratio: float) -> tuple[float, float]:
    """``(best fitness, wall seconds)`` of a run by ``budget`` evaluation-equivalents: its
    history's best so far (an anytime run at a larger budget), or its final fitness."""
    eq, wall, best = L.cost_axes(rec, cost_ratio)
    i = int(np.searchsorted(eq, budget * (1 + 1e-9), side="right")) - 1
    return (float(best[i]), float(wall[i])) if i >= 0 else (-np.inf, 0.0)


def cell_samples(anytime: list[dict], at: list[dict], budget: int, cost_ratio: float) -> dict[str, np.ndarray]:
    """Per method, the fitness of each finished run by ``budget``: an anytime run's best so far
    (:func:`at_budget`), a run made at ``budget`` its final (exactly re-evaluated) fitness."""
    out: dict[str, list[float]] = {}
    for r in anytime:
        # a run serves the budgets up to its own: a run capped below ``budget`` (its library's
        # overhead, :data:`~mixopt.studies.league.BUDGET_CAPS`) is not a run at ``budget``
        if ok(r) and budget <= int(r["task"]["budget"]):
            out.setdefault(r["method"], []).append(at_budget(r, budget, cost_ratio)[0])
    for r in at:
        if ok(r):
            out.setdefault(r["method"], []).append(float(r["fitness"]))
    return {m: np.asarray(v, float) for m, v in out.items()}


def variant_label(method: str, variant: str) -> str:
    """How the suite's tables name a method run in ``variant`` (``"pymoo:DE+native"``)."""
    return f"{method}+{variant}"


def handling_differences(samples: dict[str, np.ndarray], f_ref: float) -> dict[str, dict]:
    """Per adapter run both ways in a cell: the median gaps with the penalty and with the
    library's own constraint handling, their difference (native minus penalty, percentage
    points: negative means native is closer to the reference) and the Mann-Whitney p."""
    out = {}
    for m, v in samples.items():
        nat = samples.get(variant_label(m, "native"))
        if nat is None or m.endswith("+native"):
            continue
        gp, gn = float(np.median(_gap(v, f_ref))), float(np.median(_gap(nat, f_ref)))
        row = S.pairwise({"p": np.where(np.isfinite(v), v, -1e300), "n": np.where(np.isfinite(nat), nat, -1e300)})[0]
        out[m] = {"penalty_gap_pct": gp, "native_gap_pct": gn, "difference_pct_points": gn - gp, "p": row["p"],
                  "runs": [int(len(v)), int(len(nat))]}
    return out


_gap = L.gap_pct


def cell_answer(samples: dict[str, np.ndarray], f_ref: float, min_runs: int) -> dict:
    """The winning family of one (problem, budget) cell: the league's contest
    (:func:`~mixopt.studies.league.contest_of_samples`) on the cell's runs."""
    return L.contest_of_samples(samples, f_ref, min_runs)


def analyse(cells: list[tuple[dict, list[dict], dict]], references: dict[str, tuple[float, str]],
            budgets: Iterable[int], *, methods: Iterable[str] = (), min_champion_runs: int = L.MIN_CHAMPION_RUNS) -> dict:
    """The suite's answer (module docstring). ``cells``: ``(cell, records, settings)`` of each
    study; ``references``: per problem ``(F_ref, source)``; ``methods``: the suite's methods
    (those a problem cannot run are listed as not applicable, with the reason)."""
    budgets = sorted(int(b) for b in budgets)
    methods = list(methods)
    by_problem: dict[str, dict] = {}
    for cell, records, settings in cells:
        p = cell["problem"]
        if cell.get("variant"):  # the same adapter with its library's constraint handling: its own entry
            records = [{**r, "method": variant_label(r["method"], cell["variant"])} for r in records]
        d = by_problem.setdefault(p, {"anytime": [], "at": {}, "cost_ratio": float(settings["cost_ratio"]),
                                      "methods": set()})
        d["methods"].update(settings["methods"])
        if cell["budget"] is None:
            d["anytime"].extend(records)
        else:
            d["at"][int(cell["budget"])] = records
    gaps_grid, targets_n = np.geomspace(30.0, 0.01, L.N_TARGETS), L.N_TARGETS
    problems_out: dict[str, dict] = {}
    winner_map: dict[str, dict[str, str | None]] = {}
    runtimes: dict[str, list] = {}  # method -> [(eq axis, wall axis, best axis, targets)] per run
    for p, d in by_problem.items():
        f_ref, source = references[p]
        ratio = d["cost_ratio"]
        per_budget = {}
        for b in budgets:
            samples = cell_samples(d["anytime"], d["at"].get(b, []), b, ratio)
            check_beaten(samples, f_ref, p, b)
            answer = cell_answer(samples, f_ref, min_champion_runs)
            per_budget[str(b)] = {
                "answer": answer,
                "capped": {m: c for m, c in L.BUDGET_CAPS.items() if m in d["methods"] and c < b},
                "methods": {m: {**L.method_summary(m, v, f_ref), "median_fitness": float(np.median(v))}
                            for m, v in samples.items()},
                "constraint_handling": handling_differences(samples, f_ref),
                # every pair of methods in the cell: Mann-Whitney with Holm over the cell's pairs
                "pairwise": S.pairwise({m: np.where(np.isfinite(v), v, -1e300) for m, v in samples.items()})
                if len(samples) > 1 else []}
            winner_map.setdefault(p, {})[str(b)] = answer["winner"]
        targets = f_ref - gaps_grid / 100 * abs(f_ref)
        largest = budgets[-1]
        for r in d["anytime"] + d["at"].get(largest, []):
            if ok(r):
                eq, wall, best = L.cost_axes(r, ratio)
                runtimes.setdefault(r["method"], []).append((eq, wall, best, targets))
        problems_out[p] = {"reference_fitness": f_ref, "reference_source": source, "cost_ratio": ratio,
                           "methods": sorted(d["methods"]), "budgets": per_budget,
                           "not_applicable": {m: "needs the problem's CasADi model, which an outside instance has not"
                                              for m in methods if not applicable(m, p)}}
    grid = np.geomspace(10.0, budgets[-1] * 1.001, 120)
    walls = [float(w[-1]) for rs in runtimes.values() for _, w, _, _ in rs]
    wall_grid = np.geomspace(max(min(walls) / 100, 1e-4) if walls else 1e-4, max(walls, default=1.0) * 1.001, 120)
    ecdf: dict[str, list] = {}
    ecdf_wall: dict[str, list] = {}
    for m, rs in runtimes.items():  # fraction of (run, target) pairs reached, over every problem
        for axis, g, into in ((0, grid, ecdf), (1, wall_grid, ecdf_wall)):
            reached = np.zeros(len(g))
            for run in rs:
                rt = np.array([S.runtime_to_target(run[axis], run[2], t) for t in run[3]])
                reached += (rt[None, :] <= g[:, None]).sum(axis=1)
            into[m] = (reached / (len(rs) * targets_n)).tolist()
    return {"budgets": budgets, "problems": problems_out, "winner_map": winner_map,
            "ecdf": {"grid": grid.tolist(), "target_gaps_pct": gaps_grid.tolist(), "fraction": ecdf,
                     "wall": {"grid": wall_grid.tolist(), "fraction": ecdf_wall},
                     "families": {m: L.family(m) for m in ecdf}},
            "summary": summary_sentences(winner_map, budgets), "min_champion_runs": int(min_champion_runs),
            # the league's adapters the suite leaves out too, with the reason (never dropped silently)
            "left_out": {m: why for m, why in L.LEFT_OUT.items() if m not in methods}}


def suite_violations(committed: dict, fresh: dict, alpha: float = 0.01, tie_alpha: float = 0.05) -> list[str]:
    """The CI check of the suite: in every (problem, budget) cell of ``fresh`` that
    ``committed`` also has, a pair of methods that differs significantly in ``committed``
    (``p_holm < alpha``) keeps its order in ``fresh`` (by median fitness), and a pair that
    clearly ties there (``p_holm > tie_alpha``) does not differ significantly in ``fresh``.
    A pair between the two thresholds is undecided by the committed runs and not compared (at
    the threshold a p of 0.011 against 0.009 is noise, not a changed ranking); a cell only one
    of them has is not compared."""
    out = []
    for p, d in fresh["problems"].items():
        for b, cell in d["budgets"].items():
            ref = committed.get("problems", {}).get(p, {}).get("budgets", {}).get(b)
            if ref is None:
                continue
            med = {m: r["median_fitness"] for m, r in cell["methods"].items()}
            pairs = {frozenset((r["a"], r["b"])): r for r in cell["pairwise"]}
            for r in ref["pairwise"]:
                x, y = r["a"], r["b"]
                if x not in med or y not in med:
                    continue
                where = f"{p} at {int(b):,}"
                if r["p_holm"] < alpha and r["better"]:
                    win, lose = r["better"], y if r["better"] == x else x
                    if not med[win] > med[lose]:
                        out.append(f"{where}: {win} beat {lose} in the committed suite (p_holm {r['p_holm']:.2g}) but "
                                   f"the fresh one has median {med[win]:.6g} vs {med[lose]:.6g}")
                elif r["p_holm"] > tie_alpha:
                    f = pairs.get(frozenset((x, y)))
                    if f is not None and f["p_holm"] < alpha:
                        out.append(f"{where}: {x} and {y} tie in the committed suite (p_holm {r['p_holm']:.2g}) but "
                                   f"differ in the fresh one (p_holm {f['p_holm']:.2g}, better {f['better']})")
    return out


def check_beaten(samples: dict[str, np.ndarray], f_ref: float, problem: str, budget: int) -> None:
    """No run may beat its problem's reference by more than 1e-6 relative (the reference check
    of :mod:`.reference_check`, per cell)."""
    check_runs(samples, f_ref, f"suite {problem} at {budget}")


def summary_sentences(winner_map: dict[str, dict[str, str | None]], budgets: list[int]) -> list[str]:
    """One sentence per budget range of constant majority: "up to N evaluation-equivalents X
    wins on k of m problems; ..."."""
    rows: list[tuple[int, str | None, int, int]] = []
    for b in budgets:
        decided = [w for w in (winner_map[p].get(str(b)) for p in winner_map) if w is not None]
        if not decided:
            rows.append((b, None, 0, 0))
            continue
        counts = {w: decided.count(w) for w in set(decided)}
        most = max(counts.values())
        tops = sorted(w for w, c in counts.items() if c == most)
        # an even split names no winner ("split"), rather than the alphabetically first
        rows.append((b, tops[0] if len(tops) == 1 else "split", most, len(decided)))
    out, i = [], 0
    while i < len(rows):
        j = i
        while j + 1 < len(rows) and rows[j + 1][1] == rows[i][1]:
            j += 1
        lo, hi = rows[i][0], rows[j][0]
        span = f"at {lo:,}" if lo == hi else f"from {lo:,} to {hi:,}"
        k = min(r[2] for r in rows[i:j + 1])
        m = rows[i][3]
        if rows[i][1] is None:
            out.append(f"{span} evaluation-equivalents no problem has both families with the runs to decide")
        elif rows[i][1] == "split":
            out.append(f"{span} evaluation-equivalents the families split the {m} problems where both run "
                       f"({k} each for the leaders)")
        else:
            out.append(f"{span} evaluation-equivalents {rows[i][1]} wins on at least {k} of the {m} problems "
                       "where both families run")
        i = j + 1
    return out
