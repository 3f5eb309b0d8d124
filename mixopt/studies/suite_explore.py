"""A chosen part of the suite, re-analysed from ``suite.json`` (``notebooks/league.ipynb``).

The suite's document (:mod:`.suite`, :mod:`.suite_report`) holds, per problem and budget, each
method's runs, median gap and median fitness, the Mann-Whitney p of every pair of methods and
the cell's answer; and, over all its problems, the runtime ECDF of each method. It holds no
single runs. A :class:`Selection` (problems, methods, a budget range) is answered from those:

* **The winner map and its sentences**: a cell whose methods are all selected keeps its
  answer; otherwise :func:`answer_from_document` recomputes it the way
  :func:`~mixopt.studies.suite.cell_answer` does on the runs (each family's champion by median
  gap among the selected methods with enough runs; the raw Mann-Whitney p of the two champions,
  which the cell's pairwise table holds). ``tests/test_suite_explore.py`` checks that it gives
  what ``cell_answer`` gives on the selected runs. The sentences are
  :func:`~mixopt.studies.suite.summary_sentences` over the selected cells.
* **The ECDF**: the document's curves of the selected methods, up to the largest selected
  budget. They are aggregated over *all* the document's problems (it has no per-problem
  curves), and the view says so when fewer problems are selected. A budget-dependent method's
  curve is of its runs at the suite's largest budget; cut at a smaller one it is not what its
  runs at that budget did, and the view names such methods (:func:`ecdf_note`).
* **The median run's targets** (:func:`median_run_targets`), which follow every part of the
  selection: per method and budget, the fraction of (selected problem, target) pairs whose
  target gap the method's median gap meets. This is the fixed-budget counterpart of the ECDF,
  read from the per-cell medians, with the ECDF's targets.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..harness.io import markdown_table
from ..harness.plotting import DPI, pyplot
from . import league as L
from .league_figures import STYLES
from .suite import ANYTIME, summary_sentences
from .suite_report import cell_text, suite_figures

#: the environment variable that names another suite document (a file, or a folder holding suite.json)
ENV = "MIXOPT_SUITE_JSON"
#: the checkout, and its committed suite document
ROOT = Path(__file__).resolve().parents[2]
COMMITTED = ROOT / "results" / "suite.json"


class SuiteMissing(FileNotFoundError):
    """No suite document where one was looked for. In a notebook it shows as its message alone,
    without a traceback (IPython renders an exception through ``_render_traceback_``)."""

    def _render_traceback_(self) -> list[str]:
        return [str(self)]


def suite_path(environ: Mapping[str, str] | None = None, committed: Path = COMMITTED) -> Path:
    """The suite document to read: the one :data:`ENV` names if it is set (a file, or a folder
    with ``suite.json``; a relative path that is not found from the working directory is taken
    from the checkout, since Jupyter runs the notebook in ``notebooks/``), else the committed
    ``results/suite.json``. Raises :class:`SuiteMissing`, in one sentence with the command that
    makes it, if that file is absent."""
    env = os.environ if environ is None else environ
    named = env.get(ENV)
    if named:
        path = Path(named)
        if not path.is_absolute() and not path.exists():
            path = ROOT / path
        path = path / "suite.json" if path.is_dir() else path
        if not path.is_file():
            raise SuiteMissing(f"No suite document at {path} (named by {ENV}): make one with "
                               f"`python3 tasks.py run suite --out {path.parent}`, or unset {ENV} to read {committed}.")
        return path
    if not committed.is_file():
        raise SuiteMissing(f"No suite document at {committed}: make it with `python3 tasks.py run suite` (hours on "
                           f"2 cores, resumable), or run `python3 tasks.py run suite --quick` for a smoke test "
                           f"into {committed.parent / 'quick'} and set {ENV}={committed.parent / 'quick' / 'suite.json'}.")
    return committed


@dataclass(frozen=True)
class Selection:
    """Which part of a suite document to look at: problems in the document's order, methods
    (the document's labels, ``pymoo:DE+native`` included) and budgets (evaluation-equivalents,
    ascending)."""

    problems: tuple[str, ...]
    methods: tuple[str, ...]
    budgets: tuple[int, ...]


def choices(doc: dict) -> dict[str, list]:
    """What a :class:`Selection` can pick from ``doc``: its problems, methods and budgets."""
    methods = {m for d in doc["problems"].values() for c in d["budgets"].values() for m in c["methods"]}
    return {"problems": list(doc["problems"]), "methods": sorted(methods | set(doc["ecdf"]["fraction"])),
            "budgets": [int(b) for b in doc["budgets"]]}


def selection(doc: dict, *, problems: Iterable[str] | None = None, methods: Iterable[str] | None = None,
              budget_range: tuple[float, float] | None = None) -> Selection:
    """A :class:`Selection` of ``doc``, checked against it: None picks everything;
    ``budget_range``: ``(lowest, highest)``, both inclusive, in evaluation-equivalents."""
    can = choices(doc)
    picked: dict[str, tuple] = {}
    for field, asked in (("problems", problems), ("methods", methods)):
        if asked is None:
            picked[field] = tuple(can[field])
            continue
        asked = [asked] if isinstance(asked, str) else list(asked)
        unknown = [v for v in asked if v not in can[field]]
        if unknown:
            raise ValueError(f"selection: {field} {unknown} are not in the suite document; it has {can[field]}")
        if not asked:
            raise ValueError(f"selection: no {field} chosen; pick at least one of {can[field]}")
        picked[field] = tuple(v for v in can[field] if v in asked)  # the document's order
    if budget_range is None:
        budgets = tuple(can["budgets"])
    else:
        lo, hi = budget_range
        if lo > hi:
            raise ValueError(f"selection: budget_range {budget_range} runs backwards; did you swap the limits?")
        budgets = tuple(b for b in can["budgets"] if lo <= b <= hi)
        if not budgets:
            raise ValueError(f"selection: no budget of the suite lies in {budget_range}; its budgets are {can['budgets']}")
    return Selection(picked["problems"], picked["methods"], budgets)


def answer_from_document(cell: dict, methods: Iterable[str], min_runs: int) -> dict:
    """The answer of one (problem, budget) cell of the document among ``methods`` only, as
    :func:`~mixopt.studies.suite.cell_answer` gives it on those methods' runs: the champions
    from the cell's per-method median gaps and runs, the champions' p from its pairwise table
    (the raw two-sided Mann-Whitney p, which does not depend on the other methods)."""
    keep = set(methods)
    rows = {m: r for m, r in cell["methods"].items() if m in keep}  # the document's order: ties go as cell_answer's

    def test(g: str, e: str) -> dict:
        row = next((r for r in cell["pairwise"] if {r["a"], r["b"]} == {g, e}), None)
        if row is None:
            raise ValueError(f"suite document: the cell has no pairwise test of {sorted({g, e})}")
        return {"p": row["p"], "A12": row["A12"] if row["a"] == g else 1 - row["A12"]}
    return L.family_contest(rows, test, min_runs)


def _cell_view(cell: dict, methods: tuple[str, ...], min_runs: int) -> dict:
    keep = set(methods)
    if set(cell["methods"]) <= keep:  # nothing left out: the document's own answer
        return cell
    out = {**cell, "answer": answer_from_document(cell, methods, min_runs),
           "methods": {m: r for m, r in cell["methods"].items() if m in keep},
           # p_holm stays as the document has it: corrected over all the cell's pairs
           "pairwise": [r for r in cell["pairwise"] if r["a"] in keep and r["b"] in keep]}
    if "constraint_handling" in cell:
        out["constraint_handling"] = {m: r for m, r in cell["constraint_handling"].items()
                                      if m in keep and f"{m}+native" in keep}
    return out


def ecdf_note(doc: dict, sel: Selection) -> str:
    """What the view's ECDF covers: which problems, up to which budget, and, when that budget is
    below the document's largest, which methods' curves come from runs made for a larger budget."""
    every = list(doc["problems"])
    upto = f"up to {sel.budgets[-1]:,} evaluation-equivalents"
    if set(sel.problems) == set(every):
        out = f"The ECDF is over the {len(every)} selected problems, {upto}."
    else:
        out = (f"The ECDF is over all {len(every)} problems of the suite document, not only the {len(sel.problems)} "
               f"selected ({upto}): suite.json holds the ECDF aggregated over its problems, not per problem. The "
               "winner map, its sentences and the median run's targets follow the selection.")
    largest = int(doc["budgets"][-1])
    scheduled = [m for m in sel.methods if m in doc["ecdf"]["fraction"] and m.split("+")[0] not in ANYTIME]
    if sel.budgets[-1] < largest and scheduled:
        out += (f" The curves of {', '.join(scheduled)}, whose runs depend on their budget, are of their runs at "
                f"{largest:,}, cut short; their runs at the selected budgets are in the winner map and the median "
                "run's targets.")
    return out


def select(doc: dict, sel: Selection) -> dict:
    """The part of ``doc`` that ``sel`` picks, in the document's own shape (so that
    :func:`~mixopt.studies.suite_report.suite_figures` draws it): its problems and budgets, each
    cell with the selected methods and its answer among them, the winner map, its sentences and
    the ECDF of the selected methods (``ecdf["note"]``: what it is over, :func:`ecdf_note`)."""
    min_runs = int(doc["min_champion_runs"])
    keep = set(sel.methods)
    problems = {}
    for p in sel.problems:
        d = doc["problems"][p]
        problems[p] = {**d, "methods": [m for m in d["methods"] if m in keep],
                       "not_applicable": {m: why for m, why in d.get("not_applicable", {}).items() if m in keep},
                       "budgets": {str(b): _cell_view(d["budgets"][str(b)], sel.methods, min_runs) for b in sel.budgets}}
    winner_map = {p: {str(b): problems[p]["budgets"][str(b)]["answer"]["winner"] for b in sel.budgets} for p in problems}
    e = doc["ecdf"]
    n = max(1, int(np.searchsorted(np.asarray(e["grid"], float), sel.budgets[-1] * 1.001, side="right")))
    shown = [m for m in sel.methods if m in e["fraction"]]
    ecdf = {"grid": e["grid"][:n], "target_gaps_pct": e["target_gaps_pct"],
            "fraction": {m: e["fraction"][m][:n] for m in shown},
            "wall": {"grid": e["wall"]["grid"], "fraction": {m: e["wall"]["fraction"][m] for m in shown}},
            "families": {m: e["families"][m] for m in shown}, "problems": list(doc["problems"]),
            "note": ecdf_note(doc, sel)}
    return {**doc, "budgets": list(sel.budgets), "problems": problems, "winner_map": winner_map,
            "summary": summary_sentences(winner_map, list(sel.budgets)), "ecdf": ecdf,
            "selection": {"problems": list(sel.problems), "methods": list(sel.methods), "budgets": list(sel.budgets)}}


def median_run_targets(view: dict) -> dict[str, Any]:
    """Per selected method and budget, the fraction of (problem, target) pairs that its median
    run reaches: ``median gap <= target gap``, over the view's problems where the method ran at
    that budget (``problems``: how many; ``fraction`` None where none), the ECDF's targets."""
    targets = np.asarray(view["ecdf"]["target_gaps_pct"], float)
    budgets = [str(b) for b in view["budgets"]]
    fraction: dict[str, list[float | None]] = {}
    counted: dict[str, list[int]] = {}
    for m in view["selection"]["methods"]:
        fraction[m], counted[m] = [], []
        for b in budgets:
            gaps = np.array([d["budgets"][b]["methods"][m]["median_gap_pct"] for d in view["problems"].values()
                             if m in d["budgets"][b]["methods"]], float)
            counted[m].append(int(len(gaps)))
            fraction[m].append(float((gaps[:, None] <= targets[None, :]).mean()) if len(gaps) else None)
    return {"budgets": [int(b) for b in budgets], "fraction": fraction, "problems": counted,
            "families": {m: _family(view, m) for m in fraction}}


def _family(view: dict, method: str) -> str:
    for d in view["problems"].values():
        for c in d["budgets"].values():
            if method in c["methods"]:
                return str(c["methods"][method]["family"])
    return str(view["ecdf"]["families"].get(method, "evolutionary"))


def median_run_figure(view: dict, path: Path) -> Path:
    """:func:`median_run_targets` against the budget, one line per method (its family's style)."""
    plt = pyplot()
    t = median_run_targets(view)
    cmap = plt.get_cmap("tab20")
    fig, ax = plt.subplots(figsize=(8.5, 4.2))
    for k, (m, fr) in enumerate(t["fraction"].items()):
        pts = [(b, f) for b, f in zip(t["budgets"], fr) if f is not None]
        if pts:
            ax.plot(*zip(*pts), marker="o", color=cmap(k % 20), linestyle=STYLES.get(t["families"][m], "--"), label=m)
    ax.set_xscale("log")
    ax.set_xticks(t["budgets"], [f"{b:,}" for b in t["budgets"]])
    ax.minorticks_off()
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("budget (evaluation-equivalents)")
    ax.set_ylabel("fraction of (problem, target) pairs")
    gaps = view["ecdf"]["target_gaps_pct"]
    ax.set_title(f"targets the median run reaches by each budget, over the {len(view['problems'])} selected problems "
                 f"(targets {gaps[0]:g} % to {gaps[-1]:g} %)", fontsize=9)
    ax.grid(alpha=0.3)
    if t["fraction"]:
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return path


def explore_figures(view: dict, out_dir: Path) -> list[Path]:
    """The winner map and the ECDF (:func:`~mixopt.studies.suite_report.suite_figures`) of the
    view, and the median run's targets (:func:`median_run_figure`), as PNG files in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    return [*suite_figures(view, out_dir), median_run_figure(view, out_dir / "suite_median_run_targets.png")]


def winner_table(view: dict) -> str:
    """The view's winner map as a Markdown table (problem x budget, the report's cell text)."""
    budgets = [str(b) for b in view["budgets"]]
    rows = [[p, *[cell_text(d["budgets"][b]["answer"]) for b in budgets]] for p, d in view["problems"].items()]
    return markdown_table(["problem", *[f"{int(b):,}" for b in budgets]], rows)
