"""The suite's problems and the factory of its studies (:func:`suite_problem`).

This module is the problem factory of every suite run, so it is part of each run's code
version (:func:`~mixopt.harness.code_versions.method_version` covers the factory's module and
what it imports): it imports the problems and nothing of the studies, so an edit to the
suite's analysis, its report or the league keeps every finished run of the suite.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..problem import MixingArmProblem
from ..problem.external import ExternalProblem
from .problem_file import study_problem

__all__ = ["PROBLEMS", "SUITE_DATA", "SuiteProblem", "has_model", "suite_problem"]

SUITE_DATA = Path(__file__).parent / "data" / "suite"


@dataclass(frozen=True)
class SuiteProblem:
    """One problem of the suite: ``kind`` ``"default"`` (the mixing arm's envelope problem),
    ``"file"`` (a problem file, ``source`` its path) or ``"pymoo"`` (``source`` the name for
    ``pymoo.problems.get_problem``); ``why``: what the problem adds to the suite."""

    name: str
    kind: str
    source: str
    why: str


#: the suite's problems (the module docstring); the variants' numbers are in their files
PROBLEMS: dict[str, SuiteProblem] = {p.name: p for p in (
    SuiteProblem("mixing_arm", "default", "", "the default problem: the mixing arm on its working envelope"),
    SuiteProblem("mixing_arm_single_condition", "file", str(SUITE_DATA / "mixing_arm_single_condition.toml"),
                 "the paper's own problem: one design condition"),
    SuiteProblem("mixing_arm_cost_tight", "file", str(SUITE_DATA / "mixing_arm_cost_tight.toml"),
                 "a material budget the default optimum's carbon fibre exceeds: another assignment or active set"),
    SuiteProblem("mixing_arm_heavy_load", "file", str(SUITE_DATA / "mixing_arm_heavy_load.toml"),
                 "twice the mixing resistance: the drives and strength constraints weigh more"),
    SuiteProblem("pump_boom", "file", str(Path(__file__).parents[1] / "spec" / "data" / "pump_boom_problem.toml"),
                 "another machine: four steel sections of a pump boom"),
    *(SuiteProblem(g, "pymoo", g, f"CEC 2006 {g.upper()} (pymoo), a published optimum nobody here computed")
      for g in ("g1", "g4", "g6", "g7", "g9", "g10")),
    SuiteProblem("pressure_vessel", "pymoo", "pressure_vessel",
                 "pymoo's pressure vessel (an engineering design problem, 4 genes, 4 constraints); pymoo declares "
                 "every gene continuous and publishes the continuous version's optimum, 5885.3 (its published "
                 "design is the integer version's, f = 6059.71: the suite's table carries that note)"),
)}


def suite_problem(name: str):
    """The problem object of suite problem ``name`` (the factory of the suite's studies)."""
    if name not in PROBLEMS:
        raise ValueError(f"suite: unknown problem {name!r}; the suite's problems: {list(PROBLEMS)}")
    p = PROBLEMS[name]
    if p.kind == "default":
        return MixingArmProblem()
    if p.kind == "file":
        return study_problem(p.source)
    from pymoo.problems import get_problem  # pymoo loads in a second: only where an outside instance is asked for

    return ExternalProblem.from_pymoo(get_problem(p.source), name=name)


def has_model(name: str) -> bool:
    """Whether suite problem ``name`` has the CasADi model the gradient methods need."""
    return PROBLEMS[name].kind in ("default", "file")
