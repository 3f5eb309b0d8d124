"""The package installs without ``-e``: a wheel built from the source, installed into a fresh
venv, evaluates the baseline and runs the ``mixopt`` console script from another directory.

The new venv gets its dependencies from this interpreter's site-packages through a ``.pth``
line (no network). A directory added that way has its own ``.pth`` files ignored, so an
editable install of the checkout in this interpreter cannot leak into the new venv; the test
checks that ``mixopt`` is imported from the new venv all the same.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

import mixopt
from mixopt.cli import commands, main

ROOT = Path(__file__).resolve().parents[1]
DATA_FILES = ("mixopt/spec/data/materials.toml", "mixopt/spec/data/reference_arm.toml",
              "mixopt/evaluation/data/model.toml", "mixopt/spec/data/mixing_arm_problem.toml",
              "mixopt/spec/data/pump_boom_problem.toml", "mixopt/spec/data/pump_boom_arm.toml",
              "mixopt/fitness/data/normalisation.json", "mixopt/studies/data/claims.toml")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    # build from a copy: an in-tree build leaves build/ and *.egg-info in the checkout
    src = tmp_path_factory.mktemp("src")
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, src / name)
    shutil.copytree(ROOT / "mixopt", src / "mixopt", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--no-index",
                    "-q", "-w", str(out), str(src)], check=True, capture_output=True, text=True)
    (whl,) = out.glob("mixopt-*.whl")
    return whl


def test_the_wheel_ships_the_data_and_no_benchmarks_package(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert [f for f in DATA_FILES if f not in names] == []
    assert not any(n.startswith("benchmarks/") for n in names)
    entry = next(n for n in names if n.endswith(".dist-info/entry_points.txt"))
    assert "mixopt = mixopt.cli:main" in zipfile.ZipFile(wheel).read(entry).decode()


def test_the_installed_wheel_evaluates_the_baseline_from_elsewhere(wheel, tmp_path):
    env_dir = tmp_path / "venv"
    venv.EnvBuilder(system_site_packages=True, with_pip=False).create(env_dir)
    py = env_dir / "bin" / "python"
    site = Path(subprocess.run([str(py), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               check=True, capture_output=True, text=True).stdout.strip())
    (site / "main_env.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    subprocess.run([sys.executable, "-m", "pip", "--python", str(py), "install", "--no-deps", "--no-index", "-q",
                    str(wheel)], check=True, capture_output=True, text=True)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    code = ("import json, mixopt; p = mixopt.MixingArmProblem(); ev = p.evaluate(p.baseline_x[None]); "
            "print(json.dumps({'file': mixopt.__file__, 'fitness': ev.fitness.tolist()}))")
    res = subprocess.run([str(py), "-c", code], cwd=elsewhere, env=env, check=False, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stderr[-3000:]
    out = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(out["file"]).resolve().is_relative_to(site.resolve()), out["file"]
    assert not Path(out["file"]).resolve().is_relative_to(ROOT)
    here = mixopt.MixingArmProblem()
    assert out["fitness"] == here.evaluate(here.baseline_x[None]).fitness.tolist()  # same model, same numbers

    res = subprocess.run([str(env_dir / "bin" / "mixopt"), "--help"], cwd=elsewhere, env=env, check=False, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert all(f"  {name}" in res.stdout for name in ("compare", "validate", "figures", "surfaces"))


def test_the_cli_lists_every_command_and_refuses_an_unknown_one(capsys):
    modules = sorted(p.stem for p in (ROOT / "mixopt" / "commands").glob("*.py")
                     if not p.stem.startswith("_") and p.stem != "common")
    assert sorted(commands()) == modules
    assert all(commands().values())  # each has a one-line description
    assert main(["--help"]) == 0
    assert "compare" in capsys.readouterr().out
    assert main(["no-such-command"]) == 2
    assert "unknown command 'no-such-command'" in capsys.readouterr().err
    assert main([]) == 2


def test_a_command_runs_through_the_cli(capsys):
    with pytest.raises(SystemExit) as e:
        main(["compare", "--help"])
    assert e.value.code == 0
    assert "--quick" in capsys.readouterr().out

