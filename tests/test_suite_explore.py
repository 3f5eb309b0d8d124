"""A chosen part of the suite from its document (mixopt.studies.suite_explore): the per-cell
answers among chosen methods agree with the suite's own analysis of those methods' runs, the
winner map and its sentences follow chosen problems and budgets, the ECDF says what it is
over, and a missing document is named with the command that makes it."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mixopt.studies import suite as SU
from mixopt.studies import suite_explore as SX

BUDGETS = [300, 1000, 3000]
PROBLEMS = ["mixing_arm", "mixing_arm_heavy_load", "g6"]  # two with a CasADi model, one outside instance
ANYTIME = ["de", "pso"]  # one run at the largest budget serves all
AT_BUDGET = ["ga", "sqp", "ipopt-enum", "memetic"]  # a run per budget
RUNS, FEW, MIN_RUNS = 7, 4, 6  # pso has FEW runs: never a champion
#: per problem and method, the median gap (%) at each budget the synthetic runs are drawn around:
#: the gradient methods win at large budgets on the mixing arm, the evolutionary ones at small
QUALITY = {"mixing_arm": {"de": (4, 2, 1.5), "pso": (1, 0.5, 0.1), "ga": (6, 3, 2), "sqp": (9, 1, 0.2),
                          "ipopt-enum": (12, 0.8, 0.3), "memetic": (5, 1, 0.4)},
           "mixing_arm_heavy_load": {"de": (3, 1, 0.5), "pso": (2, 1, 1), "ga": (2, 1.5, 1), "sqp": (8, 6, 0.1),
                                     "ipopt-enum": (7, 0.7, 0.3), "memetic": (6, 2, 1)},
           "g6": {"de": (20, 5, 1), "pso": (30, 10, 2), "ga": (25, 8, 3)}}


def _record(method: str, run: int, nfev: list[int], gaps: list[float], f_ref: float) -> dict:
    best = list(np.maximum.accumulate([f_ref * (1 - g / 100) for g in gaps]))
    return {"method": method, "fitness": best[-1], "nfev": nfev[-1], "njev": 0, "wall_time_s": 0.01 * nfev[-1],
            "status": "success", "feasible": True, "history": {"nfev": nfev, "best": best, "extra": {}},
            "task": {"run": run, "budget": int(max(nfev))}}  # a run serves budgets up to its own


def _cells(seed: int = 0) -> tuple[list, dict]:
    rng = np.random.default_rng(seed)
    cells, refs = [], {}
    for p in PROBLEMS:
        f_ref = 1.0 + PROBLEMS.index(p)
        refs[p] = (f_ref, "test")
        q = QUALITY[p]
        settings = {"cost_ratio": 1.0, "methods": [m for m in q]}
        anytime = [_record(m, r, BUDGETS, [g * rng.uniform(0.7, 1.3) for g in q[m]], f_ref)
                   for m in ANYTIME if m in q for r in range(FEW if m == "pso" else RUNS)]
        cells.append(({"problem": p, "budget": None, "variant": None}, anytime, settings))
        for k, b in enumerate(BUDGETS):
            at = [_record(m, r, [b], [q[m][k] * rng.uniform(0.7, 1.3)], f_ref)
                  for m in AT_BUDGET if m in q for r in range(RUNS)]
            cells.append(({"problem": p, "budget": b, "variant": None}, at, settings))
    return cells, refs


def _analyse(cells, refs, *, methods=None, problems=None, budgets=BUDGETS) -> dict:
    keep = [(c, [r for r in recs if methods is None or r["method"] in methods], s) for c, recs, s in cells
            if problems is None or c["problem"] in problems]
    return SU.analyse(keep, {p: refs[p] for p in {c["problem"] for c, _, _ in keep}}, budgets,
                      min_champion_runs=MIN_RUNS)


@pytest.fixture(scope="module")
def suite():
    cells, refs = _cells()
    doc = json.loads(json.dumps(_analyse(cells, refs)))  # as the notebook reads it
    return cells, refs, doc


SUBSETS = [["de", "pso", "ga", "sqp", "ipopt-enum", "memetic"], ["de", "sqp"], ["ga", "ipopt-enum", "memetic"],
           ["pso", "sqp"], ["de", "ga"], ["memetic", "ipopt-enum"], ["sqp"]]


@pytest.mark.parametrize("methods", SUBSETS, ids="+".join)
def test_the_answers_among_chosen_methods_are_the_analysis_of_their_runs(suite, methods):
    cells, refs, doc = suite
    fresh = _analyse(cells, refs, methods=methods)
    view = SX.select(doc, SX.selection(doc, methods=methods))
    for p in PROBLEMS:
        for b in map(str, BUDGETS):
            assert view["problems"][p]["budgets"][b]["answer"] == fresh["problems"][p]["budgets"][b]["answer"], (p, b)
    assert view["winner_map"] == fresh["winner_map"] and view["summary"] == fresh["summary"]


def test_the_synthetic_suite_has_answers_that_a_choice_of_methods_changes(suite):
    """Without this the agreement above could hold because nothing was decided."""
    _, _, doc = suite
    winners = {w for row in doc["winner_map"].values() for w in row.values()}
    assert {"gradient", "evolutionary", None} <= winners
    assert doc["problems"]["g6"]["budgets"]["300"]["answer"]["only_family"] == "evolutionary"
    assert doc["problems"]["mixing_arm"]["budgets"]["3000"]["answer"]["not_eligible"] == ["pso"]
    view = SX.select(doc, SX.selection(doc, methods=["ga", "ipopt-enum", "memetic"]))
    changed = [(p, b) for p in PROBLEMS for b in map(str, BUDGETS)
               if view["problems"][p]["budgets"][b]["answer"] != doc["problems"][p]["budgets"][b]["answer"]]
    assert changed


def test_a_recomputed_answer_takes_the_champions_p_from_the_pairwise_table(suite):
    _, _, doc = suite
    cell = doc["problems"]["mixing_arm"]["budgets"]["3000"]
    a = SX.answer_from_document(cell, ["ga", "sqp"], MIN_RUNS)
    row = next(r for r in cell["pairwise"] if {r["a"], r["b"]} == {"ga", "sqp"})
    assert a["winner"] == "gradient" and a["p"] == row["p"] and a["p"] != row["p_holm"]
    assert a["margin_pct_points"] == pytest.approx(cell["methods"]["ga"]["median_gap_pct"]
                                                   - cell["methods"]["sqp"]["median_gap_pct"], rel=1e-12)
    broken = {**cell, "pairwise": [r for r in cell["pairwise"] if {r["a"], r["b"]} != {"ga", "sqp"}]}
    with pytest.raises(ValueError, match=r"no pairwise test of \['ga', 'sqp'\]"):
        SX.answer_from_document(broken, ["ga", "sqp"], MIN_RUNS)


def test_the_winner_map_and_sentences_follow_chosen_problems_and_budgets(suite):
    cells, refs, doc = suite
    problems, budgets = ["mixing_arm", "g6"], [1000, 3000]
    view = SX.select(doc, SX.selection(doc, problems=problems, budget_range=(500, 5000)))
    fresh = _analyse(cells, refs, problems=problems, budgets=budgets)
    assert list(view["problems"]) == problems and view["budgets"] == budgets
    assert view["winner_map"] == fresh["winner_map"] and view["summary"] == fresh["summary"]
    assert all(list(d["budgets"]) == ["1000", "3000"] for d in view["problems"].values())


def test_the_ecdf_is_the_documents_for_the_chosen_methods_up_to_the_largest_budget(suite):
    _, _, doc = suite
    view = SX.select(doc, SX.selection(doc, methods=["de", "sqp"], budget_range=(300, 1000)))
    e, full = view["ecdf"], doc["ecdf"]
    assert sorted(e["fraction"]) == ["de", "sqp"] and sorted(e["wall"]["fraction"]) == ["de", "sqp"]
    n = len(e["grid"])
    assert 0 < n < len(full["grid"]) and e["grid"][-1] <= 1000 * 1.001 < full["grid"][n]
    assert e["fraction"]["de"] == full["fraction"]["de"][:n] and e["wall"]["fraction"]["sqp"] == full["wall"]["fraction"]["sqp"]
    assert e["note"] == ("The ECDF is over the 3 selected problems, up to 1,000 evaluation-equivalents. The curves of "
                         "sqp, whose runs depend on their budget, are of their runs at 3,000, cut short; their runs at "
                         "the selected budgets are in the winner map and the median run's targets.")
    whole = SX.select(doc, SX.selection(doc, methods=["de", "sqp"]))["ecdf"]
    assert whole["note"] == "The ECDF is over the 3 selected problems, up to 3,000 evaluation-equivalents."
    assert whole["fraction"] == {m: full["fraction"][m] for m in ("de", "sqp")}


def test_the_ecdf_says_when_it_is_over_more_problems_than_chosen(suite):
    _, _, doc = suite
    view = SX.select(doc, SX.selection(doc, problems=["g6"]))
    assert view["ecdf"]["problems"] == PROBLEMS
    assert view["ecdf"]["note"].startswith("The ECDF is over all 3 problems of the suite document, not only the 1 selected")


def test_the_median_runs_targets_count_problem_target_pairs():
    def cell(gap):
        return {"methods": {"de": {"median_gap_pct": gap, "family": "evolutionary", "runs": 5}}}

    view = {"budgets": [300, 1000], "ecdf": {"target_gaps_pct": [10.0, 1.0, 0.1], "families": {}},
            "selection": {"methods": ["de", "sqp"]},
            "problems": {"a": {"budgets": {"300": cell(5.0), "1000": cell(0.5)}},
                         "b": {"budgets": {"300": cell(50.0), "1000": {"methods": {}}}}}}
    t = SX.median_run_targets(view)
    # at 300: a reaches the 10 % target, b none: 1 of 6 pairs; at 1,000 only a ran: 2 of its 3 targets
    assert t["fraction"]["de"] == [pytest.approx(1 / 6), pytest.approx(2 / 3)] and t["problems"]["de"] == [2, 1]
    assert t["fraction"]["sqp"] == [None, None] and t["problems"]["sqp"] == [0, 0]
    assert t["families"]["de"] == "evolutionary"


def test_the_median_runs_targets_of_the_suite_rise_with_the_budget(suite):
    _, _, doc = suite
    t = SX.median_run_targets(SX.select(doc, SX.selection(doc)))
    assert t["budgets"] == BUDGETS and t["problems"]["sqp"] == [2, 2, 2] and t["problems"]["de"] == [3, 3, 3]
    assert all(math.isfinite(f) and 0 <= f <= 1 for fr in t["fraction"].values() for f in fr)
    assert t["fraction"]["de"] == sorted(t["fraction"]["de"]) and t["fraction"]["sqp"][0] < t["fraction"]["sqp"][-1]


def test_a_selection_names_what_it_cannot_pick(suite):
    _, _, doc = suite
    with pytest.raises(ValueError, match=r"problems \['g99'\] are not in the suite document; it has \['mixing_arm'"):
        SX.selection(doc, problems=["g6", "g99"])
    with pytest.raises(ValueError, match="no methods chosen"):
        SX.selection(doc, methods=[])
    with pytest.raises(ValueError, match="did you swap the limits"):
        SX.selection(doc, budget_range=(3000, 300))
    with pytest.raises(ValueError, match=r"no budget of the suite lies in \(400, 900\); its budgets are \[300, 1000, 3000\]"):
        SX.selection(doc, budget_range=(400, 900))
    sel = SX.selection(doc, problems="g6", methods=["sqp", "de"], budget_range=(1000, 1000))
    assert sel == SX.Selection(("g6",), ("de", "sqp"), (1000,))
    assert SX.choices(doc)["methods"] == sorted(QUALITY["mixing_arm"])


def test_the_figures_and_the_table_of_a_view(suite, tmp_path):
    _, _, doc = suite
    view = SX.select(doc, SX.selection(doc, methods=["de", "ga", "sqp", "ipopt-enum"], budget_range=(1000, 3000)))
    paths = SX.explore_figures(view, tmp_path / "figs")
    assert [p.name for p in paths] == ["suite_winner_map.png", "suite_ecdf.png", "suite_median_run_targets.png"]
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in paths)
    table = SX.winner_table(view).splitlines()
    assert table[0] == "| problem | 1,000 | 3,000 |" and table[-1] == "| g6 | (evolutionary only) | (evolutionary only) |"
    assert any(row.startswith("| mixing_arm | ") and "gradient +" in row for row in table)


def test_the_suite_document_is_found_or_named_with_its_command(tmp_path):
    committed = tmp_path / "results" / "suite.json"
    with pytest.raises(SX.SuiteMissing) as e:
        SX.suite_path({}, committed)
    msg = str(e.value)
    assert msg.startswith(f"No suite document at {committed}: make it with `python3 tasks.py run suite`")
    assert "`python3 tasks.py run suite --quick`" in msg and f"{SX.ENV}=" in msg
    assert e.value._render_traceback_() == [msg]  # a notebook shows the sentence, no traceback
    committed.parent.mkdir()
    committed.write_text("{}")
    assert SX.suite_path({}, committed) == committed
    other = tmp_path / "other"
    with pytest.raises(SX.SuiteMissing, match=f"No suite document at {other / 'suite.json'} \\(named by {SX.ENV}\\)"):
        other.mkdir()
        SX.suite_path({SX.ENV: str(other)}, committed)  # named but absent: not the committed one instead
    (other / "suite.json").write_text("{}")
    assert SX.suite_path({SX.ENV: str(other)}, committed) == other / "suite.json"
    assert SX.suite_path({SX.ENV: str(other / "suite.json")}, committed) == other / "suite.json"
