"""The CI check of the suite's rankings (mixopt.studies.suite.suite_violations): a quick variant
against the committed results/suite.json, and a sabotage test that shows the check failing."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from mixopt.studies import suite as SU

COMMITTED = Path(__file__).resolve().parents[1] / "results" / "suite.json"

pytestmark = pytest.mark.slow  # three small suites, about 3 minutes of one core: CI runs it


def _suite(root, **over) -> dict:
    kw = {k: v for k, v in SU.CI_CHECK.items()}
    kw.update(over)
    cells = SU.compute(root, **kw)
    refs = {p: SU.reference_fitness(p, root) for p in kw["problems"]}
    return SU.analyse(cells, refs, kw["budgets"], methods=kw["methods"], min_champion_runs=kw["runs"])


@pytest.fixture(scope="module")
def fresh(tmp_path_factory):
    return _suite(tmp_path_factory.mktemp("suite_fresh"))


def test_fresh_suite_keeps_the_committed_ranking(fresh):
    if not COMMITTED.exists():
        pytest.skip("results/suite.json is not committed yet (issue 30: the full suite is computed across sessions)")
    committed = json.loads(COMMITTED.read_text())
    assert SU.suite_violations(committed, fresh) == []


@pytest.fixture(scope="module")
def committed_like(tmp_path_factory):
    """A stand-in for the committed suite on the CI check's cells: 15 runs (the committed
    suite's floor), another seed."""
    return _suite(tmp_path_factory.mktemp("suite_committed_like"), runs=15, seed=3)


def test_an_honest_rerun_passes_the_check(committed_like, fresh):
    assert SU.suite_violations(committed_like, fresh) == []


def test_the_suite_check_catches_a_crippled_method(committed_like, tmp_path):
    crippled = _suite(tmp_path, options={"ga": SU.CRIPPLED["ga"]})
    found = SU.suite_violations(committed_like, crippled)
    assert found and all("ga" in v for v in found), found
