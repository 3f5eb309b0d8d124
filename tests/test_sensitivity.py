"""GA operator sensitivity: the quick command, the study's design and the C12 verdict logic."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mixopt.studies.sensitivity import build_study, check_c12, figures_from_results

ROOT = Path(__file__).resolve().parents[1]
PC = (0.70, 0.75, 0.80, 0.85, 0.90)
PM = (0.02, 0.04, 0.06, 0.08, 0.10)


def test_quick_command_writes_every_output_and_figures_rebuild(tmp_path):
    res = subprocess.run([sys.executable, "-m", "benchmarks.sensitivity", "--quick", "--out", str(tmp_path), "--jobs",
                          "2", "--no-progress"], cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    names = ("sensitivity.json", "sensitivity.md", "sensitivity_heatmaps.png", "sensitivity_convergence.png")
    for name in names:
        assert (tmp_path / name).stat().st_size > 0, name
    doc = json.loads((tmp_path / "sensitivity.json").read_text())
    assert len(doc["runs"]) == 2 * 2 * 2 and doc["n_failed"] == [[0, 0], [0, 0]]
    assert np.array(doc["grid"]["mean_fitness"]).shape == (2, 2)
    assert doc["claims"]["C12"]["verdict"] in ("reproduced", "partly reproduced", "not reproduced")
    assert doc["quick"] is True and list(doc)[:4] == ["code_version", "machine", "settings", "quick"]
    assert "**Verdict:" in (tmp_path / "sensitivity.md").read_text()
    for name in names[1:]:
        (tmp_path / name).unlink()
    assert sorted(p.name for p in figures_from_results(tmp_path)) == sorted(names[1:])
    assert all((tmp_path / n).exists() for n in names[1:])


def test_every_cell_gets_the_same_seeds_and_run_files_do_not_collide(tmp_path):
    st = build_study(tmp_path, pc=(0.7, 0.9), pm=(0.02, 0.1), seeds=3, budget=400)
    assert len({st.path(t) for t in st.tasks}) == len(st.tasks) == 12
    seeds = {}
    for t in st.tasks:
        seeds.setdefault((t.options["pc"], t.options["pm"]), []).append(t.seed)
    assert len({tuple(v) for v in seeds.values()}) == 1 and len(set(next(iter(seeds.values())))) == 3


@pytest.mark.parametrize("args,msg", [(["--seeds", "0"], "--seeds must be >= 1"),
                                      (["--pm", "0.02,0.2"], "pm_max"),
                                      (["--pc", "a,b"], "comma-separated numbers")])
def test_bad_options_exit_2_with_one_line(args, msg, tmp_path):
    res = subprocess.run([sys.executable, "-m", "benchmarks.sensitivity", "--out", str(tmp_path), *args], cwd=ROOT,
                         check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0] and "Traceback" not in res.stderr


# -- the verdict logic on synthetic cells --------------------------------------------------------
def _cells(fitness_of, conv_of, n=10, seed=0):
    rng = np.random.default_rng(seed)
    return [{"pc": pc, "pm": pm, "fitness": list(fitness_of(pc, pm) + 0.003 * rng.standard_normal(n)),
             "convergence_generation": list(conv_of(pc, pm) + rng.normal(0, 4, n))} for pc in PC for pm in PM]


def _paper_like_fitness(pc, pm):
    top = 0.86 if 0.8 <= pc <= 0.85 and abs(pm - 0.08) < 1e-9 else 0.84
    return top - (0.03 if pm < 0.05 else 0.0)


def _paper_like_convergence(pc, pm):
    return 50.0 if pm < 0.05 else 110.0 if pm >= 0.1 else 78.0


def test_c12_is_reproduced_on_data_that_behave_as_the_paper_says():
    c = check_c12(_cells(_paper_like_fitness, _paper_like_convergence), budget=15000)
    assert {k: p["verdict"] for k, p in c["parts"].items()} == {
        "best": "reproduced", "low_pm": "reproduced", "high_pm": "reproduced", "recommended": "reproduced"}
    assert c["verdict"] == "reproduced"
    assert c["parts"]["best"]["best_in_region"] and c["parts"]["high_pm"]["proxy"]  # grid stops at pm 0.1


def test_c12_on_a_flat_response_is_not_reproduced_in_the_directional_parts():
    c = check_c12(_cells(lambda pc, pm: 0.74, lambda pc, pm: 62.0), budget=15000)
    p = c["parts"]
    assert p["low_pm"]["verdict"] == "not reproduced" and p["high_pm"]["verdict"] == "not reproduced"
    assert p["best"]["verdict"] in ("partly reproduced", "not reproduced")
    assert p["recommended"]["verdict"] == "partly reproduced"  # 62 generations is within 78 +- 19, F 0.74 is not > 0.83
    assert c["verdict"] == "partly reproduced"
    assert c["kruskal_wallis"]["fitness"]["p"] > 0.05


def test_c12_best_part_fails_when_another_cell_is_clearly_better():
    def fit(pc, pm):
        return 0.90 if (pc, pm) == (0.70, 0.02) else 0.80

    c = check_c12(_cells(fit, lambda pc, pm: 78.0, n=12), budget=15000)
    b = c["parts"]["best"]
    assert b["best_cell"] == {**b["best_cell"], "pc": 0.70, "pm": 0.02}
    assert not b["best_in_region"] and c["tests"]["best_vs_region_fitness"]["p_holm"] < 0.05
    assert b["verdict"] == "not reproduced"


def test_c12_without_recommended_cells_uses_the_nearest_one():
    cells = [{"pc": pc, "pm": pm, "fitness": [0.8, 0.81], "convergence_generation": [70, 80]}
             for pc in (0.7, 0.9) for pm in (0.02, 0.12)]
    c = check_c12(cells)
    b = c["parts"]["best"]
    assert not b["region_on_grid"] and len(b["region_cells"]) == 1
    assert c["parts"]["high_pm"]["pm_tested"] == [0.12] and not c["parts"]["high_pm"]["proxy"]
