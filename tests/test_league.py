"""The extended suite (the league): tasks, accounting axes, the computed answer, outputs."""

from __future__ import annotations

import importlib.metadata as md
import json

import numpy as np
import pytest
from test_faults import fake_record

import mixopt.harness.runner as runner
from mixopt.commands.compare import main as compare_main
from mixopt.harness.ranking_check import ranking_violations
from mixopt.optimisers.testproblems import MaterialTrap, material_trap
from mixopt.studies import league as L
from mixopt.studies.league_figures import league_figures
from mixopt.studies.league_report import RUN_FIELDS, document, write_outputs

F_REF = MaterialTrap.optimum_fitness  # -0.2: a non-zero optimum, so relative gaps are defined
REF = {"reference": {"fitness": F_REF}}
TINY = dict(methods=("ga", "sqp", "ipopt-enum", "pymoo:DE"), runs=3, peer_runs=2, budget=400, cost_ratio=2.0,
            factory=material_trap, min_champion_runs=1)  # too few runs for a champion: lowered to test the answer


def fake(method, run, finals, *, nfev=1000, njev=0, wall=1.0, wall_column=False, feasible=True):
    """A finished run record whose best-so-far climbs linearly to ``finals`` over ``nfev``."""
    steps = np.linspace(0, 1, 5)
    h = {"gen": list(range(5)), "nfev": [int(v) for v in steps * nfev], "best": [F_REF * 3 + (finals - 3 * F_REF) * s
                                                                                 for s in steps],
         "mean": [0.0] * 5, "extra": {"njev": [int(v) for v in steps * njev]}}
    if wall_column:
        h["extra"]["wall_s"] = [wall * s ** 2 for s in steps]
    return {"method": method, "task": {"run": run, "seed": run}, "status": 0, "fitness": finals, "feasible": feasible,
            "nfev": nfev, "njev": njev, "wall_time_s": wall, "eval_time_s": 0.5 * wall, "history": h, "design": {}}


def settings(methods, runs=4, budget=1000, ratio=2.0):
    return {"methods": list(methods), "runs": {m: runs for m in methods}, "budget": budget, "cost_ratio": ratio,
            "seed": 0}


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("league")
    st = L.build_study(root / "runs", **TINY)
    recs = st.run(jobs=1, progress=False)
    analysis = L.analyse(recs, st.settings, REF)
    paths = write_outputs(document(analysis, recs, quick=True, study_wall_time_s=1.0, jobs=1), root / "out")
    return st, recs, analysis, paths, root / "out"


def test_tasks_follow_the_suite_rules():
    st = L.build_study("/nonexistent", cost_ratio=3.5, methods=("ga", "sqp", "ipopt-enum", "memetic", "pygmo:sade"),
                       runs=3, peer_runs=2)
    by = {(t.method, t.run): t for t in st.tasks}
    assert by[("ga", 0)].options == {"exact_budget": True}
    assert by[("sqp", 0)].options == {"start": "baseline"} and by[("sqp", 1)].options == {"start": "random"}
    assert by[("ipopt-enum", 2)].options["cost_ratio"] == 3.5 and by[("memetic", 0)].options["cost_ratio"] == 3.5
    assert len([t for t in st.tasks if t.method == "pygmo:sade"]) == 2
    assert len([t for t in st.tasks if t.method == "ga"]) == 3
    assert st.settings["cost_ratio"] == 3.5
    # the ratio is a setting: another ratio is another study
    assert L.build_study("/nonexistent", cost_ratio=3.6, methods=("ga",), runs=1).key != \
        L.build_study("/nonexistent", cost_ratio=3.5, methods=("ga",), runs=1).key
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="cost_ratio"):
            L.build_study("/nonexistent", cost_ratio=bad)
    with pytest.raises(ValueError, match="peer_runs"):
        L.build_study("/nonexistent", cost_ratio=1.0, peer_runs=0)


def test_a_new_cost_ratio_recomputes_only_the_runs_whose_task_carries_it(tmp_path, monkeypatch):
    """A re-measured ratio is another league (another folder), but only the methods that take a
    ``cost_ratio`` option have other tasks: every other finished run is taken from the sibling."""
    computed: list[str] = []
    monkeypatch.setattr(runner, "execute", lambda task, factory: computed.append(task.name) or fake_record(task))
    kw = dict(methods=("ga", "sqp", "ipopt-enum"), runs=1, budget=400, factory=material_trap)
    L.build_study(tmp_path, cost_ratio=2.0, **kw).run(jobs=1, progress=False)
    assert sorted(computed) == ["ga-000", "ipopt-enum-000", "sqp-000"]
    computed.clear()
    again = L.build_study(tmp_path, cost_ratio=2.5, **kw)
    recs = again.run(jobs=1, progress=False)
    assert computed == ["ipopt-enum-000"] and len(recs) == 3
    assert next(r for r in recs if r["method"] == "ipopt-enum")["task"]["options"]["cost_ratio"] == 2.5


def test_cost_axes_convert_gradients_and_interpolate_time():
    r = fake("ipopt-enum", 0, F_REF, nfev=100, njev=50, wall=2.0)
    eq, wall, best = L.cost_axes(r, 3.0)
    assert eq[-1] == pytest.approx(100 + 3 * 50)
    # no wall column: linear in nfev
    np.testing.assert_allclose(wall[:-1], 2.0 * np.asarray(r["history"]["nfev"]) / 100)
    r2 = fake("ipopt-enum", 0, F_REF, nfev=100, njev=50, wall=2.0, wall_column=True)
    _, wall2, _ = L.cost_axes(r2, 3.0)
    np.testing.assert_allclose(wall2[:-1], r2["history"]["extra"]["wall_s"])
    assert best[-1] == F_REF


@pytest.mark.parametrize("gradient_wins", (True, False))
def test_the_answer_is_computed_from_the_runs(gradient_wins):
    good, poor = F_REF * 1.0001, F_REF * 1.2  # gaps 0.01 % and 20 %
    n = L.MIN_CHAMPION_RUNS
    recs = [fake("ipopt-enum", i, good if gradient_wins else poor, wall=5.0) for i in range(n)]
    recs += [fake("ga", i, poor if gradient_wins else good, wall=1.0) for i in range(n)]
    a = L.analyse(recs, settings(("ipopt-enum", "ga"), runs=n), REF)
    r = a["answer"]["equal_evaluations"]
    assert r["winner"] == ("gradient" if gradient_wins else "evolutionary")
    assert r["margin_pct_points"] == pytest.approx(20 - 0.01, rel=1e-6)
    assert r["champions"]["gradient"]["method"] == "ipopt-enum" and r["champions"]["evolutionary"]["method"] == "ga"
    # at the GA's median wall time (1 s) the 5 s gradient runs have climbed a fifth of the way
    w = a["answer"]["equal_wall_time"]
    assert a["equal_wall_s"] == 1.0
    assert w["champions"]["gradient"]["median_gap_pct"] > r["champions"]["gradient"]["median_gap_pct"]
    assert w["winner"] == "evolutionary"


def test_no_champion_on_fewer_runs_than_the_floor():
    n = L.MIN_CHAMPION_RUNS
    recs = [fake("ipopt-enum", i, F_REF, wall=5.0) for i in range(n)]
    recs += [fake("ga", i, F_REF * 1.2) for i in range(n - 1)] + [fake("pymoo:DE", i, F_REF * 1.1) for i in range(2)]
    st = settings(("ipopt-enum", "ga", "pymoo:DE"), runs=n)
    st["runs"].update({"ga": n - 1, "pymoo:DE": 2})
    r = L.analyse(recs, st, REF)["answer"]["equal_evaluations"]
    assert r["winner"] is None and "evolutionary" not in r["champions"]
    assert r["champions"]["gradient"]["method"] == "ipopt-enum" and r["not_eligible"] == ["ga", "pymoo:DE"]
    recs.append(fake("ga", n - 1, F_REF * 1.2))
    st["runs"]["ga"] = n
    r = L.analyse(recs, st, REF)["answer"]["equal_evaluations"]
    assert r["winner"] == "gradient" and r["champions"]["evolutionary"]["method"] == "ga"  # DE, 2 runs, not eligible


def test_ert_and_gaps_per_method():
    recs = [fake("ga", 0, F_REF, nfev=1000), fake("ga", 1, F_REF * 1.5, nfev=1000)]
    a = L.analyse(recs, settings(("ga",), runs=2), REF)
    p = a["per_method"]["ga"]
    assert p["gap_pct"]["best"] == pytest.approx(0) and p["gap_pct"]["worst"] == pytest.approx(50)
    # run 0 reaches 0.1 % at its last history point (1000), run 1 never: (1000 + 1000) / 1
    assert p["ert"]["0.1"]["eq"] == pytest.approx(2000)
    assert p["overhead_per_eval_s"] == pytest.approx(0.5 / 1000)
    with pytest.raises(ValueError, match="no finished result"):
        L.analyse(recs, settings(("ga",), runs=3), REF)
    with pytest.raises(ValueError, match="reference"):
        L.analyse(recs, settings(("ga",), runs=2), None)


def test_league_json_holds_one_record_per_run(tiny):
    st, recs, analysis, paths, out = tiny
    doc = json.loads((out / "league.json").read_text())
    assert len(doc["runs"]) == len(st.tasks) == 3 * 3 + 2
    for r in doc["runs"]:
        assert set(RUN_FIELDS) <= set(r), set(RUN_FIELDS) - set(r)
        assert r["reference_fitness"] == F_REF
        assert r["evaluation_equivalents"] <= TINY["budget"] + 1e-9
    de = [r for r in doc["runs"] if r["method"] == "pymoo:DE"]
    assert {(r["library"], r["library_version"]) for r in de} == {("pymoo", md.version("pymoo"))}
    assert doc["cost_ratio"] == TINY["cost_ratio"] and doc["settings"]["cost_ratio"] == TINY["cost_ratio"]
    assert any(r["njev"] > 0 for r in doc["runs"] if r["method"] == "ipopt-enum")


def test_league_md_opens_with_the_computed_answer(tiny):
    _, _, analysis, _, out = tiny
    text = (out / "league.md").read_text().splitlines()
    assert text[0].startswith("# League") and text[2].startswith("**Answer.**")
    opening = "\n".join(text[:8])
    for axis in ("equal_evaluations", "equal_wall_time"):
        r = analysis["answer"][axis]
        assert r["winner"] is not None
        word = "tie" if r["winner"] == "tie" else f"**{r['winner']}** family wins"
        assert word in opening
        assert r["champions"]["gradient"]["method"] in opening and r["champions"]["evolutionary"]["method"] in opening


def test_ecdf_figure_has_data(tiny):
    _, _, analysis, paths, out = tiny
    assert (out / "league_ecdf.png").stat().st_size > 10_000 and (out / "league_boxplot.png").is_file()
    e = analysis["ecdf"]
    assert len(e["targets"]) == L.N_TARGETS and e["target_gaps_pct"][0] == pytest.approx(30)
    assert e["target_gaps_pct"][-1] == pytest.approx(0.01)
    assert max(max(f) for f in e["eq"]["fraction"].values()) > 0
    assert max(max(f) for f in e["wall"]["fraction"].values()) > 0


def test_an_empty_ecdf_is_refused(tiny, tmp_path):
    _, _, analysis, _, out = tiny
    doc = json.loads((out / "league.json").read_text())
    for key in ("eq", "wall"):
        doc["ecdf"][key]["fraction"] = {m: [0.0] * len(f) for m, f in doc["ecdf"][key]["fraction"].items()}
    with pytest.raises(ValueError, match="empty"):
        league_figures(doc, tmp_path)


@pytest.mark.parametrize("argv, msg", [(["--peer-runs", "3"], "--suite extended only"),
                                       (["--suite", "extended", "--peer-runs", "0"], "--peer-runs must be >= 1"),
                                       (["--suite", "extended", "--methods", "ga,nope"], "unknown method"),
                                       (["--suite", "extended", "--runs", "0"], "--runs must be >= 1")])
def test_cli_rejects_bad_arguments(argv, msg, capsys, tmp_path):
    assert compare_main([*argv, "--out", str(tmp_path), "--no-progress"]) == 2
    assert msg in capsys.readouterr().err


def test_the_ranking_check_covers_the_league_and_catches_a_crippled_method(tmp_path):
    """The CI ranking check on league analyses (tests/test_ranking.py runs it against the
    committed league): a "committed" tiny league and a fresh one with another seed agree; the
    fresh one with ipopt-enum crippled (:data:`mixopt.studies.league.CRIPPLED`) is caught."""
    kw = dict(TINY, methods=("ga", "ipopt-enum"), runs=6, budget=300)
    committed = L.build_study(tmp_path / "a", **kw, seed=11)
    committed = L.analyse(committed.run(jobs=1, progress=False), committed.settings, REF)
    assert any(r["better"] == "ipopt-enum" and r["p_holm"] < 0.01 for r in committed["pairwise"])
    fresh = L.build_study(tmp_path / "b", **dict(kw, runs=3), seed=12)
    recs = fresh.run(jobs=1, progress=False)
    assert ranking_violations(committed, L.analyse(recs, fresh.settings, REF)) == []
    bad = L.build_study(tmp_path / "b", **dict(kw, runs=3, methods=("ipopt-enum",)), seed=12,
                        options={"ipopt-enum": L.CRIPPLED["ipopt-enum"]})
    mixed = bad.run(jobs=1, progress=False) + [r for r in recs if r["method"] != "ipopt-enum"]
    problems = ranking_violations(committed, L.analyse(mixed, fresh.settings, REF))
    assert any(p.startswith("ipopt-enum beat ga") for p in problems), problems


def test_time_to_target_is_the_median_first_hit():
    # best climbs linearly from 3 F_ref to F_ref over 5 history points (F_ref < 0): the 1 % and
    # 0.1 % targets are first met at the last history point, at the run's wall time
    runs = [fake("ipopt-enum", i, F_REF, wall=w, wall_column=True) for i, w in enumerate((1.0, 2.0, 4.0))]
    t = L.time_to_target([L.cost_axes(r, 2.0) for r in runs], F_REF)
    assert t["0.1"]["median_wall_s"] == pytest.approx(2.0) and t["0.1"]["reached"] == 1.0
    assert t["0.1"]["median_eq"] == pytest.approx(1000.0)
    # two of three runs stop 10 % short: the median is unreached
    short = [fake("ga", i, F_REF * 1.1, wall=1.0) for i in range(2)] + runs[:1]
    t = L.time_to_target([L.cost_axes(r, 2.0) for r in short], F_REF)
    assert t["1"]["median_wall_s"] == np.inf and t["1"]["reached"] == pytest.approx(1 / 3)


def test_time_to_target_command_reads_the_league(tiny, capsys, tmp_path):
    from mixopt.commands import time_to_target as T

    _, _, analysis, paths, out = tiny
    assert T.main(["--league", str(out / "league.json"), "--json", str(tmp_path / "t.json")]) == 0
    printed = capsys.readouterr().out
    assert "| ipopt-enum |" in printed and "median s to 0.1 %" in printed
    got = json.loads((tmp_path / "t.json").read_text())["per_method"]
    for m in TINY["methods"]:
        assert got[m]["time_to_target"] == analysis["per_method"][m]["time_to_target"]
    assert T.main(["--league", str(tmp_path / "none.json")]) == 2
