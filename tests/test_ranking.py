"""The CI check of the optimiser ranking recorded in the committed full comparison."""

import json
from pathlib import Path

import pytest

from mixopt.commands.compare import CI_CHECK
from mixopt.studies.compare import analyse, build_study
from mixopt.harness.ranking_check import ranking_violations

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
