"""Exact accounting: every evaluation counted, every budget spent (or the record says why).

A strict counter (a :class:`BudgetedProblem` that refuses any call not fitting its budget)
wraps the problem, and every built-in method and every adapter runs on it. Documented
exceptions to "spends the whole budget":

* ``ga`` at the paper's settings: ``budget // population`` generations, and elites and
  unchanged children are not re-evaluated, so it uses less (``exact_budget=True`` spends it);
* ``sqp``: a gradient method stops at convergence or its iteration limit; its ``nfev``
  counts the solver's calls of the CasADi graph, and its monitoring evaluations of the exact
  model (``extra["n_evaluate"]``) stay within the budget too;
* ``pymoo:CMAES``: stops by its own tolerances when it has converged.
"""

from __future__ import annotations

import numpy as np
import pytest

from mixopt.optimisers import PEER_METHODS, BudgetedProblem, BudgetExhausted, run
from mixopt.optimisers import testproblems as tp
from mixopt.problem import MixingArmProblem

BUILTIN = ("ga", "pso", "de", "nsga2", "sqp")
#: methods allowed to use less than the budget, and why (see the module docstring)
UNDER_BUDGET = {"ga": "paper generations, unchanged designs not re-evaluated", "sqp": "converges",
                "pymoo:CMAES": "its own tolerances"}
BUDGET = 400
#: methods run at a smaller budget here: egobox refits its kriging model every evaluation
#: (about 0.1 s an iteration at 40 evaluations, and O(n^3)), and caps budgets at 300
SMALL_BUDGETS = {"egobox:Egor": 40}


@pytest.mark.parametrize("method", BUILTIN + PEER_METHODS)
def test_strict_counter_every_method(method):
    budget = SMALL_BUDGETS.get(method, BUDGET)
    strict = BudgetedProblem(tp.mixed_integer(), budget, strict=True)
    rec = run(strict, method, budget=budget, rng=0)
    assert rec.success, rec.message
    assert strict.nfev <= budget
    if method == "sqp":
        assert rec.extra["n_evaluate"] == strict.nfev
    else:
        assert rec.nfev == strict.nfev  # the final record was served from the cache, not evaluated again
    if method in UNDER_BUDGET:
        if strict.nfev < budget and method != "sqp":
            assert f"used {rec.nfev} of the budget of {budget}" in rec.message
    else:
        assert strict.nfev == budget, rec.message


def test_strict_counter_refuses_and_the_default_spends_exactly():
    p = tp.sphere(2)
    strict = BudgetedProblem(p, 5, strict=True)
    strict.evaluate(np.zeros((3, 2)))
    with pytest.raises(BudgetExhausted, match="3 used, 3 more requested"):
        strict.evaluate(np.ones((3, 2)))
    assert strict.nfev == 3
    counted = BudgetedProblem(p, 5)
    counted.evaluate(np.ones((3, 2)))
    with pytest.raises(BudgetExhausted, match="evaluated 2 of a population of 3") as e:
        counted.evaluate(np.zeros((3, 2)))
    assert counted.nfev == 5 and len(e.value.evaluation.fitness) == 2
    assert counted.best_x.tolist() == [0.0, 0.0] and counted.lookup([0.0, 0.0]).fitness.tolist() == [0.0]
    assert counted.lookup([0.5, 0.5]) is None
    with pytest.raises(BudgetExhausted):
        counted.evaluate(np.zeros((1, 2)))


def test_mapped_evaluation_is_counted_in_the_main_process():
    strict = BudgetedProblem(tp.sphere(), 1000, strict=True)
    rec = run(strict, "pso", budget=1000, rng=0, map=map, chunks=4)
    assert rec.nfev == strict.nfev == 1000 and strict.n_calls == 40  # 10 iterations x 4 mapped blocks


def test_ga_exact_budget_runs_past_the_paper_generations():
    paper = run(tp.rastrigin(), "ga", budget=1234, rng=0)
    exact = run(tp.rastrigin(), "ga", budget=1234, rng=0, exact_budget=True)
    assert paper.nit == 12 and paper.nfev < 1234 and f"used {paper.nfev} of the budget of 1234" in paper.message
    assert exact.nfev == 1234 and exact.nit > 12 and exact.options["generations"] is None
    assert "spent the budget of 1234 evaluations" in exact.message
    assert exact.history.nfev[-1] == 1234
    with pytest.raises(ValueError, match="either 'generations'"):
        run(tp.sphere(), "ga", budget=1000, generations=5, exact_budget=True)


def test_ga_exact_budget_ends_when_nothing_changes():
    rec = run(tp.sphere(2), "ga", budget=300, rng=0, exact_budget=True, pc=0.0, pm=0.0, pm_max=0.0, population=10)
    assert rec.nfev == 10 and rec.nit == 300 and "variation changed too few designs" in rec.message


# -- declared kinds, repair, one check per evaluate on the mixing arm ----------------------------------
@pytest.fixture(scope="module")
def arm():
    return MixingArmProblem()


def test_arm_declares_kinds_and_choices(arm):
    S = arm.space.n_seg
    assert arm.kinds == ("continuous",) * (3 * S + 1) + ("categorical",) * S
    keys = tuple(arm.space.catalogue.keys)
    assert arm.choices[-1] == keys and arm.choices[0] is None
    assert len(keys) == int(arm.xu[-1] - arm.xl[-1]) + 1


def test_arm_repair_makes_any_population_evaluable(arm):
    rng = np.random.default_rng(0)
    X = arm.xl - 0.3 * (arm.xu - arm.xl) + rng.random((20, arm.n_var)) * 1.6 * (arm.xu - arm.xl)
    with pytest.raises(ValueError, match="bound"):
        arm.evaluate(X)
    R = arm.repair(X)
    assert np.all(R >= arm.xl) and np.all(R <= arm.xu)
    assert np.array_equal(R[:, arm.integrality], np.rint(R[:, arm.integrality]))
    inside = (X >= arm.xl) & (X <= arm.xu) & ~arm.integrality
    assert np.array_equal(R[inside], X[inside])
    assert len(arm.evaluate(R).fitness) == 20


def test_arm_evaluate_checks_once(arm, monkeypatch):
    calls = []
    original = type(arm.space).check

    def counting(self, X):
        calls.append(len(X))
        return original(self, X)

    monkeypatch.setattr(type(arm.space), "check", counting)
    arm.evaluate(arm.baseline_x[None, :])
    assert calls == [1]
    arm.space.to_evaluation(arm.baseline_x[None, :])  # on its own, it still checks
    assert calls == [1, 1]


def test_arm_bounds_cannot_be_changed_by_a_caller(arm):
    with pytest.raises(ValueError, match="read-only"):
        arm.space._xl[0] = 0.0
    xl = arm.xl
    xl[0] = -1.0  # the public property is a fresh copy
    assert arm.xl[0] != -1.0


def test_adapter_with_choices_on_the_arm(arm):
    rec = run(arm, "pymoo:MixedVariableGA", budget=100, rng=0)
    assert rec.nfev == 100 and rec.design["segments"][0]["material"] in arm.choices[-1]


def test_arm_fitness_does_not_depend_on_the_batch(arm):
    """Run records serve the final design's evaluation from the population it was evaluated
    in, so a design's fitness must be the same alone and in any batch (bit for bit)."""
    X = arm.space.latin_hypercube(97, seed=97)
    together = arm.evaluate(X).fitness_raw
    alone = np.array([arm.evaluate(X[i:i + 1]).fitness_raw[0] for i in range(len(X))])
    assert np.array_equal(together, alone)
