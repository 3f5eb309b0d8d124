"""Other libraries' optimisers in the same harness: the protocol, lazy method names, adapters.

Every adapter of :data:`mixopt.optimisers.PEER_METHODS` runs on the shipped test problems:
it reaches the known optimum within the budget and tolerance stated in ``TARGETS``, the same
seed gives the same record, the budget is never exceeded and the global ``random`` and
``numpy.random`` states are left as they were.
"""

from __future__ import annotations

import json
import random
import sys
import textwrap

import numpy as np
import pytest

from mixopt.optimisers import PEER_METHODS, BudgetedProblem, Problem, RunRecord, check_problem, register, resolve, run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.base import STATUS_ERROR, STATUS_STOPPED, STATUS_SUCCESS

#: method -> (budget, tolerance on the fitness gap to the optimum). Integer genes must be exact.
#: nevergrad's NGOpt asks and tells one design at a time (about 5 ms per design here), so it
#: gets a smaller budget; pymoo's CMA-ES stops by its own tolerances well before 1,500.
#: optuna's samplers cost 3-12 ms per trial of their own (TPE the most), so they get small
#: budgets and wide tolerances; NLopt's ISRES converges slowly (its own 20 (n + 1)
#: population, stochastic ranking); egobox's EGO runs at small budgets only (at most
#: with_egobox.MAX_BUDGET, about 0.1 s per iteration here) and reaches these optima in 40.
TARGETS = {"pymoo:GA": (4000, 1e-2), "pymoo:DE": (4000, 1e-2), "pymoo:PSO": (2000, 1e-4),
           "pymoo:MixedVariableGA": (2000, 1e-2), "pymoo:CMAES": (1500, 1e-6), "pygmo:sade": (2000, 1e-4),
           "pygmo:pso_gen": (2000, 1e-4), "pygmo:ihs": (2000, 1e-2), "pygmo:gaco": (2000, 2e-2),
           "cma:bipop": (1500, 1e-6), "nevergrad:NGOpt": (400, 5e-2),
           "optuna:TPE": (300, 5e-2), "optuna:CmaEs": (200, 2e-2), "optuna:NSGAII": (1000, 1e-1),
           "nlopt:ISRES": (5000, 2e-1), "nlopt:COBYLA": (300, 1e-6), "nlopt:MMA": (300, 1e-8),
           "nlopt:SLSQP": (300, 1e-8), "egobox:Egor": (40, 1e-3)}

#: adapters that may stop before the budget by their library's own convergence test
EARLY_STOPPERS = {"pymoo:CMAES"}

#: known library failures, recorded as failed runs (status STATUS_ERROR with the error)
KNOWN_FAILURES = {("nevergrad:NGOpt", "sphere"): "nevergrad 1.0.12: NGOpt picks its MetaModel on a continuous "
                  "problem, whose surrogate step calls float() on a 1-element array, a TypeError under numpy 2.4"}


def test_every_adapter_has_a_target():
    assert set(TARGETS) == set(PEER_METHODS)


def _rng_state():
    return random.getstate(), np.random.get_state()[1].tobytes(), np.random.get_state()[2]  # noqa: NPY002 - the global stream under test


def _comparable(r: RunRecord) -> str:
    d = r.to_json()
    for k in RunRecord.TIMING_FIELDS:
        d.pop(k)
    return json.dumps(d, sort_keys=True)


@pytest.fixture(scope="module")
def runs():
    """Each adapter on sphere and on the mixed-integer sphere (seed 3), once per module."""
    random.seed(12345)
    np.random.seed(54321)  # noqa: NPY002 - a known global state, to check that no adapter changes it
    out = {}
    for method, (budget, _) in TARGETS.items():
        for name in ("sphere", "mixed_integer"):
            before = _rng_state()
            rec = run(tp.KNOWN_OPTIMA[name](), method, budget=budget, rng=3)
            out[method, name] = (rec, before == _rng_state())
    return out


@pytest.mark.parametrize("name", ["sphere", "mixed_integer"])
@pytest.mark.parametrize("method", sorted(TARGETS))
def test_adapter_reaches_the_optimum_within_its_budget(runs, method, name):
    rec, _ = runs[method, name]
    if (method, name) in KNOWN_FAILURES:
        assert rec.status == STATUS_ERROR and "TypeError" in rec.message  # a record, not a crash
        pytest.xfail(KNOWN_FAILURES[method, name])
    budget, tol = TARGETS[method]
    problem = tp.KNOWN_OPTIMA[name]()
    assert rec.status == STATUS_SUCCESS, rec.message
    assert rec.nfev <= budget
    if method not in EARLY_STOPPERS:
        assert rec.nfev == budget, rec.message
    assert problem.optimum_fitness - rec.fitness <= tol
    integ = problem.integrality
    assert np.array_equal(np.asarray(rec.x)[integ], problem.optimum_x[integ])
    assert rec.extra["library"] == method.split(":")[0] and rec.extra["library_version"] != "unknown"
    assert rec.extra["constraint_handling"] in ("penalty", "native", "exact")
    assert 0 < rec.eval_time_s <= rec.wall_time_s
    assert rec.history.nfev[-1] == rec.nfev and np.all(np.diff(rec.history.nfev) > 0)


@pytest.mark.parametrize("method", sorted(TARGETS))
def test_adapter_leaves_the_global_random_state(runs, method):
    assert all(runs[method, name][1] for name in ("sphere", "mixed_integer"))


@pytest.mark.parametrize("method", sorted(TARGETS))
def test_adapter_same_seed_same_record(runs, method):
    budget = min(200, TARGETS[method][0] // 2)  # EGO's small budgets
    a, b = (run(tp.mixed_integer(), method, budget=budget, rng=8) for _ in range(2))
    c = run(tp.mixed_integer(), method, budget=budget, rng=9)
    assert _comparable(a) == _comparable(b)
    assert a.x != c.x


@pytest.mark.parametrize("method", sorted(TARGETS))
def test_adapter_callback_stops_it(method):
    calls = []

    def stop_at_second(history):
        calls.append(history.nfev[-1])
        return len(calls) == 2

    rec = run(tp.mixed_integer(), method, budget=600, rng=0, callback=stop_at_second)
    assert rec.status == STATUS_STOPPED and len(calls) == 2 and rec.nfev < 600
    # the designs of the library's call in progress were evaluated, so they are counted
    assert rec.history.nfev[1] == calls[1] and rec.history.nfev[-1] == rec.nfev


def test_adapter_options_reach_the_library():
    rec = run(tp.sphere(), "pymoo:GA", budget=200, rng=0, pop_size=20)
    assert rec.options["pop_size"] == 20 and rec.nfev == 200 and rec.history.nfev == list(range(20, 201, 20))
    with pytest.raises(TypeError, match="popsize_typo"):
        run(tp.sphere(), "pygmo:sade", budget=200, popsize_typo=3)


def test_adapter_on_the_categorical_genes_uses_choices():
    """The mixed-variable GA and NGOpt see the material genes as choices over their labels."""
    from mixopt.optimisers.peers import Objective, with_nevergrad, with_pymoo

    class Labelled(tp.MixedInteger):
        kinds = ("continuous",) * 3 + ("categorical",) * 2
        choices = (None,) * 3 + (tuple("abcdefg"),) * 2

    p = BudgetedProblem(Labelled(), 10)
    mixed = with_pymoo.MixedProblem(Objective(p, 10), p)
    assert type(mixed.vars["x003"]).__name__ == "Choice" and mixed.vars["x003"].options == list("abcdefg")
    assert mixed.genes([{**{f"x{i:03d}": 0.1 for i in range(3)}, "x003": "a", "x004": "g"}]).tolist() == \
        [[0.1, 0.1, 0.1, -3.0, 3.0]]
    param = with_nevergrad.parametrization(p, 0)
    assert type(param[3]).__name__ == "Choice"
    assert with_nevergrad.genes(p, (0.0, 1.0, 2.0, "c", "d")).tolist() == [0.0, 1.0, 2.0, -1.0, 0.0]
    rec = run(Labelled(), "pymoo:MixedVariableGA", budget=1000, rng=0)
    assert rec.x[3:] == [2.0, -1.0]


def test_a_failing_library_gives_a_record():
    rec = run(tp.sphere(), "pygmo:sade", budget=200, rng=0, algorithm={"variant": 99})
    assert rec.status == STATUS_ERROR and "variant" in rec.message


# -- the protocol ----------------------------------------------------------------------------------
def test_the_test_problems_follow_the_protocol():
    for factory in (*tp.KNOWN_OPTIMA.values(), tp.infeasible, tp.zdt1):
        assert isinstance(check_problem(factory()), Problem)


def test_a_problem_missing_members_is_named():
    class Half:
        n_var, xl, xu = 2, np.zeros(2), np.ones(2)

        def evaluate(self, X):
            return None

    with pytest.raises(TypeError, match=r"missing \['integrality', 'var_names', 'kinds'"):
        run(Half(), "ga", budget=100)


def test_swapped_bounds_and_inconsistent_kinds_are_named():
    class Swapped(tp.Sphere):
        pass

    p = Swapped(2)
    p.xl, p.xu = p.xu.copy(), p.xl.copy()
    with pytest.raises(ValueError, match="did you swap the lower and upper bounds"):
        check_problem(p)

    class BadKinds(tp.MixedInteger):
        kinds = ("continuous",) * 5

    with pytest.raises(ValueError, match="'continuous' exactly where integrality is False"):
        check_problem(BadKinds())

    class NoChoices(tp.MixedInteger):
        kinds = ("continuous",) * 3 + ("categorical",) * 2

    with pytest.raises(ValueError, match="categorical gene 3 needs 7 choices"):
        check_problem(NoChoices())


# -- method names ----------------------------------------------------------------------------------
def test_register_and_module_function_names(tmp_path, monkeypatch):
    @register("test:first-design")
    def first_design(problem, *, budget, rng=None, callback=None):
        from mixopt.optimisers.base import History, best_record

        x = problem.repair(np.asarray(problem.xl)[None, :])[0]
        problem.evaluate(x[None, :])
        return best_record(problem, "test:first-design", None, x, History(), nfev=1, njev=0, nit=1, wall=0.0,
                           status=0, message="one design", options={})

    rec = run(tp.sphere(), "test:first-design", budget=5)
    assert rec.nfev == 1 and "used 1 of the budget of 5" in rec.message
    (tmp_path / "my_optimiser.py").write_text(textwrap.dedent("""
        import numpy as np
        from mixopt.optimisers.base import History, best_record

        def corner(problem, *, budget, rng=None, callback=None):
            x = np.asarray(problem.xu, float)
            problem.evaluate(x[None, :])
            return best_record(problem, "my_optimiser:corner", None, x, History(), nfev=1, njev=0, nit=1,
                               wall=0.0, status=0, message="corner", options={})
    """))
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_optimiser", raising=False)
    rec = run(tp.sphere(2), "my_optimiser:corner", budget=3)
    assert rec.x == [5.12, 5.12] and rec.method == "my_optimiser:corner"
    with pytest.raises(ValueError, match="neither registers 'my_optimiser:nothing' nor defines a function"):
        resolve("my_optimiser:nothing")
    with pytest.raises(ValueError, match="cannot import 'no_such_module_xyz'"):
        resolve("no_such_module_xyz:fn")


def test_gradient_method_needs_the_gradient_protocol():
    class NoGraph:  # the problem protocol, no casadi_model
        def __init__(self):
            self.inner = tp.sphere(2)
            for k in ("n_var", "xl", "xu", "integrality", "var_names", "kinds", "choices", "objective_names",
                      "constraint_names", "baseline_x"):
                setattr(self, k, getattr(self.inner, k))

        def evaluate(self, X):
            return self.inner.evaluate(X)

        def repair(self, X):
            return self.inner.repair(X)

    assert isinstance(NoGraph(), Problem)
    with pytest.raises(TypeError, match="sqp: the problem NoGraph has no casadi_model"):
        run(NoGraph(), "sqp", budget=100)
    assert run(NoGraph(), "pso", budget=100, rng=0).nfev == 100


def test_the_record_describes_a_design_only_through_the_problem():
    from mixopt.optimisers import run
    from mixopt.optimisers.testproblems import sphere

    plain = run(sphere(), "de", budget=200, rng=0)
    assert plain.design == {}  # the optimiser layer has no idea what a design is

    class Worded(type(sphere())):
        def describe(self, x):
            return {"first_gene": float(x[0])}

    worded = run(Worded(), "de", budget=200, rng=0)
    assert worded.design == {"first_gene": worded.x[0]}
