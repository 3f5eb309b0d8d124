"""The best-known optimum: the quick command, its provenance and the exact re-evaluation."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mixopt.problem import MixingArmProblem

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick(tmp_path_factory, built_libraries):
    out = tmp_path_factory.mktemp("reference")
    res = subprocess.run([sys.executable, "-m", "benchmarks.reference", "--quick", "--no-progress", "--out", str(out)],
                         cwd=ROOT, check=False, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    return out, json.loads((out / "reference.json").read_text())


def test_quick_command_writes_a_reference_with_its_provenance(quick):
    out, doc = quick
    assert (out / "reference.md").stat().st_size > 0
    r, p = doc["reference"], doc["provenance"]
    assert doc["quick"] and p["assignments"] == 2 and p["starts_per_assignment"] == 1
    # one KS solve per start, then each assignment's best start once more on the exact model
    assert p["total_starts"] == 2 and p["total_solves"] == 4 and len(doc["solves"]) == 2
    for key in ("assignment", "start", "status", "iterations", "n_starts_within", "total_solves", "wall_time_s"):
        assert key in p
    assert r["feasible"] and p["n_starts_within"] >= 1
    assert np.isfinite(r["fitness_smooth"])
    # of the two assignments (baseline Q345 and all-CFRP), carbon fibre wins, from the baseline
    assert p["assignment_keys"] == ["CFRP", "CFRP", "CFRP"] and p["start"] == "baseline"
    # far above the baseline (F about 0.46 over the envelope), as the committed reference is
    base = MixingArmProblem().evaluate(MixingArmProblem().baseline_x[None]).fitness[0]
    assert r["fitness"] > base + 0.2
    assert doc["per_assignment"][0]["best_fitness"] == pytest.approx(r["fitness"])


def test_the_exact_stage_beats_the_smoothed_one_and_is_certified(quick):
    _, doc = quick
    p = doc["provenance"]
    ks, exact = p["stages"]
    assert ks["smooth"] == 100.0 and exact["smooth"] is None and p["stage_smooth"] is None
    assert exact["feasible"] and exact["fitness"] > ks["fitness"] + 1e-5  # the KS optimum is inside the exact set
    c = doc["certificate"]
    assert c["kkt_residual"] < 1e-5 and c["max_constraint"] <= 1e-9 and c["active_constraints"]
    assert c["derivative_check"]["max_rel_difference"] < 1e-4
    assert all(a["certificate"]["kkt_residual"] < 1e-4 for a in doc["per_assignment"])


def test_reference_fitness_is_the_exact_model_at_its_design(quick):
    _, doc = quick
    pr = MixingArmProblem()
    ev = pr.evaluate(np.array(doc["reference"]["x"])[None, :])
    assert ev.feasible[0]
    assert ev.fitness[0] == pytest.approx(doc["reference"]["fitness"], abs=1e-12)
    # the KS-smoothed model under-states the objectives, so the exact fitness is at least the smooth one
    assert ev.fitness[0] >= doc["reference"]["fitness_smooth"] - 1e-9


def test_gaps_option_reads_a_comparison(quick, tmp_path):
    out, doc = quick
    f = doc["reference"]["fitness"]
    runs = [{"method": "ga", "fitness": v, "task": {"run": i}} for i, v in enumerate([f, f * 0.995, f * 0.9])]
    (tmp_path / "compare.json").write_text(json.dumps({"settings": {"methods": ["ga"]}, "runs": runs}))
    res = subprocess.run([sys.executable, "-m", "benchmarks.reference", "--out", str(out), "--gaps",
                          str(tmp_path / "compare.json")], cwd=ROOT, check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    line = next(ln for ln in res.stdout.splitlines() if ln.startswith("| ga"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    assert cells[1] == "3" and float(cells[2]) == pytest.approx(0.5, abs=1e-3)  # median gap 0.5 %
    assert float(cells[5]) == pytest.approx(1 / 3, abs=0.01)  # within 0.1 %: the run at F_ref


def test_the_quick_command_keeps_each_assignment_in_a_checkpoint(quick):
    out, doc = quick
    files = sorted((out / "runs").glob("reference-*/assignment-*.json"))
    assert [f.name for f in files] == ["assignment-0-0-0.json", "assignment-3-3-3.json"]
    assert doc["provenance"]["assignments_resumed"] == 0


def test_an_interrupted_reference_resumes_from_its_checkpoint_and_rebuilds_a_damaged_one(tmp_path, monkeypatch,
                                                                                         built_libraries):
    from mixopt.studies import reference as R

    small = dict(assignments=[(3, 3, 3), (0, 0, 0)], starts=1, continuation=(), exact_polish=False, local_samples=0)
    first = R.best_known_optimum(MixingArmProblem(), checkpoint=tmp_path, **small)
    assert first["provenance"]["assignments_resumed"] == 0 and len(list(tmp_path.glob("assignment-*.json"))) == 2
    solve = R.ParametricSolver.solve

    def refuse(self, *a, **k):
        raise AssertionError("a finished assignment was solved again")

    monkeypatch.setattr(R.ParametricSolver, "solve", refuse)
    again = R.best_known_optimum(MixingArmProblem(), checkpoint=tmp_path, **small)
    assert again["provenance"]["assignments_resumed"] == 2
    assert again["reference"]["x"] == first["reference"]["x"] and again["solves"] == first["solves"]  # to the bit
    # a damaged checkpoint is set aside with a warning, and its assignment solved again
    monkeypatch.setattr(R.ParametricSolver, "solve", solve)
    (tmp_path / "assignment-0-0-0.json").write_text('[{"assignment": [0, 0')
    with pytest.warns(RuntimeWarning, match="damaged reference checkpoint"):
        third = R.best_known_optimum(MixingArmProblem(), checkpoint=tmp_path, **small)
    assert third["provenance"]["assignments_resumed"] == 1

    def untimed(doc):
        return [{k: v for k, v in s.items() if k != "time_s"} for s in doc["solves"]]
    assert untimed(third) == untimed(first)  # the same solves, timed again
    assert len(list(tmp_path.glob("assignment-0-0-0.json.damaged-*"))) == 1
