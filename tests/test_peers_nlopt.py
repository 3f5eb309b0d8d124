"""NLopt's gradient methods (``nlopt:MMA``, ``nlopt:SLSQP``) on the default problem, the envelope
problem, with the problem's CasADi model (handling ``"exact"``).

Over the envelope the gradient model's constraint vector has one row per (constraint,
condition it depends on), more rows than the problem has constraint names; NLopt's vector
constraint must be sized by the model's rows (it once was by the names, and every run ended
in a broadcast error). Each run also checks that the Python and numpy global random states
are left as they were and do not steer the run (the seed goes through the run's generator
and NLopt's own ``srand``).
"""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest
from test_peers_seeding import _comparable, _global_state  # one copy of the seeding helpers

from mixopt.optimisers import run
from mixopt.optimisers.base import STATUS_SUCCESS
from mixopt.problem import MixingArmProblem

#: evaluation-equivalents per run, a Jacobian costing one evaluation (cost_ratio 1): a few solves
BUDGET = 200
#: the certified reference of the default problem
F_REF = json.loads((Path(__file__).resolve().parents[1] / "results" / "reference.json").read_text())["reference"][
    "fitness"]
#: the largest gap to F_REF accepted at BUDGET (measured with seed 3: MMA 0.42 %, SLSQP 0.056 %)
MAX_GAP = 1e-2


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def runs(problem):
    """Each method twice with seed 3, under two different global states."""
    out = {}
    for method in ("nlopt:MMA", "nlopt:SLSQP"):
        recs, kept = [], []
        for global_seed in (12345, 678):
            random.seed(global_seed)
            np.random.seed(global_seed)  # noqa: NPY002 - a known global state, to check that the run leaves it
            before = _global_state()
            recs.append(run(problem, method, budget=BUDGET, rng=3, cost_ratio=1.0))
            kept.append(before == _global_state())
        out[method] = recs, kept
    return out


def test_the_envelope_model_has_more_constraint_rows_than_names(problem):
    """The premise of the tests below: a vector sized by the names cannot hold the model's rows."""
    assert len(problem.gradient_constraint_rows()) > len(problem.constraint_names)


@pytest.mark.parametrize("method", ["nlopt:MMA", "nlopt:SLSQP"])
def test_gradient_method_solves_the_envelope_problem(runs, method):
    rec = runs[method][0][0]
    assert rec.status == STATUS_SUCCESS, rec.message
    assert rec.feasible and rec.extra["constraint_handling"] == "exact"
    assert rec.njev > 0 and rec.extra["solves"] >= 1 and rec.extra["failures"] == 0
    assert rec.extra["evaluation_equivalents"] <= BUDGET
    assert (F_REF - rec.fitness) / abs(F_REF) <= MAX_GAP, rec.fitness


@pytest.mark.parametrize("method", ["nlopt:MMA", "nlopt:SLSQP"])
def test_gradient_method_leaves_the_global_random_state(runs, method):
    (a, b), kept = runs[method]
    assert all(kept)
    assert _comparable(a) == _comparable(b)  # the global state differed between the two runs
