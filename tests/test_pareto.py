"""Pareto trade-offs: the quick command, merging fronts, dominance counts and hypervolumes."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from mixopt.studies.pareto import dominated_by, figures_from_results, front_hypervolume, merge_fronts

ROOT = Path(__file__).resolve().parents[1]


def _run(tmp_path, *extra):
    return subprocess.run([sys.executable, "-m", "benchmarks.pareto", "--quick", "--out", str(tmp_path), "--jobs", "2",
                           "--no-progress", *extra], cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)


def test_quick_command_writes_every_output_and_places_the_ga_optimum(tmp_path):
    from mixopt import MixingArmProblem

    # a stand-in comparison whose only GA run ended on the baseline design
    x = MixingArmProblem().baseline_x.tolist()
    compare = tmp_path / "fake_compare.json"
    compare.write_text(json.dumps({"code_version": "test", "runs": [
        {"method": "ga", "status": 0, "fitness": 0.5, "x": x, "task": {"run": 0, "seed": 1},
         "objectives": {}}, {"method": "pso", "status": 0, "fitness": 0.9, "x": x, "task": {"run": 0, "seed": 1}}]}))
    res = _run(tmp_path, "--compare", str(compare))
    assert res.returncode == 0, res.stderr[-3000:]
    for name in ("pareto.json", "pareto.md", "pareto_scatter.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    doc = json.loads((tmp_path / "pareto.json").read_text())
    m = doc["merged"]
    assert len(doc["per_seed"]) == 2 and m["size"] == len(m["X"]) == len(m["objectives"]) == len(m["fitness"]) > 0
    assert m["hypervolume"] >= max(s["hypervolume"] for s in doc["per_seed"]) - 1e-12
    for s in doc["per_seed"]:  # the runs' own hypervolume is the one this module computes
        assert np.isclose(s["hypervolume"], s["hypervolume_recomputed"], rtol=1e-12)
    g = doc["ga_optimum"]
    assert g["runs"] == 1 and g["dominated_by"] == doc["baseline"]["dominated_by"]
    assert np.allclose(g["objectives"], doc["baseline"]["objectives"])
    assert "GA optimum" in (tmp_path / "pareto.md").read_text()
    md = (tmp_path / "pareto.md").read_text()
    for name in ("pareto.md", "pareto_scatter.png"):
        (tmp_path / name).unlink()
    assert [p.name for p in figures_from_results(tmp_path)] == ["pareto.md", "pareto_scatter.png"]
    assert (tmp_path / "pareto_scatter.png").exists() and (tmp_path / "pareto.md").read_text() == md


def test_without_a_comparison_the_ga_optimum_is_left_out(tmp_path):
    res = _run(tmp_path, "--compare", str(tmp_path / "missing.json"))
    assert res.returncode == 0, res.stderr[-3000:]
    assert "warning" in res.stderr
    assert json.loads((tmp_path / "pareto.json").read_text())["ga_optimum"] is None


def test_merge_keeps_the_non_dominated_designs_once():
    # objectives: mass (min), stiffness, strength, efficiency (max)
    a = np.array([[600, 900, 500, 60], [700, 1000, 500, 55], [650, 800, 400, 50]], float)  # last: dominated by 1st
    b = np.array([[600, 900, 500, 60], [550, 700, 450, 62]], float)  # first: duplicate of a[0]
    def X(O):
        return O[:, :1] * 0 + np.arange(len(O))[:, None]

    Xm, Om, origin = merge_fronts([(X(a), a), (X(b), b)])
    assert sorted(map(tuple, Om)) == sorted(map(tuple, [a[0], a[1], b[1]]))
    assert list(origin[np.argsort(Om[:, 0])]) == [1, 0, 0]
    assert dominated_by([650, 800, 400, 50], Om) == 1 and dominated_by([500, 2000, 700, 70], Om) == 0
    assert dominated_by(a[0], Om) == 0  # a point does not dominate itself


def test_hypervolume_grows_with_the_front_and_ignores_dominated_points():
    from mixopt import MixingArmProblem

    norm = MixingArmProblem().normalisation
    mid = (norm.minimum + norm.maximum) / 2
    one = front_hypervolume([mid], norm)
    better = mid + np.array([-0.1, 0.1, 0.1, 0.1]) * (norm.maximum - norm.minimum)
    assert front_hypervolume([mid, better], norm) == front_hypervolume([better], norm) > one > 0
    assert front_hypervolume(np.zeros((0, 4)), norm) == 0.0
