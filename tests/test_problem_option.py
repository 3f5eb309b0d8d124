"""``--problem FILE`` on every study command (mixopt/commands/common.py ``add_problem`` /
``problem_file``): accepted by the studies that can serve another problem, refused with the
reason by those that cannot, and a bad file refused before any work."""

from __future__ import annotations

import importlib
import json
import time
from pathlib import Path

import pytest

from mixopt.commands.common import QUICK_RESULTS, RESULTS, other_problem_error, output_folder
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.spec.problem import shipped_problem_path
from mixopt.studies.pareto import build_study as pareto_study
from mixopt.studies.problem_file import problem_setting
from mixopt.studies.reference import QUICK_ASSIGNMENTS, quick_assignments

PUMP = shipped_problem_path("pump_boom")
#: the studies that run on any problem file, and those that serve the default problem only
SERVES = ("compare", "pareto", "reference", "envelope_check", "sizing_front", "sensitivity")
REFUSES = ("surfaces", "before_after", "validate")


def exit_code(name: str, argv: list[str]) -> int:
    """The exit status of ``mixopt <name> argv`` run in this process (``main`` returns it or
    raises SystemExit with it)."""
    main = importlib.import_module(f"mixopt.commands.{name}").main
    try:
        return main(argv)
    except SystemExit as stop:
        return int(stop.code)


@pytest.mark.parametrize("name", SERVES + REFUSES)
def test_every_study_command_has_the_option(name, capsys):
    assert exit_code(name, ["--help"]) == 0
    assert "--problem FILE" in capsys.readouterr().out


#: a bad line in the pump boom's file, and what the refusal must name: a field the spec checks,
#: and an objective metric only the problem layer knows (checked at load time too)
BAD = [("wall_thickness_mm = [4.0, 16.0]", "wall_thickness_mm = [16.0, 4.0]", "design.wall_thickness_mm"),
       ('metric = "mass_kg"', 'metric = "mass_kgx"', "objective metrics ['mass_kgx']")]


@pytest.mark.parametrize("line, wrong, named", BAD)
@pytest.mark.parametrize("name", SERVES)
def test_a_missing_or_bad_file_is_refused_before_any_work(name, line, wrong, named, tmp_path, capsys):
    t0 = time.perf_counter()
    assert exit_code(name, ["--problem", str(tmp_path / "none.toml"), "--out", str(tmp_path)]) == 2
    assert "is not a file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    text = PUMP.read_text().replace('arm = "pump_boom_arm.toml"', f'arm = "{PUMP.parent / "pump_boom_arm.toml"}"')
    assert line in text
    bad.write_text(text.replace(line, wrong))
    assert exit_code(name, ["--problem", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"{name}: error: --problem {bad}: ") and named in err, err
    assert list(tmp_path.iterdir()) == [bad]  # nothing was written
    assert time.perf_counter() - t0 < 30  # refused at load time, not after a study


@pytest.mark.parametrize("name", REFUSES)
def test_a_study_of_the_default_problem_refuses_another_with_its_reason(name, tmp_path, capsys):
    module = importlib.import_module(f"mixopt.commands.{name}")
    assert exit_code(name, ["--problem", str(PUMP), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "serves the default problem only" in err and module.REFUSED in err
    assert list(tmp_path.iterdir()) == []


def test_another_problem_writes_to_its_own_folder():
    assert output_folder(None, False, PUMP) == RESULTS / "problems" / PUMP.stem
    assert output_folder(None, True, PUMP) == QUICK_RESULTS / "problems" / PUMP.stem
    assert output_folder(None, False) == RESULTS
    assert output_folder("elsewhere", False, PUMP) == Path("elsewhere")


def test_a_study_document_of_another_problem_is_refused(tmp_path):
    doc = tmp_path / "compare.json"
    assert other_problem_error(doc, PUMP) is None  # absent: nothing to refuse
    doc.write_text(json.dumps({"settings": {}}))  # the default problem's
    assert other_problem_error(doc, None) is None
    assert "is a study of the default problem" in other_problem_error(doc, PUMP)
    doc.write_text(json.dumps({"settings": {"problem_file": problem_setting(PUMP)}}))
    assert other_problem_error(doc, PUMP) is None
    assert "this one is of the default problem" in other_problem_error(doc, None)
    ref = tmp_path / "reference.json"  # reference.json records it at its top
    ref.write_text(json.dumps({"problem_file": problem_setting(PUMP), "settings": {"seed": 1}}))
    assert other_problem_error(ref, PUMP) is None and other_problem_error(ref, None) is not None


def test_the_problem_and_its_arm_file_are_settings_of_the_pareto_study(tmp_path):
    st = pareto_study(tmp_path, seeds=2, budget=200, problem_file=PUMP)
    assert st.settings["problem_file"]["path"] == str(PUMP.resolve())
    assert all(t.problem == {"path": str(PUMP.resolve())} for t in st.tasks)
    default = pareto_study(tmp_path, seeds=2, budget=200)
    assert default.key != st.key and all(t.problem == {} for t in default.tasks)
    # an edited arm file the problem file names is another study, the problem file unchanged
    for name in (PUMP.name, "pump_boom_arm.toml"):
        (tmp_path / name).write_text((PUMP.parent / name).read_text())
    copy = pareto_study(tmp_path, seeds=2, budget=200, problem_file=tmp_path / PUMP.name)
    arm = tmp_path / "pump_boom_arm.toml"
    arm.write_text(arm.read_text() + "\n")
    edited = pareto_study(tmp_path, seeds=2, budget=200, problem_file=tmp_path / PUMP.name)
    assert edited.settings["problem_file"]["sha256"] == copy.settings["problem_file"]["sha256"]
    assert edited.key != copy.key


def test_pareto_refuses_the_default_problems_comparison_for_another_problem(tmp_path, capsys):
    (tmp_path / "compare.json").write_text(json.dumps({"settings": {"runs": 1}, "runs": []}))
    assert exit_code("pareto", ["--problem", str(PUMP), "--out", str(tmp_path), "--quick"]) == 2
    assert "is a study of the default problem" in capsys.readouterr().err


@pytest.mark.slow  # the first run on a machine compiles the 4-section library (minutes); then about 2 s
def test_pareto_runs_on_the_pump_boom(tmp_path, capsys):
    """One cheap study end to end on the second machine (one NSGA-II run of 2 generations)."""
    assert exit_code("pareto", ["--problem", str(PUMP), "--quick", "--seeds", "1", "--budget", "40", "--jobs", "1",
                                "--no-progress", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "pareto.json").read_text())
    assert doc["settings"]["problem_file"]["path"] == str(PUMP.resolve())
    assert len(doc["baseline"]["x"]) == 4 * 3 + 1 + 4  # the pump boom's genes, not the mixing arm's
    assert doc["merged"]["size"] >= 1
    assert "Problem file" in (tmp_path / "pareto.md").read_text()


@pytest.mark.slow  # as above: the compiled 4-section library (its full-model check), once per machine
def test_sizing_front_runs_on_the_pump_boom(tmp_path, capsys):
    """The sizing sub-problem of the second machine: its four sections, its own bounds."""
    assert exit_code("sizing_front", ["--problem", str(PUMP), "--quick", "--no-progress", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "sizing_front.json").read_text())
    assert doc["problem_file"]["path"] == str(PUMP.resolve())
    assert len(doc["spec"]["lengths_m"]) == 4 and len(doc["baseline_materials"]["front"]["assignments"]) == 1
    assert doc["baseline_materials"]["full_model_check"], "the certified designs are checked on the pump boom's model"
    assert "Problem file" in (tmp_path / "sizing_front.md").read_text()


@pytest.mark.slow  # as above: the compiled 4-section library, once per machine
def test_sensitivity_runs_on_the_pump_boom(tmp_path, capsys):
    """The GA grid on the second machine (the quick 2 x 2 grid, 2 seeds, 400 evaluations a run)."""
    assert exit_code("sensitivity", ["--problem", str(PUMP), "--quick", "--jobs", "1", "--no-progress",
                                     "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "sensitivity.json").read_text())
    assert doc["settings"]["problem_file"]["path"] == str(PUMP.resolve())
    assert sum(map(sum, doc["n_runs"])) == 8 and sum(map(sum, doc["n_failed"])) == 0
    run = json.loads(next((tmp_path / "runs").rglob("ga-000.json")).read_text())
    assert len(run["x"]) == 4 * 3 + 1 + 4  # the pump boom's genes, not the mixing arm's
    assert "Problem file" in (tmp_path / "sensitivity.md").read_text()


def test_sizing_front_refuses_a_problem_with_fixed_genes(tmp_path, capsys):
    text = PUMP.read_text()
    assert "\n[design]\n" in text
    path = tmp_path / "fixed.toml"
    arm = text.split('arm = "', 1)[1].split('"', 1)[0]
    path.write_text(text.replace("\n[design]\n", '\n[design]\nfixed = ["joint_range_deg"]\n')
                    .replace(f'arm = "{arm}"', f'arm = "{PUMP.parent / arm}"'))
    assert exit_code("sizing_front", ["--problem", str(path), "--quick", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "fixes genes" in err and "joint_range_deg" in err and str(path) in err


@pytest.mark.slow  # as above: the compiled 4-section library, once per machine
def test_envelope_check_runs_on_the_pump_boom(tmp_path, capsys):
    assert exit_code("envelope_check", ["--problem", str(PUMP), "--density", "1", "--results", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "envelope_check.json").read_text())
    assert [d["name"] for d in doc["designs"]] == ["baseline"] and len(doc["designs"][0]["x"]) == 17
    assert doc["designs"][0]["source"] == "the problem's base arm"
    assert doc["problem_file"]["sha256"] == problem_setting(PUMP)["sha256"]
    assert "Problem file" in (tmp_path / "envelope_check.md").read_text()


def test_reference_enumerates_each_segments_own_choices():
    """The pump boom's segments choose from two steels, not the four-material catalogue."""
    pump = load_problem(PUMP)
    assert pump.space.segment_materials == (("Q345", "40Cr"),) * 4
    assert quick_assignments(pump) == ((0, 0, 0, 0), (1, 1, 1, 1))
    assert quick_assignments(MixingArmProblem()) == QUICK_ASSIGNMENTS


@pytest.mark.slow  # the compiled 4-section library and its IPOPT solver (about 10 s once compiled)
def test_compare_measures_its_gaps_against_the_same_problems_reference(tmp_path, capsys):
    assert exit_code("reference", ["--problem", str(PUMP), "--quick", "--out", str(tmp_path), "--no-progress"]) == 0
    ref = json.loads((tmp_path / "reference.json").read_text())
    assert ref["problem_file"]["path"] == str(PUMP.resolve()) and len(ref["reference"]["x"]) == 17
    assert ref["provenance"]["assignments"] == 2 and ref["provenance"]["assignments_in_space"] == 2 ** 4
    assert "Problem file" in (tmp_path / "reference.md").read_text()
    argv = ["--problem", str(PUMP), "--quick", "--methods", "ga", "--runs", "2", "--budget", "200", "--jobs", "1",
            "--no-progress", "--out", str(tmp_path)]
    assert exit_code("compare", argv) == 0
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["reference"]["fitness"] == ref["reference"]["fitness"]
    assert "to that problem's own reference.json" in (tmp_path / "compare.md").read_text()
    # the default problem's reference in the same folder is refused, not measured against
    ref.pop("problem_file")
    (tmp_path / "reference.json").write_text(json.dumps(ref))
    capsys.readouterr()
    assert exit_code("compare", argv) == 2
    assert "is a study of the default problem" in capsys.readouterr().err
