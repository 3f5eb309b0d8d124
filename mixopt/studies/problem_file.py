"""A study on another problem file: what its tasks, its settings and its analysis are given.

A study that can serve any problem file (``compare``, ``pareto``, ``reference``,
``envelope_check``) takes ``problem_file`` (None: the default problem). The file's path and the
SHA-256 of its bytes, and of the arm and model files it names, are study settings, so a rerun
with another or an edited file is another study (its runs are not reused). Each run builds its
problem with :func:`mixopt.problem.load_problem` from the path the task carries.
"""

from __future__ import annotations

import hashlib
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


def study_problem(problem_file: str | Path | None) -> MixingArmProblem:
    """The problem a study's analysis evaluates on: the file's, else the default one."""
    kwargs, factory = problem_task(problem_file)
    return factory(**kwargs)


__all__ = ["problem_setting", "problem_task", "study_problem"]
