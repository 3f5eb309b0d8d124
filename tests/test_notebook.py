"""The trade-offs notebook runs headless from the committed results, every cell without error.

The kernel is this interpreter (a kernel spec written to a temporary folder that
``JUPYTER_PATH`` points at), so the notebook sees the same mixopt and packages as the tests,
whatever kernels the machine has installed elsewhere.
"""

import json
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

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
