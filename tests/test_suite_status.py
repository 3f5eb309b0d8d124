"""How far the suite is computed (mixopt.studies.suite_status, ``suite --status``): finished and
pending runs per problem, and the estimate of the rest from the finished runs' own wall times."""

from __future__ import annotations

import numpy as np
import pytest

from mixopt.commands import suite as command
from mixopt.studies import suite as SU
from mixopt.studies.suite_status import status_lines, suite_status


def _studies(root):
    return SU.build_studies(root, problems=["g6", "g9"], methods=["de", "ga"], budgets=[300, 1000], runs=2,
                            native=False)


def test_the_status_counts_finished_runs_and_costs_the_rest_from_them(tmp_path):
    studies = _studies(tmp_path)
    total = sum(len(s.tasks) for _, s in studies)
    empty = suite_status(studies)
    assert (empty["finished"], empty["runs"], empty["estimated_core_s"]) == (0, total, 0.0)
    assert empty["unestimated"] == {"de": 4, "ga": 8}  # de: anytime, one run per seed; ga: at each budget
    g6 = [(c, s) for c, s in studies if c["problem"] == "g6"]
    for _, s in g6:
        s.run(progress=False)
    status = suite_status(_studies(tmp_path))
    assert status["finished"] == sum(len(s.tasks) for _, s in g6) and status["unestimated"] == {}
    # g9's pending runs are costed from g6's finished ones (same kind: outside instances)
    per_eval = {m: np.median([r["wall_time_s"] / r["task"]["budget"] for _, s in g6 for r in s.results()
                              if r["method"] == m]) for m in ("de", "ga")}
    g9 = [t for c, s in _studies(tmp_path) if c["problem"] == "g9" for t in s.tasks]
    expected = sum(per_eval[t.method] * t.budget for t in g9)
    assert status["estimated_core_s"] == pytest.approx(expected, rel=1e-12)
    assert status["estimated_core_s_per_problem"] == {"g9": pytest.approx(expected, rel=1e-12)}
    lines = status_lines(status, jobs=2)
    assert lines[0] == f"  g6: {status['finished']} of {status['finished']} runs finished"
    assert lines[1].startswith(f"  g9: 0 of {len(g9)} runs finished; about ")


def test_the_command_prints_the_status_and_runs_nothing(tmp_path, capsys):
    argv = ["--problems", "g6", "--methods", "de", "--budgets", "300", "--runs", "1", "--out", str(tmp_path), "--status"]
    assert command.main(argv) == 0
    out = capsys.readouterr().out
    assert "g6: 0 of 1 runs finished" in out and "not estimated" in out and "de (1 runs)" in out
    assert not list((tmp_path / "runs").rglob("de-000.json"))
