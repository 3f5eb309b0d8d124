"""The adapters of issue 31 on the constrained test problems, and the declared constraint handling.

G04 (six constraints, two active at the optimum) and the material trap (its continuous
relaxation and its runner-up mislead; the optimum has its constraint active), each adapter
with the constraint handling that suits it, within a stated budget and tolerance (a
fraction of |f*| for G04, absolute for the trap, whose material genes must be exact). Where a
library cannot at a budget these tests can afford, the case is a strict xfail with what it
reached (measured with seed 3).
"""

from __future__ import annotations

import numpy as np
import pytest

from mixopt.optimisers import run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.base import STATUS_SUCCESS
from mixopt.optimisers.peers import CONSTRAINT_HANDLING

#: (method, problem, options) -> (budget, tolerance on the gap: relative for g04, absolute for the trap)
CASES = {
    ("nlopt:COBYLA", "g04", "native"): (1000, 1e-6),
    ("nlopt:MMA", "g04", None): (1000, 1e-6),
    ("nlopt:SLSQP", "g04", None): (1000, 1e-5),
    ("egobox:Egor", "g04", "native"): (40, 1e-6),
    ("nlopt:COBYLA", "material_trap", "native"): (1000, 1e-8),
    ("nlopt:MMA", "material_trap", None): (300, 1e-5),
    ("nlopt:SLSQP", "material_trap", None): (300, 1e-5),
    ("egobox:Egor", "material_trap", "native"): (40, 5e-2),
    ("nlopt:ISRES", "g04", "native"): (5000, 1e-3),
    ("optuna:TPE", "g04", "native"): (200, 1e-3),
    ("optuna:CmaEs", "g04", "penalty"): (200, 1e-3),
    ("optuna:NSGAII", "g04", "native"): (500, 1e-3),
    ("nlopt:ISRES", "material_trap", "native"): (3000, 1e-2),
    ("optuna:TPE", "material_trap", "native"): (200, 1e-2),
    ("optuna:CmaEs", "material_trap", "penalty"): (200, 1e-2),
    ("optuna:NSGAII", "material_trap", "native"): (500, 1e-2),
}
#: the cases a library cannot reach at these budgets, and why
XFAIL = {
    ("nlopt:ISRES", "g04", "native"): "ISRES (stochastic ranking ES) is 0.9 % short of G04's optimum after 5,000",
    ("optuna:TPE", "g04", "native"): "TPE is 1.5 % short of G04's optimum even after 300 trials (about 13 ms each)",
    ("optuna:CmaEs", "g04", "penalty"): "optuna's CMA-ES (penalty only) is 1.1 % short of G04 even after 300 trials",
    ("optuna:NSGAII", "g04", "native"): "optuna's NSGA-II (population 50) is 1.5 % short of G04 even after 1,000",
    ("nlopt:ISRES", "material_trap", "native"): "ISRES ends at the trap's runner-up materials (1, 2) even after 5,000",
    ("optuna:TPE", "material_trap", "native"): "TPE ends at the trap's runner-up materials (1, 2) even after 300",
    ("optuna:CmaEs", "material_trap", "penalty"): "CMA-ES ends at the trap's runner-up materials (1, 2) even after 300",
    ("optuna:NSGAII", "material_trap", "native"): "NSGA-II ends at the trap's runner-up materials (1, 2) even after 1,000",
}
PROBLEMS = {"g04": tp.g04, "material_trap": tp.material_trap}


def _case_id(case) -> str:
    method, problem, constraints = case
    return f"{method}-{problem}-{constraints or 'default'}"


@pytest.mark.parametrize("case", [pytest.param(c, id=_case_id(c), marks=pytest.mark.xfail(reason=XFAIL[c], strict=True))
                                  if c in XFAIL else pytest.param(c, id=_case_id(c)) for c in CASES])
def test_new_adapter_on_the_constrained_problems(case):
    method, name, constraints = case
    budget, tol = CASES[case]
    problem = PROBLEMS[name]()
    rec = run(problem, method, budget=budget, rng=3, **({} if constraints is None else {"constraints": constraints}))
    assert rec.status == STATUS_SUCCESS, rec.message
    assert rec.feasible
    gap = problem.optimum_fitness - rec.fitness
    assert gap <= (tol * abs(problem.optimum_fitness) if name == "g04" else tol), gap
    integ = problem.integrality
    assert np.array_equal(np.asarray(rec.x)[integ], problem.optimum_x[integ])


def test_the_record_declares_the_constraint_handling():
    p = tp.g04
    assert run(p(), "optuna:TPE", budget=20, rng=0).extra["constraint_handling"] == "penalty"
    assert run(p(), "optuna:TPE", budget=20, rng=0, constraints="native").extra["constraint_handling"] == "native"
    assert run(p(), "nlopt:COBYLA", budget=30, rng=0, constraints="native").extra["constraint_handling"] == "native"
    assert run(p(), "pymoo:DE", budget=200, rng=0).extra["constraint_handling"] == "penalty"
    fd = run(tp.material_trap(), "nlopt:MMA", budget=60, rng=0, gradients="finite-differences")
    exact = run(tp.material_trap(), "nlopt:MMA", budget=60, rng=0)
    assert fd.extra["constraint_handling"] == "native" and "forward differences" in fd.extra["gradients"]
    assert exact.extra["constraint_handling"] == "exact" and exact.njev > 0
    assert exact.extra["n_evaluate"] <= exact.nfev <= 60  # exact re-evaluations are counted in nfev
    assert set(CONSTRAINT_HANDLING) == {"penalty", "native", "exact"}


def test_constraint_options_are_checked():
    with pytest.raises(ValueError, match=r"optuna:CmaEs: option 'constraints' must be one of \('penalty',\)"):
        run(tp.g04(), "optuna:CmaEs", budget=10, constraints="native")
    with pytest.raises(ValueError, match="nlopt:ISRES: option 'constraints' must be one of"):
        run(tp.g04(), "nlopt:ISRES", budget=10, constraints="exact")
    with pytest.raises(TypeError, match="gradients='model' needs casadi_model_parametric"):
        run(tp.g04(), "nlopt:SLSQP", budget=10, gradients="model")


def test_egobox_caps_its_budget_and_says_why(monkeypatch):
    from mixopt.optimisers.peers import with_egobox

    monkeypatch.setattr(with_egobox, "MAX_BUDGET", 12)  # a run at the real cap costs 300 evaluations of EGO
    rec = run(tp.sphere(2), "egobox:Egor", budget=20, rng=0)
    assert rec.nfev == 12 and rec.success and rec.extra["budget_cap"]["max_budget"] == 12
    assert "spent its maximum budget of 12 evaluations" in rec.message and "O(n^3)" in rec.message


def test_nlopt_gradient_run_spends_the_strict_counter_exactly():
    from mixopt.optimisers import BudgetedProblem

    strict = BudgetedProblem(tp.sphere(), 137, strict=True)  # 137 is no multiple of n + 1 = 6
    rec = run(strict, "nlopt:SLSQP", budget=137, rng=0)
    assert strict.nfev == rec.nfev == 137 and rec.success
