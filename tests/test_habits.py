"""The habits of a maintained library, run by the test suite so that CI runs them.

* ``ruff check .`` and ``mypy`` exit 0 with the project's configuration (``pyproject.toml``),
  and each is shown to catch a violation planted in a temporary file;
* the strict part of the mypy configuration covers the public API, and is stricter than the
  rest (a planted untyped function is an error there and not elsewhere);
* the pre-commit hooks run the same two commands;
* the documentation builds with warnings as errors, and a broken cross-reference fails it.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest
import yaml

import mixopt
from mixopt.model.dynamics import ArmDynamics
from mixopt.optimisers import Problem, RunRecord, run
from mixopt.optimisers.protocol import EvaluationLike

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"
DOC_PAGES = ("index", "getting_started", "bring_your_own", "reading_results", "modelling", "api")


def _tool(*args: str, cwd: Path = ROOT, timeout: float = 600) -> subprocess.CompletedProcess:
    # the tools of this interpreter's environment (the test extra installs them), as CI has them;
    # check=False: the tests read the exit status and show the tool's output when it is wrong
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, check=False, capture_output=True, text=True,
                          timeout=timeout)


# -- lint -------------------------------------------------------------------------------------
def test_ruff_passes_on_the_checkout():
    res = _tool("ruff", "check", "--no-cache", ".")
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-2000:]


def test_ruff_reports_planted_violations(tmp_path):
    bad = tmp_path / "planted.py"
    bad.write_text("import os\nimport subprocess\n\n\n"
                   "def f(xs):\n"
                   "    subprocess.run(['true'])\n"
                   "    return [lambda: x for x in xs]\n"
                   f"\n\nLONG = {'1' * 140!r}\n")
    res = _tool("ruff", "check", "--no-cache", "--config", str(PYPROJECT), str(bad), cwd=tmp_path)
    assert res.returncode == 1, res.stdout + res.stderr
    # unused import, subprocess.run without check=, a closure over the loop variable, a line over 130
    for code in ("F401", "PLW1510", "B023", "E501"):
        assert code in res.stdout, (code, res.stdout)


# -- types ------------------------------------------------------------------------------------
def test_mypy_passes_on_the_package():
    res = _tool("mypy")  # what to check comes from [tool.mypy]
    assert res.returncode == 0, res.stdout[-6000:] + res.stderr[-2000:]
    assert "Success: no issues found" in res.stdout


def test_mypy_checks_the_public_api_strictly_and_the_rest_at_a_lighter_level(tmp_path):
    """A planted untyped function is an error under ``mixopt.spec`` (strict) and not under
    ``mixopt.studies``; a wrong type is an error in both."""
    pkg = tmp_path / "mixopt"
    for sub in ("spec", "studies"):
        (pkg / sub).mkdir(parents=True)
        (pkg / sub / "__init__.py").write_text("")
        (pkg / sub / "planted.py").write_text("def scale(x, k=2):\n    return x * k\n\n\nN: int = 'one'\n")
    (pkg / "__init__.py").write_text("")
    res = _tool("mypy", "--config-file", str(PYPROJECT), "--cache-dir", str(tmp_path / "cache"),
                "mixopt/spec/planted.py", "mixopt/studies/planted.py", cwd=tmp_path)
    out = res.stdout
    assert res.returncode == 1, out + res.stderr
    assert "mixopt/spec/planted.py:1: error" in out and "[no-untyped-def]" in out, out
    assert "mixopt/studies/planted.py:1:" not in out, out
    assert "mixopt/spec/planted.py:5: error" in out and "mixopt/studies/planted.py:5: error" in out, out


def _strict_modules() -> set[str]:
    overrides = tomllib.loads(PYPROJECT.read_text())["tool"]["mypy"]["overrides"]
    out: set[str] = set()
    for o in overrides:
        if o.get("disallow_untyped_defs") and o.get("disallow_incomplete_defs") and o.get("check_untyped_defs"):
            out.update([o["module"]] if isinstance(o["module"], str) else o["module"])
    return out


def _covered(module: str, patterns: set[str]) -> bool:
    return any(module == p or (p.endswith(".*") and module.startswith(p[:-1])) for p in patterns)


def test_the_strict_part_of_the_configuration_covers_the_public_api():
    strict = _strict_modules()
    assert not _covered("mixopt.studies.compare", strict)  # the check can fail: studies are not strict
    public = [getattr(mixopt, name) for name in mixopt.__all__ if name != "__version__"]
    public += [ArmDynamics, Problem, EvaluationLike, run, RunRecord]
    public += [getattr(mixopt.spec, name) for name in mixopt.spec.__all__ if isinstance(getattr(mixopt.spec, name), type)]
    outside = sorted({obj.__module__ for obj in public if not _covered(obj.__module__, strict)})
    assert outside == [], f"public names defined outside the strict [[tool.mypy.overrides]]: {outside}"
    assert _covered("mixopt", strict)


def test_the_package_ships_its_annotations():
    cfg = tomllib.loads(PYPROJECT.read_text())["tool"]["setuptools"]["package-data"]
    assert (ROOT / "mixopt" / "py.typed").is_file() and "py.typed" in cfg["mixopt"]


# -- pre-commit -------------------------------------------------------------------------------
def test_pre_commit_runs_the_same_checks():
    cfg = yaml.safe_load((ROOT / ".pre-commit-config.yaml").read_text())
    hooks = {h["id"]: h for repo in cfg["repos"] for h in repo["hooks"]}
    assert hooks["ruff"]["entry"].split()[:4] == ["python", "-m", "ruff", "check"]
    assert hooks["mypy"]["entry"].split() == ["python", "-m", "mypy"] and hooks["mypy"]["pass_filenames"] is False
    res = _tool("pre_commit", "validate-config", ".pre-commit-config.yaml", timeout=120)
    assert res.returncode == 0, res.stdout + res.stderr


# -- docs -------------------------------------------------------------------------------------
def _sphinx(src: Path, out: Path) -> subprocess.CompletedProcess:
    return _tool("sphinx", "-W", "--keep-going", "-q", "-b", "html", "-d", str(out / "doctrees"), str(src),
                 str(out / "html"))


@pytest.mark.slow  # a full Sphinx build (about 35 s): in CI's second command
def test_the_docs_build_without_warnings(tmp_path):
    res = _sphinx(ROOT / "docs", tmp_path)
    assert res.returncode == 0, res.stderr[-6000:]
    missing = [p for p in DOC_PAGES if not (tmp_path / "html" / f"{p}.html").is_file()]
    assert missing == []
    api = (tmp_path / "html" / "api.html").read_text()
    assert all(name in api for name in ("ArmDynamics", "MixingArmProblem", "RunRecord", "BudgetedProblem"))


def test_a_broken_reference_fails_the_docs_build(tmp_path):
    """The same configuration on a one-page site whose only reference points nowhere."""
    src = tmp_path / "docs"
    src.mkdir()
    shutil.copy2(ROOT / "docs" / "conf.py", src / "conf.py")
    (src / "index.rst").write_text("Planted\n=======\n\nSee :func:`mixopt.no_such_function`.\n")
    res = _sphinx(src, tmp_path / "out")
    assert res.returncode != 0
    assert "mixopt.no_such_function" in res.stderr and "reference target not found" in res.stderr, res.stderr
