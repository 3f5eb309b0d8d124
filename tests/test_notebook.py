"""The notebooks run headless, every cell without error: the trade-offs notebook from the
committed results, the league notebook from a small suite document made here (and its message
when there is none).

The kernel is this interpreter (a kernel spec written to a temporary folder that
``JUPYTER_PATH`` points at), so the notebook sees the same mixopt and packages as the tests,
whatever kernels the machine has installed elsewhere.
"""

import json
import sys
import time
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient
from nbclient.exceptions import CellExecutionError

from mixopt.commands import suite as suite_command
from mixopt.studies import suite_explore as SX

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOK = ROOT / "notebooks" / "tradeoffs.ipynb"
KERNEL = "mixopt-test-python"


def _kernel_spec(folder: Path) -> None:
    spec = folder / "kernels" / KERNEL
    spec.mkdir(parents=True)
    (spec / "kernel.json").write_text(json.dumps({
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "mixopt tests", "language": "python",
        # no sliders headless: nbclient can block on a cell that opens widgets (jupyter/nbclient#312)
        "env": {"PYTHONPATH": str(ROOT), "MIXOPT_NO_WIDGETS": "1"}}))


def test_tradeoffs_notebook_executes_without_error(tmp_path, monkeypatch):
    for name in ("pareto.json", "compare.json"):
        assert (ROOT / "results" / name).exists(), f"results/{name} is missing: run python -m benchmarks." + \
            name.split(".")[0]
    _kernel_spec(tmp_path)
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    nb.cells.append(nbformat.v4.new_code_cell("import sys; print(sys.executable)"))
    client = NotebookClient(nb, kernel_name=KERNEL, timeout=600,
                            resources={"metadata": {"path": str(NOTEBOOK.parent)}})  # as Jupyter opens it
    t0 = time.perf_counter()
    client.execute()  # raises CellExecutionError at the first cell that fails
    wall = time.perf_counter() - t0
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert nb.cells[-1].outputs[0]["text"].strip() == sys.executable  # the kernel was this interpreter
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.get("data", {})]
    assert len(images) >= 4, f"expected the notebook's figures, got {len(images)} images"
    assert wall < 120, f"the notebook took {wall:.0f} s (budget: two minutes)"


def test_the_notebook_follows_problem_to_the_pump_boom(tmp_path, monkeypatch):
    """``PROBLEM = "pump_boom"`` in the marked first cell: every later cell runs on the second
    machine (no committed studies of it: the notebook runs its own small NSGA-II and GA)."""
    _kernel_spec(tmp_path)
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    assert 'PROBLEM = "default"' in first.source
    first.source = first.source.replace('PROBLEM = "default"', 'PROBLEM = "pump_boom"')
    client = NotebookClient(nb, kernel_name=KERNEL, timeout=600, resources={"metadata": {"path": str(NOTEBOOK.parent)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert not [o for o in outputs if o.output_type == "error"]
    assert "problem: 4-section concrete pump boom (17 genes" in text
    assert "section4" in text and "tool_arm" not in text  # the pump boom's arms are drawn, not the mixing arm's
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.get("data", {})]
    assert len(images) >= 4, f"expected the notebook's figures, got {len(images)} images"


def saved_copy_problems(nb) -> list[str]:
    """Why a saved notebook would not read before it is run (empty: it reads)."""
    out = []
    code = [c for c in nb.cells if c.cell_type == "code"]
    out += [f"code cell {i} was not executed" for i, c in enumerate(code) if c.get("execution_count") is None]
    out += [f"code cell {i} has no output" for i, c in enumerate(code) if not c.outputs]
    outputs = [o for c in code for o in c.outputs]
    out += ["a saved output is an error" for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.get("data", {})]
    if len(images) < 4:
        out.append(f"{len(images)} saved figures, expected at least 4")
    return out


def test_the_committed_notebook_is_saved_with_its_outputs():
    """It reads before it is run (on GitHub, in any viewer): every code cell executed, with its
    figures saved. Re-save it with
    ``MIXOPT_NO_WIDGETS=1 .venv/bin/jupyter execute --inplace notebooks/tradeoffs.ipynb``."""
    assert saved_copy_problems(nbformat.read(NOTEBOOK, as_version=4)) == []


def test_the_saved_copy_check_fails_on_a_cleared_notebook():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    for c in nb.cells:
        if c.cell_type == "code":
            c.outputs, c.execution_count = [], None
    problems = saved_copy_problems(nb)
    assert any("was not executed" in p for p in problems) and any("saved figures" in p for p in problems)


# -- notebooks/league.ipynb: the budget trade-off from a suite document ----------------------------
LEAGUE = ROOT / "notebooks" / "league.ipynb"
SUITE_ENV = SX.ENV


@pytest.fixture(scope="module")
def small_suite(tmp_path_factory):
    """A small suite document (two outside instances, evolutionary methods only, 2 runs: seconds)."""
    out = tmp_path_factory.mktemp("suite")
    assert suite_command.main(["--problems", "g6,g9", "--methods", "de,ga,pymoo:DE", "--budgets", "300,1000", "--runs", "2",
                         "--out", str(out), "--no-progress", "--jobs", "1"]) == 0
    return out / "suite.json"


def _run_league(tmp_path, monkeypatch, suite_json, picks: dict[str, str] | None = None):
    """The league notebook executed headless on ``suite_json`` (None: the environment variable
    unset), with ``picks`` replacing lines of its first code cell; returns the notebook and the
    error nbclient raised, if any."""
    _kernel_spec(tmp_path)
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path))
    if suite_json is None:
        monkeypatch.delenv(SUITE_ENV, raising=False)
    else:
        monkeypatch.setenv(SUITE_ENV, str(suite_json))
    nb = nbformat.read(LEAGUE, as_version=4)
    first = next(c for c in nb.cells if c.cell_type == "code")
    for old, new in (picks or {}).items():
        assert old in first.source
        first.source = first.source.replace(old, new)
    client = NotebookClient(nb, kernel_name=KERNEL, timeout=600, resources={"metadata": {"path": str(LEAGUE.parent)}})
    try:
        client.execute()
    except CellExecutionError as e:
        return nb, e
    return nb, None


def _league_outputs(nb) -> tuple[str, list[str], int]:
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    tables = [o["data"]["text/markdown"] for o in outputs if o.output_type == "display_data" and "text/markdown" in o["data"]]
    images = [o for o in outputs if o.output_type == "display_data" and "image/png" in o.get("data", {})]
    return text, tables, len(images)


def test_the_league_notebook_shows_a_suite_document(tmp_path, monkeypatch, small_suite):
    doc = json.loads(small_suite.read_text())
    view = SX.select(doc, SX.selection(doc))
    t0 = time.perf_counter()
    nb, error = _run_league(tmp_path, monkeypatch, small_suite)
    wall = time.perf_counter() - t0
    assert error is None, error
    text, tables, images = _league_outputs(nb)
    assert f"suite document: {small_suite}" in text and "methods: de, ga, pymoo:DE" in text
    assert "This document is a quick variant" in text  # 2 runs: a smoke test, and the notebook says so
    assert [f"- {s[0].upper()}{s[1:]}." for s in view["summary"]] == [ln for ln in text.splitlines() if ln.startswith("- ")]
    assert view["ecdf"]["note"] in text
    assert tables == [SX.winner_table(view)] and "| g6 | - | - |" in tables[0]  # 2 runs: no champion anywhere
    assert images == 3, f"expected the winner map, the ECDFs and the median run's targets, got {images} images"
    assert wall < 120, f"the notebook took {wall:.0f} s (budget: two minutes)"


def test_the_league_notebook_follows_the_picks(tmp_path, monkeypatch, small_suite):
    """One problem, two methods and one budget in the first code cell: every later output is of that choice."""
    nb, error = _run_league(tmp_path, monkeypatch, small_suite, {
        "PROBLEMS = None": 'PROBLEMS = ["g9"]', "METHODS = None": 'METHODS = ["ga", "pymoo:DE"]',
        "BUDGET_RANGE = None": "BUDGET_RANGE = (300, 300)"})
    assert error is None, error
    text, tables, images = _league_outputs(nb)
    assert "problems: g9\nmethods: ga, pymoo:DE\nbudgets: 300\n" in text
    assert "- At 300 evaluation-equivalents no problem has both families with the runs to decide." in text
    assert "The ECDF is over all 2 problems of the suite document, not only the 1 selected (up to 300" in text
    assert "The curves of ga, whose runs depend on their budget, are of their runs at 1,000, cut short" in text
    assert tables == ["| problem | 300 |\n|---|---|\n| g9 | - |"]
    assert images == 3


def test_the_league_notebook_names_a_missing_document_and_stops(tmp_path, monkeypatch):
    missing = tmp_path / "nowhere" / "suite.json"
    nb, error = _run_league(tmp_path, monkeypatch, missing)
    assert error is not None  # the run stops at the cell that reads the document
    code = [c for c in nb.cells if c.cell_type == "code"]
    failed = [i for i, c in enumerate(code) if any(o.output_type == "error" for o in c.outputs)]
    assert failed == [1]
    (err,) = [o for o in code[1].outputs if o.output_type == "error"]
    assert err["traceback"] == [f"No suite document at {missing} (named by {SUITE_ENV}): make one with "
                                f"`python3 tasks.py run suite --out {missing.parent}`, or unset {SUITE_ENV} to read "
                                f"{ROOT / 'results' / 'suite.json'}."]  # the sentence alone, no traceback
    assert all(c.execution_count is None and not c.outputs for c in code[2:])


@pytest.mark.skipif(not (ROOT / "results" / "suite.json").exists(),
                    reason="results/suite.json is not committed yet (python3 tasks.py run suite)")
def test_the_league_notebook_runs_on_the_committed_suite(tmp_path, monkeypatch):
    nb, error = _run_league(tmp_path, monkeypatch, None)
    assert error is None, error
    text, _, images = _league_outputs(nb)
    assert f"suite document: {ROOT / 'results' / 'suite.json'}" in text and images == 3
