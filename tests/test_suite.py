"""The benchmark suite (mixopt.studies.suite): anytime declarations, the per-cell answer, the
winner map's sentences, and a small suite end to end on outside instances."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mixopt.commands import suite as command
from mixopt.optimisers import run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.peers import NATIVE_METHODS
from mixopt.studies import suite as SU
from mixopt.studies.reference_check import ReferenceBeaten

SMALL, LARGE = 300, 900


def _curve(rec, upto: int) -> list[tuple[int, float]]:
    h = rec.history
    return [(int(n), float(b)) for n, b in zip(h.nfev, h.best) if n <= upto]


def _anytime(method: str, problem, **options) -> bool:
    """A run at SMALL and one at LARGE (same seed) agree on every best-so-far entry up to SMALL;
    the small run's last entry may be a generation the budget cut short (the large run has no
    entry at that count then)."""
    a = run(problem, method, budget=SMALL, rng=7, **options)
    b = run(problem, method, budget=LARGE, rng=7, **options)
    ca, cb = _curve(a, SMALL), _curve(b, LARGE)
    if len(ca) < 2 or ca[:-1] != cb[:len(ca) - 1]:
        return False
    last = ca[-1]
    return last in cb or last[0] not in {n for n, _ in cb}


@pytest.mark.parametrize("method", sorted(SU.ANYTIME))
def test_a_method_declared_anytime_is(method):
    assert _anytime(method, tp.g04()), f"{method}: its run at {SMALL} is not the start of its run at {LARGE}"


@pytest.mark.parametrize("method", sorted(SU.ANYTIME & set(NATIVE_METHODS)))
def test_a_method_declared_anytime_is_so_with_its_own_constraint_handling(method):
    """The suite runs these with constraints="native" too, under the same declaration."""
    assert _anytime(method, tp.g04(), constraints="native")


@pytest.mark.parametrize("method", ["ga", "pygmo:ihs", "nevergrad:NGOpt"])
def test_the_anytime_check_catches_a_budget_dependent_method(method):
    assert method not in SU.ANYTIME
    assert not _anytime(method, tp.g04())


def _rec(method: str, fitness: float, nfev=(100, 200, 300), best=None, wall=1.0) -> dict:
    best = list(best if best is not None else [fitness] * len(nfev))
    return {"method": method, "fitness": fitness, "nfev": nfev[-1], "njev": 0, "wall_time_s": wall, "status": "success",
            "feasible": True, "history": {"nfev": list(nfev), "best": best, "extra": {}}, "task": {"run": 0}}


def test_a_run_serves_a_smaller_budget_through_its_history():
    r = _rec("de", 0.9, nfev=(100, 1000, 3000), best=[0.1, 0.5, 0.9])
    assert SU.at_budget(r, 1000, 1.0)[0] == 0.5
    assert SU.at_budget(r, 999, 1.0)[0] == 0.1
    assert SU.at_budget(r, 50, 1.0)[0] == -np.inf
    r["task"]["budget"] = 3000
    assert list(SU.cell_samples([r], [], 3000, 1.0)["de"]) == [0.9]
    assert SU.cell_samples([r], [], 10_000, 1.0) == {}  # a run capped at 3,000 is no run at 10,000


def test_the_cell_answer_names_the_family_of_the_smaller_median_gap():
    rng = np.random.default_rng(0)
    samples = {"ipopt-enum": 1.0 - rng.uniform(0, 0.001, 15), "de": 0.9 - rng.uniform(0, 0.01, 15),
               "pso": 0.85 - rng.uniform(0, 0.01, 3)}
    a = SU.cell_answer(samples, 1.0, 15)
    assert a["winner"] == "gradient" and a["champions"]["evolutionary"]["method"] == "de"
    assert a["margin_pct_points"] == pytest.approx(100 * (np.median(1 - samples["de"]) - np.median(1 - samples["ipopt-enum"])))
    assert a["p"] < 1e-4 and a["not_eligible"] == ["pso"]
    samples["de"] = 1.0 - rng.uniform(0, 0.0001, 15)  # the evolutionary champion now closer
    assert SU.cell_answer(samples, 1.0, 15)["winner"] == "evolutionary"
    only = SU.cell_answer({"de": samples["de"]}, 1.0, 15)
    assert only["winner"] is None and only["only_family"] == "evolutionary"


def test_the_sentences_follow_the_winner_map():
    wm = {"a": {"300": "evolutionary", "1000": "evolutionary", "3000": "gradient"},
          "b": {"300": "evolutionary", "1000": None, "3000": "gradient"}, "c": {"300": None, "1000": None, "3000": None}}
    s = SU.summary_sentences(wm, [300, 1000, 3000])
    assert s == ["from 300 to 1,000 evaluation-equivalents evolutionary wins on at least 1 of the 2 problems where both "
                 "families run", "at 3,000 evaluation-equivalents gradient wins on at least 2 of the 2 problems where "
                 "both families run"]
    wm["c"] = {"300": "gradient", "1000": None, "3000": None}  # with "a": one problem each at 300
    s = SU.summary_sentences({"a": wm["a"], "c": wm["c"]}, [300])
    assert s == ["at 300 evaluation-equivalents the families split the 2 problems where both run (1 each for the leaders)"]


def test_the_studies_split_anytime_from_budget_dependent_methods(tmp_path):
    studies = SU.build_studies(tmp_path, problems=["g6"], methods=["de", "ga", "sqp"], budgets=[300, 1000], runs=2)
    cells = [(c["budget"], sorted(s.settings["methods"]), len(s.tasks)) for c, s in studies]
    assert cells == [(None, ["de"], 2), (300, ["ga"], 2), (1000, ["ga"], 2)]  # sqp: no CasADi model on g6
    native = SU.build_studies(tmp_path, problems=["g6"], methods=["de", "pymoo:DE"], budgets=[300, 1000], runs=2)
    assert [(c["variant"], s.settings["methods"]) for c, s in native] == [(None, ["de", "pymoo:DE"]),
                                                                          ("native", ["pymoo:DE"])]
    assert {t.options.get("constraints") for t in native[1][1].tasks} == {"native"}
    assert {t.budget for _, s in studies[:1] for t in s.tasks} == {1000}
    capped = SU.build_studies(tmp_path, problems=["g6"], methods=["nevergrad:NGOpt"], budgets=[1000, 3000], runs=1,
                              native=False)
    assert [c["budget"] for c, _ in capped] == [1000]  # NGOpt's cap (2,000): not run at 3,000
    with pytest.raises(ValueError, match="unknown problem 'g99'"):
        SU.build_studies(tmp_path, problems=["g99"], methods=["de"], budgets=[300])
    with pytest.raises(ValueError, match="every budget must be >= 100"):
        SU.build_studies(tmp_path, problems=["g6"], methods=["de"], budgets=[50])


def test_a_small_suite_end_to_end(tmp_path, capsys):
    out = tmp_path / "suite"
    assert command.main(["--problems", "g6", "--methods", "de,ga,sqp", "--budgets", "300,1000", "--runs", "2",
                         "--out", str(out), "--no-progress", "--jobs", "1"]) == 0
    doc = json.loads((out / "suite.json").read_text())
    g6 = doc["problems"]["g6"]
    assert g6["not_applicable"] == {"sqp": "needs the problem's CasADi model, which an outside instance has not"}
    assert g6["reference_fitness"] == pytest.approx(6961.813875580135, rel=1e-9)
    assert sorted(g6["budgets"]["300"]["methods"]) == ["de", "ga"]
    assert doc["quick"] and (out / "suite_winner_map.png").stat().st_size > 0 and (out / "suite_ecdf.png").is_file()
    assert "| g6 | - | - |" in (out / "suite.md").read_text()
    # a method the suite leaves out is named with its reason, never dropped silently
    assert set(doc["left_out"]) == {"egobox:Egor"} and "`egobox:Egor`: a kriging refit" in (out / "suite.md").read_text()
    # a reference below what the runs reached is refused, by how much
    cells = [(c, s.results(), s.settings) for c, s in SU.build_studies(out / "runs", problems=["g6"], methods=["de", "ga"],
                                                                         budgets=[300, 1000], runs=2)]
    best = max(r["fitness"] for _, recs, _ in cells for r in recs)
    with pytest.raises(ReferenceBeaten, match="above"):
        SU.analyse(cells, {"g6": (best - 0.01 * abs(best), "test")}, [300, 1000])


def test_the_pressure_vessel_reference_is_pymoos_front_and_says_why_its_design_differs(tmp_path):
    """pymoo's pressure vessel publishes the continuous version's optimum (5885.3) beside the
    integer version's design (f = 6059.71); the reference is the front, and its source says so."""
    f_ref, source = SU.reference_fitness("pressure_vessel", tmp_path)
    assert f_ref == -5885.3 and "note: f = 6059.71" in source and "pareto_front()" in source
    # the continuous version's optimum (Coello and Montes 2002's design, to 7 digits) lies within
    # 1e-4 of it, and just above: no run can beat the reference
    problem = SU.suite_problem("pressure_vessel")
    ev = problem.evaluate(np.array([[0.7781686 / 0.0625, 0.3846491 / 0.0625, 40.3196187, 200.0]]))
    assert ev.objectives[0, 0] == pytest.approx(5885.3, rel=1e-4) and ev.objectives[0, 0] > 5885.3
    assert ev.violation[0] < 1e-7
