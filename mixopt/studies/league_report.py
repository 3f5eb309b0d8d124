"""Outputs of the league (:mod:`.league`): ``league.json`` (one record per run) and ``league.md``.

``league.md`` opens with the answer in plain words, every number and the winner taken from
the analysis (:func:`mixopt.studies.league.family_answer`). The study's contract
(:data:`STUDY`) is declared here, beside its outputs.
"""

from __future__ import annotations

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import markdown_table, timing_sentence
from .league import ERT_GAPS, LEFT_OUT, MIN_CHAMPION_RUNS, WALL_REFERENCE, analyse, build_study, family, library_of
from .league_figures import league_figures

#: the per-run fields of league.json (besides the run's whole record under "record")
RUN_FIELDS = ("method", "run", "seed", "family", "constraint_handling", "fitness", "feasible", "nfev", "njev",
              "evaluation_equivalents", "wall_s", "eval_time_s", "materials", "library", "library_version",
              "reference_fitness", "status", "message")


def run_row(rec: dict, f_ref: float, cost_ratio: float) -> dict:
    """The league.json record of one run."""
    lib, ver = library_of(rec["method"])
    segs = (rec.get("design") or {}).get("segments")
    mats = [s["material"] for s in segs] if segs else None
    njev = int(rec.get("njev") or 0)
    return {"method": rec["method"], "run": rec["task"]["run"], "seed": rec["task"]["seed"],
            "family": family(rec["method"]), "constraint_handling": (rec.get("extra") or {}).get("constraint_handling"),
            "fitness": rec.get("fitness"), "feasible": rec.get("feasible"),
            "nfev": rec.get("nfev"), "njev": njev,
            "evaluation_equivalents": None if rec.get("nfev") is None else rec["nfev"] + cost_ratio * njev,
            "wall_s": rec.get("wall_time_s"), "eval_time_s": rec.get("eval_time_s"), "materials": mats,
            "library": lib, "library_version": ver, "reference_fitness": f_ref, "status": rec.get("status"),
            "message": rec.get("message", ""),
            # the history, for re-analysis and the figures (fitness against nfev, njev, wall)
            "history": rec.get("history"), "x": rec.get("x"), "options": rec.get("options")}


def document(analysis: dict, records: list[dict], *, quick: bool, **extra) -> dict:
    """The study document: the header, ``extra`` (the study key, the timings, the jobs, the
    cost-ratio measurement), the analysis and one row per run (:func:`run_row`)."""
    f_ref, ratio = analysis["reference_fitness"], analysis["cost_ratio"]
    runs = [run_row(r, f_ref, ratio) for r in sorted(records, key=lambda r: (r["method"], r["task"]["run"]))]
    return STUDY.with_header({**analysis, "runs": runs}, quick=quick, **extra)


def _champ(c: dict) -> str:
    return f"{c['method']} (median gap {_f(c['median_gap_pct'], 3)} %, {_f(100 * c['within_0.1'], 3)} % of runs within 0.1 %)"


def answer_sentences(doc: dict) -> list[str]:
    """The opening paragraph: the winning family at equal evaluation-equivalents and at equal
    wall time, with the champions' median gaps and the test behind the verdict."""
    a, st = doc["answer"], doc["settings"]
    L = []
    for axis, what in (("equal_evaluations", f"at equal cost ({st['budget']} evaluation-equivalents per run)"),
                       ("equal_wall_time", f"at equal wall time ({_f(doc['equal_wall_s'], 3)} s per run, the "
                                           f"median wall time of the paper's GA, `{WALL_REFERENCE}`)")):
        r = a[axis]
        ch = r["champions"]
        if r["winner"] is None:
            L.append(f"- {what.capitalize()}: no answer, the study lacks a "
                     f"{'gradient' if 'gradient' not in ch else 'evolutionary'} method with at least "
                     f"{MIN_CHAMPION_RUNS} runs.")
            continue
        g, e = ch["gradient"], ch["evolutionary"]
        sig = "significant" if r["p"] < 0.05 else "not significant"
        if r["winner"] == "tie":
            head = "the gradient and evolutionary families tie"
        elif not np.isfinite(r["margin_pct_points"]):
            loser = "evolutionary" if r["winner"] == "gradient" else "gradient"
            head = (f"the **{r['winner']}** family wins: the {loser} family's best method had no design yet in at "
                    "least half of its runs")
        else:
            head = (f"the **{r['winner']}** family wins by {_f(r['margin_pct_points'], 3)} percentage points of "
                    f"median gap to F_ref")
        L.append(f"- {what.capitalize()}: {head}. Best gradient method: {_champ(g)}; best evolutionary method: "
                 f"{_champ(e)}. Mann-Whitney p = {_f(r['p'], 3)} ({sig} at 5 %), A12(gradient over evolutionary) "
                 f"= {_f(r['a12_gradient'], 3)}.")
        if "hybrid" in ch:
            L.append(f"  The hybrid (GA with gradient polishing): {_champ(ch['hybrid'])}.")
    out = list(a["equal_evaluations"].get("not_eligible", []))
    if out:
        L.append(f"- Not eligible as champions (fewer than {MIN_CHAMPION_RUNS} runs each, too few to carry a "
                 f"ranking): {', '.join(f'`{m}`' for m in out)}; their runs are in the table below.")
    caps = st.get("budget_caps") or {}
    if caps:
        L.append("- Budget capped by the method's own cost per evaluation (see `mixopt/studies/league.py`, "
                 "`BUDGET_CAPS`): " + ", ".join(f"`{m}` at {c}" for m, c in caps.items()) + "; those runs end there.")
    gone = [m for m in LEFT_OUT if m not in st.get("methods", ())]
    if gone:
        L.append("- Left out by default (`LEFT_OUT`): " + "; ".join(f"`{m}`: {LEFT_OUT[m]}" for m in gone) + ".")
    return L


def report(doc: dict) -> str:
    st, per = doc["settings"], doc["per_method"]
    L = ["# League: gradient vs evolutionary on the design problem", "",
         "**Answer.** On this problem (F_ref = "
         f"{doc['reference_fitness']:.6f}, gap = (F_ref - F) / |F_ref|):", "", *answer_sentences(doc), "",
         f"Budget {st['budget']} evaluation-equivalents per run; one gradient evaluation = {_f(doc['cost_ratio'], 4)} "
         "evaluation-equivalents (measured on this machine, `benchmarks.cost_ratio`). Study seed "
         f"{st['seed']}; code `{doc['code_version']}`; {doc['machine'].get('cpus')} CPUs; "
         f"{timing_sentence(doc)}, {doc.get('jobs')} jobs"
         f"{'; a QUICK study (smoke test), not the full league' if doc.get('quick') else ''}.", "",
         "Families: gradient = sqp (baseline materials), ipopt-enum, minlp, nlopt:MMA, nlopt:SLSQP; hybrid = memetic; "
         "evolutionary = every "
         "other method (population-based, derivative-free). Each family's champion is its method with the smallest "
         "median gap.", "", "## Per method", ""]
    e1, e2 = (f"{100 * g:g}" for g in ERT_GAPS)
    hdr = ["method", "family", "constraints", "library", "version", "runs", "feasible", "median gap %", "best gap %",
           "worst gap %",
           f"ERT {e1} % (eq.)", f"ERT {e2} % (eq.)", f"ERT {e2} % (s)", "median wall s",
           "overhead per eval (us)", "median gap % at equal wall"]
    order = sorted(st["methods"], key=lambda m: (per[m]["gap_pct"]["median"] is None, per[m]["gap_pct"]["median"] or 0))
    rows = []
    for m in order:
        p = per[m]
        ov = p["overhead_per_eval_s"]
        rows.append([m, p["family"], p.get("constraint_handling") or "-", p["library"], p["library_version"], p["runs"],
                     p["feasible"],
                     _f(p["gap_pct"]["median"], 3), _f(p["gap_pct"]["best"], 3), _f(p["gap_pct"]["worst"], 3),
                     _ert(p["ert"][e1]["eq"]), _ert(p["ert"][e2]["eq"]), _ert(p["ert"][e2]["wall_s"], 3),
                     _f(p["wall_s"].get("median"), 3), _f(None if ov is None else 1e6 * ov, 3),
                     _f(p["at_equal_wall"]["gap_pct_median"], 3)])
    L += [markdown_table(hdr, rows), "",
          "Constraints: how the method treats them, as its run records declare (penalty: the protocol's penalised "
          "fitness; native: the library's own constraint handling, its adapter's `constraints=\"native\"`; exact: "
          "a gradient method's constraint functions and their derivatives; penalty+exact: the memetic GA's penalty "
          "with exact local solves; two values joined by `/`: runs with different handling). "
          "ERT (expected running time, COCO): the cost of all runs (a successful run counted to its first hit) over "
          "the number of runs that reach the target; `inf`: no run reached it. Columns (eq.) in "
          "evaluation-equivalents, (s) in wall seconds. Overhead per evaluation: (wall time - time inside "
          "`problem.evaluate`) / nfev; for the gradient methods nfev counts the CasADi model calls, which run "
          "outside `problem.evaluate`, so their overhead includes the model. Median gap at equal wall: the best "
          "fitness each run had reached at the equal wall time above (a run with nothing by then counts as "
          "unreached). Wall-time axis: the gradient methods' histories record wall time; the others' are "
          "interpolated linearly in nfev.", "",
          "## Time to target (one core)", "",
          time_to_target_table(doc), "",
          "Median over runs of the wall seconds (and evaluation-equivalents) at which a run first came within the "
          "gap of F_ref; `inf` when half the runs or more never did. Each run is one process on one core; a "
          "gradient method's first run in a worker includes building its CasADi functions. "
          "`python3 tasks.py run time_to_target` prints this table from `league.json`.", "",
          "## Figures", "",
          f"- `league_ecdf.png`: fraction of (run, target) pairs reached, {len(doc['ecdf']['targets'])} gap targets "
          f"log-spaced {doc['ecdf']['target_gaps_pct'][0]:g} % -> {doc['ecdf']['target_gaps_pct'][-1]:g} %, against "
          "evaluation-equivalents and against wall time.",
          "- `league_boxplot.png`: gap to F_ref of the feasible runs per method (infeasible runs counted in the "
          "labels).", ""]
    return "\n".join(L)


def time_to_target_table(doc: dict) -> str:
    """Markdown table of ``per_method[m]["time_to_target"]``, the fastest 0.1 % first."""
    per = doc["per_method"]
    e1, e2 = (f"{100 * g:g}" for g in ERT_GAPS)
    rows = []
    for m, p in per.items():
        t = p.get("time_to_target")
        if not t:
            continue
        rows.append([m, p["runs"], *(v for e in (e1, e2) for v in (
            f"{t[e]['reached'] * t[e]['runs']:.0f}/{t[e]['runs']}", _ert(t[e]["median_wall_s"], 3),
            _ert(t[e]["median_eq"])))])
    rows.sort(key=lambda r: (float(r[6]) if r[6] != "inf" else np.inf, float(r[3]) if r[3] != "inf" else np.inf))
    hdr = ["method", "runs", f"within {e1} %", f"median s to {e1} %", f"median eq. to {e1} %", f"within {e2} %",
           f"median s to {e2} %", f"median eq. to {e2} %"]
    return markdown_table(hdr, rows)


def _ert(v, nd: int = 4) -> str:
    return "-" if v is None else ("inf" if not np.isfinite(v) else _f(float(v), nd))


STUDY = StudyContract(name="league", title="League: every method at equal evaluation-equivalents", analysis=analyse,
                      report=report, outputs=league_figures, runs=build_study,
                      command="python3 tasks.py run compare --suite extended", order=20, tables="League tables")

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
