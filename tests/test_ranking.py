"""The CI check of the optimiser ranking recorded in the committed full comparison."""

import json
from pathlib import Path

import numpy as np
import pytest

from mixopt.commands.compare import CI_CHECK
from mixopt.harness.ranking_check import ranking_violations
from mixopt.harness.statistics import pairwise
from mixopt.studies import league
from mixopt.studies.compare import analyse, build_study

COMMITTED = Path(__file__).resolve().parents[1] / "results" / "compare.json"
pytestmark = pytest.mark.slow  # two studies at the full budget: about a minute on 2 cores


@pytest.fixture(scope="module")
def committed():
    doc = json.loads(COMMITTED.read_text())
    return {k: doc[k] for k in ("per_method", "pairwise", "settings")}


@pytest.fixture(scope="module")
def fresh(tmp_path_factory, committed):
    root = tmp_path_factory.mktemp("ranking")
    st = build_study(root, methods=tuple(committed["settings"]["methods"]), **CI_CHECK)
    return st, st.run(jobs=2, progress=False), root


def test_fresh_study_keeps_the_committed_ranking(committed, fresh):
    st, records, _ = fresh
    problems = ranking_violations(committed, analyse(records, st.settings))
    assert problems == []


def test_the_check_catches_a_crippled_optimiser(committed, fresh):
    """The GA with crossover and mutation switched off must be caught."""
    st, records, root = fresh
    assert any(r["p_holm"] < 0.01 and "ga" in (r["a"], r["b"]) for r in committed["pairwise"])
    crippled = build_study(root, methods=("ga",), **CI_CHECK, options={"ga": {"pc": 0.0, "pm": 0.0}})
    recs = crippled.run(jobs=2, progress=False) + [r for r in records if r["method"] != "ga"]
    problems = ranking_violations(committed, analyse(recs, st.settings))
    assert any(p.startswith("ga beat") for p in problems), problems


# -- the extended suite (the league), in its quick CI variant -------------------------------------
LEAGUE = COMMITTED.with_name("league.json")


@pytest.fixture(scope="module")
def committed_league():
    if not LEAGUE.is_file():  # the lead commits it with the full extended study
        pytest.skip(f"{LEAGUE} is not committed yet: run python3 tasks.py run compare --suite extended")
    doc = json.loads(LEAGUE.read_text())
    # the pairs among the quick variant's methods, Holm-corrected within that family (the
    # league's own table corrects over every pair of its 18 methods)
    ci = league.CI_CHECK["methods"]
    finals = {m: np.array([r["fitness"] for r in doc["runs"] if r["method"] == m], float) for m in ci}
    return {"pairwise": pairwise(finals), "settings": doc["settings"], "reference_fitness": doc["reference_fitness"]}


@pytest.fixture(scope="module")
def fresh_league(tmp_path_factory, committed_league):
    root = tmp_path_factory.mktemp("league_ranking")
    # the committed study's cost ratio: the same accounting as the ranking it is checked against
    st = league.build_study(root, cost_ratio=committed_league["settings"]["cost_ratio"], **league.CI_CHECK)
    recs = st.run(jobs=2, progress=False)
    return st, recs, root


def test_fresh_league_keeps_the_committed_ranking(committed_league, fresh_league):
    st, recs, _ = fresh_league
    ref = {"reference": {"fitness": committed_league["reference_fitness"]}}
    assert ranking_violations(committed_league, league.analyse(recs, st.settings, ref)) == []


def test_the_league_check_catches_a_crippled_method(committed_league, fresh_league):
    """The method of the quick variant that significantly beats another in the committed league,
    with its search switched off (:data:`mixopt.studies.league.CRIPPLED`), must be caught."""
    st, recs, root = fresh_league
    ci = set(league.CI_CHECK["methods"])
    winners = {r["better"] for r in committed_league["pairwise"]
               if r["p_holm"] < 0.01 and {r["a"], r["b"]} <= ci and r["better"]}
    target = next((m for m in league.CRIPPLED if m in winners), None)
    assert target is not None, f"no crippable method among the committed league's winners {sorted(winners)}"
    kw = {**league.CI_CHECK, "methods": (target,)}
    crippled = league.build_study(root, cost_ratio=committed_league["settings"]["cost_ratio"], **kw,
                                  options={target: league.CRIPPLED[target]})
    mixed = crippled.run(jobs=2, progress=False) + [r for r in recs if r["method"] != target]
    ref = {"reference": {"fitness": committed_league["reference_fitness"]}}
    problems = ranking_violations(committed_league, league.analyse(mixed, st.settings, ref))
    assert any(p.startswith(f"{target} beat") for p in problems), problems
