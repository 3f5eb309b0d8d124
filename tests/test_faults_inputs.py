"""Fault injection (issue 33): bad problem and arm files, damaged study documents, another
problem's results under the same file name.

Each test injects one fault and asserts the one-line error that names the field (or the file)
and the value, and that the clean input passes. Nothing here evaluates a design but the last
test (the default problem, compiled once per machine).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from benchmarks import compare as compare_cli
from benchmarks import report as report_cli
from benchmarks import time_to_target as ttt_cli
from mixopt.fitness.ahp import ahp
from mixopt.spec import SpecError
from mixopt.spec.config import load_arm
from mixopt.spec.problem import load_problem_spec, shipped_problem_path
from mixopt.studies.problem_file import problem_results, problem_setting

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


@pytest.fixture
def boom(tmp_path) -> Path:
    """A copy of the shipped pump-boom problem and its arm file, to damage."""
    src = shipped_problem_path("pump_boom")
    shutil.copy(src.parent / "pump_boom_arm.toml", tmp_path / "pump_boom_arm.toml")
    shutil.copy(src, tmp_path / "pump_boom_problem.toml")
    return tmp_path / "pump_boom_problem.toml"


def _edit(path: Path, old: str, new: str) -> Path:
    text = path.read_text()
    assert old in text, old
    path.write_text(text.replace(old, new, 1))
    return path


ARM = "pump_boom_arm.toml"
PROBLEM_FAULTS = {  # MEDIUM 3, 4, 5, 6 and LOW: (file, old, new) -> what the error must say
    "material list in a list": (None, 'materials = ["Q345", "40Cr"]', 'materials = [["Q345"]]',
                                r"design\.materials must be a non-empty list .* got \[\['Q345'\]\]"),
    "sense as a list": (None, 'sense = "min"', 'sense = ["min"]', r"objective\[0\]\.sense must be 'min' or 'max', "
                                                                   r"got \['min'\]"),
    "quoted joint offset": (ARM, 'name = "section1"\nq_min_deg', 'name = "section1"\ntheta_offset_deg = "5"\nq_min_deg',
                            r"pump_boom_arm\.toml: section1\.theta_offset_deg must be a number, got '5'"),
    "missing materials file": (ARM, 'kind = "mixing_arm"', 'kind = "mixing_arm"\nmaterials = "nope.toml"',
                               r"materials = 'nope\.toml': cannot load .*nope\.toml.*No such file"),
    "broken arm TOML": (ARM, "working_range_deg = 60", "working_range_deg = = 60",
                        r"arm file .*pump_boom_arm\.toml' is not valid TOML: .*line \d+, column \d+"),
    "wall thicker than the radius": (None, "wall_thickness_mm = [4.0, 16.0]", "wall_thickness_mm = [4.0, 100.0]",
                                     r"design\.wall_thickness_mm = \[4\.0, 100\.0\] must stay below the smallest outer "
                                     r"radius, 75 mm"),
    "vanishing lengths": (None, "length_mm = [3500.0, 5500.0]", "length_mm = [1e-300, 2e-300]",
                          r"design\.length_mm must lie within \[1, 1e\+07\] mm .* got \[1e-300, 2e-300\]"),
    "overflowing length": (None, "length_mm = [3500.0, 5500.0]", "length_mm = [3500, 1e308]",
                           r"design\.length_mm must lie within .* got \[3500, 1e\+308\]"),
    "absurd AHP judgment": (None, "upper_triangle = [[1.5, 1.0, 1.5]", "upper_triangle = [[1e308, 1.0, 1.5]",
                            r"ahp\.upper_triangle\[0\]\[0\] must be an importance ratio within \[1e-06, 1e\+06\]"),
}


@pytest.mark.parametrize("fault", sorted(PROBLEM_FAULTS))
def test_a_bad_problem_or_arm_file_is_refused_at_load_naming_the_field(boom, fault):
    """Before: unhashable-list and str tracebacks, a FileNotFoundError, a TOML error blamed on
    the problem file, and files that loaded but failed every run (or gave CR = -1.11)."""
    file, old, new, msg = PROBLEM_FAULTS[fault]
    load_problem_spec(boom)  # the clean copy loads
    _edit(boom.parent / file if file else boom, old, new)
    with pytest.raises(SpecError, match=msg):
        load_problem_spec(boom)


def test_the_command_gives_the_one_line_and_exit_2(boom, capsys):
    _edit(boom, 'sense = "min"', 'sense = ["min"]')
    with pytest.raises(SystemExit) as e:
        compare_cli.main(["--problem", str(boom), "--out", str(boom.parent / "out"), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert e.value.code == 2 and len(err) == 1 and "objective[0].sense" in err[0] and "Traceback" not in err[0]


def test_an_arm_file_given_as_a_problem_says_so(boom):
    with pytest.raises(SpecError, match=r"this is an arm file \(kind = 'mixing_arm'\), not a problem file"):
        load_problem_spec(boom.parent / ARM)


def test_the_ahp_computation_refuses_weights_it_cannot_trust():
    A = np.ones((4, 4))
    A[0, 1:], A[1:, 0] = 1e308, 1e-308  # the entries the spec refuses, built by hand
    with pytest.raises(SpecError, match=r"no usable weights \(lambda_max = 3\.0"):
        ahp(A)
    assert ahp(np.ones((4, 4))).consistency_ratio == pytest.approx(0.0, abs=1e-12)


DH = """
name = "one link"
[[link]]
name = "upper"
a_m = {a}
mass_kg = {mass}
com_m = [-0.5, 0.0, 0.0]
inertia_kg_m2 = [0.1, 0.9, 0.9, 0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("a,mass,msg", [("1.0", "1e308", r"upper\.mass_kg must be within \+-1e\+09 kg"),
                                        ("1e308", "10.0", r"upper\.a_m must be within \+-10000 m")])
def test_a_dh_arm_that_would_overflow_the_dynamics_is_refused(tmp_path, a, mass, msg):
    """Before: mass_kg = 1e308 gave G = NaN, a_m = 1e308 gave G = inf, silently (MEDIUM 12)."""
    p = tmp_path / "arm.toml"
    p.write_text(DH.format(a="1.0", mass="10.0"))
    load_arm(p)
    p.write_text(DH.format(a=a, mass=mass))
    with pytest.raises(SpecError, match=msg) as e:
        load_arm(p)
    assert str(p) in str(e.value)


# -- damaged study documents (MEDIUM 7, 8, LOW) ---------------------------------------------------
@pytest.mark.parametrize("damage", [b'{"settings": {"methods": ["ga"', b"\xff\xfe"])
def test_report_names_a_damaged_study_document_and_writes_nothing(tmp_path, capsys, damage):
    for p in RESULTS.glob("*.json"):
        shutil.copy(p, tmp_path / p.name)
    (tmp_path / "README.md").write_text("# results/\nkept\n")
    (tmp_path / "compare.json").write_bytes(damage)
    assert report_cli.main(["--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "compare.json is damaged" in err[0] and "python3 tasks.py run compare" in err[0]
    assert (tmp_path / "README.md").read_text() == "# results/\nkept\n" and not (tmp_path / "index.html").exists()


def test_report_refuses_a_folder_without_studies(tmp_path, capsys):
    (tmp_path / "README.md").write_text("mine\n")
    assert report_cli.main(["--results", str(tmp_path)]) == 2
    assert "no study document" in capsys.readouterr().err
    assert (tmp_path / "README.md").read_text() == "mine\n"


@pytest.mark.parametrize("edit,msg", [(lambda d: d.pop("reference_fitness"), "reference_fitness is missing"),
                                      (lambda d: d.update(cost_ratio=None), "cost_ratio must be a number, got None")])
def test_time_to_target_names_a_missing_figure(tmp_path, capsys, edit, msg):
    doc = json.loads((RESULTS / "league.json").read_text())
    edit(doc)
    p = tmp_path / "league.json"
    p.write_text(json.dumps(doc))
    assert ttt_cli.main(["--league", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and msg in err[0]


# -- HIGH 5: another problem's results under the same file name -------------------------------------
def test_results_of_another_problem_with_the_same_file_name_are_not_read(boom, tmp_path):
    """Before: the notebook read results/problems/pump_boom_problem/ for any file of that name."""
    shipped = shipped_problem_path("pump_boom")
    folder = tmp_path / "results" / "problems" / "pump_boom_problem"
    folder.mkdir(parents=True)
    (folder / "pareto.json").write_text(json.dumps({"settings": {"problem_file": problem_setting(shipped)}}))
    assert problem_results(shipped, folder) == (folder, "")
    assert problem_results(boom, folder) == (folder, "")  # the same bytes elsewhere: the same problem
    _edit(boom, "length_mm = [3500.0, 5500.0]", "length_mm = [3000.0, 5500.0]")  # other bounds, same name
    got, why = problem_results(boom, folder)
    assert got is None and f"is a study of problem file {shipped.resolve()}" in why and str(boom) in why
    (folder / "compare.json").write_text(json.dumps({"settings": {}}))  # a study of the default problem
    assert problem_results(shipped, folder)[1].endswith("is a study of the default problem, not of "
                                                        f"{shipped} as it is now (their SHA-256 differ): not used")


def test_the_notebook_checks_its_results_against_the_problem():
    nb = json.loads((ROOT / "notebooks" / "tradeoffs.ipynb").read_text())
    code = "".join("".join(c["source"]) for c in nb["cells"] if c["cell_type"] == "code")
    assert "RESULTS, why = problem_results(problem_path, find_results(" in code


# -- LOW: designs of strings ---------------------------------------------------------------------
def test_evaluate_refuses_an_array_of_strings():
    from mixopt.problem import MixingArmProblem

    p = MixingArmProblem()
    with pytest.raises(SpecError, match=r"population must hold numbers .* holding np\.str_\('1300\.0'\)"):
        p.evaluate(p.baseline_x.astype(str)[None])
    assert np.isfinite(p.evaluate(p.baseline_x[None]).fitness[0])
