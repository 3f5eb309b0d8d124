"""A study on another problem file: what its tasks, its settings and its analysis are given.

A study that can serve any problem file (``compare``, ``pareto``, ``reference``,
``envelope_check``) takes ``problem_file`` (None: the default problem). The file's path and the
SHA-256 of its bytes, and of the arm and model files it names, are study settings, so a rerun
with another or an edited file is another study (its runs are not reused). Each run builds its
problem with :func:`mixopt.problem.load_problem` from the path the task carries.
"""

from __future__ import annotations

import hashlib
import json
import tomllib
from collections.abc import Callable
from pathlib import Path

from ..problem import MixingArmProblem, load_problem


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def problem_setting(problem_file: str | Path | None) -> dict | None:
    """The settings entry of a problem file: ``{"path", "sha256"}``, plus the SHA-256 of each
    file it names by path (``arm``, ``model``) under ``"names"``; None for the default problem."""
    if problem_file is None:
        return None
    path = Path(problem_file).resolve()
    doc: dict[str, object] = {"path": str(path), "sha256": _sha256(path)}
    data = tomllib.loads(path.read_text())
    named = {k: path.parent / data[k] for k in ("arm", "model") if isinstance(data.get(k), str)}
    if named:
        doc["names"] = {k: {"path": str(p.resolve()), "sha256": _sha256(p)} for k, p in named.items() if p.is_file()}
    return doc


def problem_task(problem_file: str | Path | None) -> tuple[dict, Callable[..., MixingArmProblem]]:
    """The task's problem keyword arguments and the factory they go to (the runner calls
    ``factory(**kwargs)`` once per worker process)."""
    if problem_file is None:
        return {}, MixingArmProblem
    return {"path": str(Path(problem_file).resolve())}, load_problem


#: the study documents a reader of a problem's results folder (the trade-off notebook) takes
RESULT_DOCUMENTS = ("pareto.json", "compare.json")


def inputs_of(setting: object) -> object:
    """What identifies a problem in its settings entry: the hashes, not the paths (a copy of
    the same bytes elsewhere is the same problem; the same path edited is another)."""
    if not isinstance(setting, dict):
        return None
    names = setting.get("names")
    hashes = {k: v.get("sha256") for k, v in names.items() if isinstance(v, dict)} if isinstance(names, dict) else {}
    return setting.get("sha256"), hashes


def problem_results(problem_file: str | Path, folder: str | Path | None) -> tuple[Path | None, str]:
    """``(folder, "")`` if the study documents in ``folder`` (:data:`RESULT_DOCUMENTS`, e.g.
    ``results/problems/<file stem>/``) were made from ``problem_file`` as it is now (the
    SHA-256 of the file and of the arm and model files it names, as their settings record
    them); else ``(None, why)``: no folder, or a study of another problem that shares the file's
    name (another folder's copy with other bounds), or of an older version of it. A reader then
    computes its own studies instead of reading another problem's."""
    if folder is None:
        return None, ""
    mine = inputs_of(problem_setting(problem_file))
    for name in RESULT_DOCUMENTS:
        path = Path(folder) / name
        if not path.is_file():
            continue
        try:
            doc = json.loads(path.read_bytes().decode("utf-8"))
            theirs = doc["settings"].get("problem_file")
        except (ValueError, KeyError, TypeError, AttributeError) as e:
            return None, f"{path} is not a readable study document ({type(e).__name__}: {e}); not used"
        if inputs_of(theirs) != mine:
            made = f"problem file {theirs['path']}" if isinstance(theirs, dict) else "the default problem"
            return None, (f"{path} is a study of {made}, not of {problem_file} as it is now (their SHA-256 "
                          "differ): not used")
    return Path(folder), ""


def study_problem(problem_file: str | Path | None) -> MixingArmProblem:
    """The problem a study's analysis evaluates on: the file's, else the default one."""
    kwargs, factory = problem_task(problem_file)
    return factory(**kwargs)


__all__ = ["RESULT_DOCUMENTS", "inputs_of", "problem_results", "problem_setting", "problem_task", "study_problem"]
