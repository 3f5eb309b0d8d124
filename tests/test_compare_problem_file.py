"""``python3 tasks.py run compare --problem FILE``: the paper suite on another machine's problem file."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import build_libraries

from mixopt.commands.compare import main as compare_main
from mixopt.spec.problem import shipped_problem_path
from mixopt.studies.compare import build_study

ROOT = Path(__file__).resolve().parents[1]


def test_the_problem_file_is_a_setting_and_reaches_every_task(tmp_path):
    pump = shipped_problem_path("pump_boom")
    st = build_study(tmp_path, methods=("ga",), runs=2, budget=200, problem_file=pump)
    assert st.settings["problem_file"]["path"] == str(pump.resolve())
    assert all(t.problem == {"path": str(pump.resolve())} for t in st.tasks)
    default = build_study(tmp_path, methods=("ga",), runs=2, budget=200)
    assert default.key != st.key and all(t.problem == {} for t in default.tasks)
    # an edited file is another study
    copy = tmp_path / "pump.toml"
    copy.write_text(pump.read_text().replace("\n", "\n\n", 1))
    assert build_study(tmp_path, methods=("ga",), runs=2, budget=200, problem_file=copy).key != st.key


def exit_code(argv: list[str]) -> int:
    try:
        return compare_main(argv)
    except SystemExit as stop:  # a bad --problem exits from the shared check (commands/common.py)
        return int(stop.code)


def test_bad_problem_files_are_refused_before_any_run(tmp_path, capsys):
    assert exit_code(["--problem", str(tmp_path / "none.toml"), "--quick", "--out", str(tmp_path)]) == 2
    assert "is not a file" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text("[arm]\nfile = 'missing_arm.toml'\n")
    assert exit_code(["--problem", str(bad), "--quick", "--out", str(tmp_path)]) == 2
    assert "--problem" in capsys.readouterr().err
    assert compare_main(["--problem", str(shipped_problem_path("pump_boom")), "--suite", "extended", "--quick"]) == 2
    assert "paper suite only" in capsys.readouterr().err


@pytest.mark.slow  # compiles the 4-section evaluation library on a fresh machine (a few minutes)
def test_the_whole_harness_runs_on_the_pump_boom(tmp_path):
    build_libraries(shipped_problem_path("pump_boom"))  # here, so the command's timeout covers only its run
    res = subprocess.run([sys.executable, "-m", "benchmarks.compare", "--problem", str(shipped_problem_path("pump_boom")),
                          "--quick", "--methods", "ga,de,sqp", "--runs", "2", "--budget", "200", "--jobs", "1",
                          "--no-progress", "--out", str(tmp_path)], cwd=ROOT, check=False, capture_output=True,
                         text=True, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["settings"]["problem_file"]["path"].endswith("pump_boom_problem.toml")
    runs = doc["runs"]
    assert {r["method"] for r in runs} == {"ga", "de", "sqp"} and len(runs) == 6
    assert any(r["feasible"] for r in runs if r["method"] in ("ga", "de"))
    assert all(len(r["x"]) == 4 * 3 + 1 + 4 for r in runs)  # 4 sections x 3 genes, the joint range, 4 materials
    assert "Problem file" in (tmp_path / "compare.md").read_text()
