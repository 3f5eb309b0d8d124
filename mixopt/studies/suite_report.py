"""Outputs of the suite (:mod:`.suite`): ``suite.json``, ``suite.md``, the winner map and the ECDF.

``suite.md`` opens with the answer as sentences (:func:`mixopt.studies.suite.summary_sentences`)
and the winner map, every cell taken from the analysis; the per-cell tables follow. The
study's contract (:data:`STUDY`) is declared here, beside its outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import markdown_table
from ..harness.plotting import DPI, pyplot
from .league_figures import STYLES
from .suite import analyse, build_studies

#: colours of the winner map (a family's cells; "-" where no family has the runs, or one only)
FAMILY_COLOURS = {"gradient": "#3b75af", "evolutionary": "#e1812c", "hybrid": "#3a923a", "tie": "#999999"}


def cell_text(answer: dict) -> str:
    """One winner-map cell in words: the winner, its margin and p, or why there is none."""
    if answer.get("winner") is None:
        only = answer.get("only_family")
        return f"({only} only)" if only else "-"
    if answer["winner"] == "tie":
        return "tie"
    return f"{answer['winner']} +{_f(answer['margin_pct_points'], 2)} (p {_f(answer['p'], 2)})"


def report(doc: dict) -> str:
    budgets = [str(b) for b in doc["budgets"]]
    lines = ["# Benchmark suite: gradient or evolutionary, per problem and budget", ""]
    if doc.get("quick"):
        lines += ["**A quick variant** (fewer problems, budgets and runs): a smoke test, not the suite's answer.", ""]
    lines += ["## The answer", ""] + [f"- {s[0].upper()}{s[1:]}." for s in doc["summary"]] + [""]
    lines += ["Winner map: the winning family's champion against the other family's, margin in percentage "
              f"points of median gap to the problem's reference, two-sided Mann-Whitney p; a family needs "
              f"{doc['min_champion_runs']} runs of a method to be named. \"(evolutionary only)\": no method of "
              "the gradient family applies (the problem has no CasADi model).", "",
              "![winner map](suite_winner_map.png) ![ECDF](suite_ecdf.png)", ""]
    rows = [[p, *[cell_text(doc["problems"][p]["budgets"][b]["answer"]) for b in budgets]] for p in doc["problems"]]
    lines += [markdown_table(["problem", *[f"{int(b):,}" for b in budgets]], rows), ""]
    if doc.get("left_out"):
        lines += ["Left out (the league's `LEFT_OUT`): " + "; ".join(f"`{m}`: {why}" for m, why in doc["left_out"].items())
                  + ".", ""]
    lines += ["## Problems and references", ""]
    rows = [[p, _f(d["reference_fitness"], 6), d["reference_source"], _f(d["cost_ratio"], 3), ", ".join(d["methods"]),
             ", ".join(d.get("not_applicable", {})) or "-"] for p, d in doc["problems"].items()]
    lines += [markdown_table(["problem", "F_ref", "reference", "cost ratio", "methods", "not applicable (no CasADi model)"],
                             rows), ""]
    lines += ["## Penalty or the library's own constraint handling", "",
              "Each adapter whose library handles constraints runs both ways (`+native`: its library's handling). "
              "Difference: native minus penalty median gap, percentage points (negative: native closer to the "
              "reference); p: two-sided Mann-Whitney.", ""]
    rows = [[p, f"{int(b):,}", m, _f(r["penalty_gap_pct"], 3), _f(r["native_gap_pct"], 3), _f(r["difference_pct_points"], 3),
             _f(r["p"], 2), "/".join(map(str, r["runs"]))]
            for p, d in doc["problems"].items() for b in budgets
            for m, r in d["budgets"][b].get("constraint_handling", {}).items()]
    lines += [markdown_table(["problem", "budget", "adapter", "penalty gap %", "native gap %", "difference", "p", "runs"],
                             rows) if rows else "No adapter ran both ways.", ""]
    lines += ["## Median gap (%) per method and budget", ""]
    for p, d in doc["problems"].items():
        methods = sorted({m for b in budgets for m in d["budgets"][b]["methods"]})
        lines += [f"### {p}", ""]
        rows = []
        for m in methods:
            cells = []
            for b in budgets:
                r = d["budgets"][b]["methods"].get(m)
                cells.append("-" if r is None else f"{_f(r['median_gap_pct'], 3)} ({r['runs']})")
            rows.append([m, *cells])
        lines += [markdown_table(["method (runs)", *[f"{int(b):,}" for b in budgets]], rows), ""]
    return "\n".join(lines) + "\n"


def suite_figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = pyplot()
    from matplotlib.patches import Patch

    budgets = [str(b) for b in doc["budgets"]]
    problems = list(doc["problems"])
    paths = []
    fig, ax = plt.subplots(figsize=(1.6 + 1.3 * len(budgets), 0.9 + 0.45 * len(problems)))
    for i, p in enumerate(problems):
        for j, b in enumerate(budgets):
            a = doc["problems"][p]["budgets"][b]["answer"]
            w = a.get("winner")
            colour = FAMILY_COLOURS.get(w or "", "#ffffff")
            ax.add_patch(plt.Rectangle((j, i), 1, 1, facecolor=colour, edgecolor="black", linewidth=0.5,
                                       alpha=0.85 if w else 1.0, hatch=None if w or not a.get("only_family") else "//"))
            text = ("n/a" if a.get("only_family") else "-") if not w else (
                "tie" if w == "tie" else f"+{a['margin_pct_points']:.1f}")  # "-": too few runs to name a family
            ax.text(j + 0.5, i + 0.5, text, ha="center", va="center", fontsize=8)
    ax.set_xlim(0, len(budgets))
    ax.set_ylim(0, len(problems))
    ax.set_xticks(np.arange(len(budgets)) + 0.5, [f"{int(b):,}" for b in budgets])
    ax.set_yticks(np.arange(len(problems)) + 0.5, problems)
    ax.invert_yaxis()
    ax.set_xlabel("budget (evaluation-equivalents)")
    ax.set_title("winning family per problem and budget\n(+margin in points of median gap; hatched, n/a: one family "
                 "only; -: too few runs)", fontsize=9)
    ax.legend(handles=[Patch(facecolor=c, label=k) for k, c in FAMILY_COLOURS.items()], loc="upper left",
              bbox_to_anchor=(1.01, 1.0), fontsize=8)
    fig.tight_layout()
    paths.append(out_dir / "suite_winner_map.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    e = doc["ecdf"]
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    cmap = plt.get_cmap("tab20")
    methods = sorted(e["fraction"])
    for ax, grid, fractions, label in ((axes[0], e["grid"], e["fraction"], "evaluation-equivalents"),
                                       (axes[1], e["wall"]["grid"], e["wall"]["fraction"], "wall time (s)")):
        for k, m in enumerate(methods):
            ax.step(grid, fractions[m], where="post", color=cmap(k % 20),
                    linestyle=STYLES.get(e["families"][m], "--"), label=m)
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("fraction of (problem, run, target) triples reached")
    axes[1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.suptitle(f"runtime ECDF over the suite's problems (targets {e['target_gaps_pct'][0]:g} % to "
                 f"{e['target_gaps_pct'][-1]:g} % of each reference)")
    fig.tight_layout()
    paths.append(out_dir / "suite_ecdf.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths


STUDY = StudyContract(name="suite", title="Benchmark suite: problems x budgets", analysis=analyse, report=report,
                      outputs=suite_figures, runs=build_studies, order=22)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
