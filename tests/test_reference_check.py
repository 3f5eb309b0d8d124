"""The reference holds: its KKT certificate on the exact model, and no independent solve or
committed run beats it (and the check fails when something does)."""

from __future__ import annotations

import copy
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mixopt.problem import MixingArmProblem
from mixopt.studies.certificate import kkt_certificate
from mixopt.studies.reference_check import TOLERANCE, beaten_by, check_reference, committed_runs, slsqp_exact

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
REFERENCE = json.loads((RESULTS / "reference.json").read_text())
#: the design an independent SLSQP found above the KS reference that preceded the exact one
#: (issue 29: F = 0.779528 against F_ref = 0.779088 then), as the issue printed it
SLSQP_DESIGN = [1231.7742, 245.0, 4.3813, 1277.5984, 199.9862, 4.0, 820.0, 110.0, 4.0, 164.1403, 3, 3, 3]


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


def test_beaten_by_takes_the_tolerance_and_nothing_else():
    assert beaten_by(1.0, 1.0) is None and beaten_by(1.0 + 0.5 * TOLERANCE, 1.0) is None
    assert beaten_by(1.0 + 3 * TOLERANCE, 1.0) == pytest.approx(3 * TOLERANCE)
    assert beaten_by(float("nan"), 1.0) is None and beaten_by(0.5, 1.0) is None


def test_the_committed_reference_scores_at_least_the_design_that_beat_the_old_one(problem):
    ev = problem.evaluate(np.array([SLSQP_DESIGN, REFERENCE["reference"]["x"]]))
    assert ev.feasible.all()
    assert ev.fitness[0] <= REFERENCE["reference"]["fitness"]
    assert ev.fitness[1] == pytest.approx(REFERENCE["reference"]["fitness"], rel=1e-12)


def test_the_committed_reference_has_a_kkt_certificate_on_the_exact_model():
    c = REFERENCE["certificate"]
    assert c is not None and c["kkt_residual"] < 1e-5, c["kkt_residual"]
    assert c["max_constraint"] <= 1e-9  # feasible with the problem's one tolerance
    assert c["derivative_check"]["max_rel_difference"] < 1e-4
    assert all(a["multiplier"] >= 0 for a in c["active_constraints"])
    assert REFERENCE["provenance"]["stage_smooth"] is None  # the exact stage
    assert all(a["certificate"] is not None for a in REFERENCE["per_assignment"] if a["best_fitness"] is not None)


def test_the_certificate_is_recomputed_here_and_refuses_a_point_that_is_not_optimal(problem):
    here = kkt_certificate(problem, REFERENCE["reference"]["x"])
    assert here["kkt_residual"] < 1e-5
    assert {a["name"] for a in here["active_constraints"]} == {a["name"] for a in REFERENCE["certificate"]["active_constraints"]}
    # the baseline geometry with the reference's materials: feasible, not stationary
    x = np.asarray(problem.baseline_x, float).copy()
    integ = np.asarray(problem.integrality, bool)
    x[integ] = np.asarray(REFERENCE["reference"]["x"])[integ]
    assert kkt_certificate(problem, x)["kkt_residual"] > 1e-2


def test_independent_solves_and_committed_runs_do_not_beat_the_reference(problem):
    doc = check_reference(problem, REFERENCE, results_dir=RESULTS, assignments=1, random_starts=1)
    assert doc["holds"], doc["beaten"]
    assert doc["committed_runs"]["checked"] > 0
    assert doc["independent"]["best_fitness"] >= REFERENCE["reference"]["fitness"] * (1 - 1e-3)


def test_the_check_fails_and_says_by_how_much_when_the_reference_is_too_low(problem):
    low = copy.deepcopy(REFERENCE)
    low["reference"]["fitness"] = REFERENCE["reference"]["fitness"] * (1 - 1e-4)
    doc = check_reference(problem, low, results_dir=RESULTS, assignments=1, random_starts=0)
    assert not doc["holds"]
    margins = [b["beats_by"] for b in doc["beaten"] if b["what"].startswith("SLSQP")]
    assert margins and max(margins) == pytest.approx(1e-4, rel=0.05)


def test_committed_runs_are_read_from_both_studies():
    runs = committed_runs(RESULTS)
    assert {r["study"] for r in runs} == {"compare.json", "league.json"}


def test_slsqp_from_the_reference_stays_there(problem):
    r = slsqp_exact(problem, REFERENCE["reference"]["x"], maxiter=50)
    assert r["feasible"] and beaten_by(r["fitness"], REFERENCE["reference"]["fitness"]) is None


def test_the_command_exits_1_naming_the_margin_on_a_doctored_reference(tmp_path):
    low = copy.deepcopy(REFERENCE)
    low["reference"]["fitness"] = REFERENCE["reference"]["fitness"] - 1e-3
    (tmp_path / "reference.json").write_text(json.dumps(low))
    cmd = [sys.executable, "-m", "benchmarks.check_reference", "--results", str(tmp_path), "--assignments", "1",
           "--random-starts", "0", "--no-progress"]
    res = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)
    assert res.returncode == 1, res.stdout + res.stderr
    assert "is beaten by SLSQP" in res.stderr and "relative above it" in res.stderr
    assert (tmp_path / "reference_check.md").exists()
    missing = subprocess.run([*cmd[:4], str(tmp_path / "nowhere")], cwd=ROOT, check=False, capture_output=True,
                             text=True, timeout=120)
    assert missing.returncode == 2 and "no reference.json" in missing.stderr


def test_a_study_whose_run_beats_the_reference_fails_and_says_by_how_much():
    from mixopt.studies.reference_check import ReferenceBeaten, check_runs

    check_runs({"ga": [0.5, 0.78], "sqp": [-3.0]}, 0.78, "compare")  # equal, below, infeasible: fine
    with pytest.raises(ReferenceBeaten, match=r"league: a run of sqp reached F = 0\.781000000, 1\.28e-03"):
        check_runs({"ga": [0.7801], "sqp": [0.781]}, 0.78, "league")
