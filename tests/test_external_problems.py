"""The generic problem adapter (:mod:`mixopt.problem.external`) on pymoo's problems and on plain functions.

* Every CEC 2006 instance pymoo ships (``g1`` ... ``g24``) and its pressure vessel: the adapter
  reproduces pymoo's published optimum at pymoo's published optimal design, feasible; where
  pymoo's own data disagree (``DEFECTS``), the adapter's ``optimum_notes`` say so.
* G04 against the project's own hand-written G04: the same ``-f`` and feasibility everywhere.
* The penalised fitness puts every feasible design above every infeasible one (hypothesis).
* The project's DE and GA run on adapted instances and give valid records.
* Bad input gets an error naming the field and the value.
"""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.fitness.fitness import NAN_VIOLATION
from mixopt.harness.records import record_error
from mixopt.optimisers import run
from mixopt.optimisers.protocol import Problem, check_problem
from mixopt.optimisers.testproblems import G04
from mixopt.problem.design_space import CATEGORICAL, CONTINUOUS, INTEGER
from mixopt.problem.external import EQUALITY_TOL, FLOOR_SAMPLES, ExternalProblem

pymoo_problems = pytest.importorskip("pymoo.problems")
from pymoo.core.problem import ElementwiseProblem  # noqa: E402 - after the skip: pymoo is an optional extra
from pymoo.core.problem import Problem as PymooProblem  # noqa: E402
from pymoo.core.variable import Binary, Choice, Integer, Real  # noqa: E402

CEC2006 = tuple(f"g{i}" for i in range(1, 25))
INSTANCES = (*CEC2006, "pressure_vessel")
#: instances whose published optimal design in pymoo 0.6.2 does not reproduce its published value
#: feasibly, and the note the adapter must give (checked against pymoo's data, not typed in)
DEFECTS = {
    "g16": "infeasible",  # pymoo's x* is rounded: it violates an inequality by about 5e-6
    "g20": "infeasible",  # CEC 2006: no feasible point of g20 is known; pymoo's x* is the best infeasible one
    "pressure_vessel": "not the published optimum",  # x* has integer thicknesses; the value is the continuous optimum
}
#: pymoo's rounded g16 design is feasible within this (the equality tolerance, though its constraints are inequalities)
G16_SLACK = EQUALITY_TOL


def adapted(name: str) -> ExternalProblem:
    return ExternalProblem.from_pymoo(pymoo_problems.get_problem(name))


@pytest.fixture(scope="module")
def instances() -> dict[str, ExternalProblem]:
    return {name: adapted(name) for name in INSTANCES}


# -- the published optima -------------------------------------------------------------------------
@pytest.mark.parametrize("name", INSTANCES)
def test_declarations_follow_pymoo_and_the_protocol(name, instances):
    p, src = instances[name], pymoo_problems.get_problem(name)
    assert isinstance(p, Problem) and check_problem(p) is p
    assert p.n_var == src.n_var and np.array_equal(p.xl, src.xl) and np.array_equal(p.xu, src.xu)
    assert p.kinds == (CONTINUOUS,) * p.n_var and not p.integrality.any()
    assert len(p.constraint_names) == src.n_ieq_constr + src.n_eq_constr
    assert p.known_optimum == float(np.min(src.pareto_front())) and p.optimum_fitness == -p.known_optimum
    assert "pareto_front()" in p.reference_source


@pytest.mark.parametrize("name", [n for n in INSTANCES if n not in DEFECTS])
def test_the_published_optimal_design_gives_the_published_optimum_feasibly(name, instances):
    p = instances[name]
    ev = p.evaluate(p.optimum_set)
    assert ev.feasible.all(), (name, ev.violation)
    assert np.min(ev.objectives[:, 0]) == pytest.approx(p.known_optimum, rel=1e-9)
    assert np.max(ev.fitness) == pytest.approx(p.optimum_fitness, rel=1e-9)
    assert p.optimum_notes == ()


@pytest.mark.parametrize("name", sorted(DEFECTS))
def test_a_published_optimum_that_its_own_design_does_not_reproduce_is_noted(name, instances):
    p = instances[name]
    assert any(DEFECTS[name] in note for note in p.optimum_notes), p.optimum_notes
    if name == "g16":
        assert p.evaluate(p.optimum_set).violation.max() <= G16_SLACK


def test_equality_constraints_are_met_within_the_cec_tolerance(instances):
    """pymoo's x* of every instance with equalities meets them within the tolerance (g14, g15, g17
    and g21 right at it)."""
    for name in ("g3", "g5", "g13", "g14", "g15", "g17", "g21", "g22", "g23"):
        p = instances[name]
        h = p.evaluate(p.optimum_set).constraints[:, p.n_ieq:] + p.equality_tol  # back to |h|
        assert p.n_eq > 0 and np.all(h <= p.equality_tol * (1 + 1e-6)), (name, h.max())


def test_an_adapted_problem_travels_to_a_worker_process(instances):
    p = instances["g7"]
    q = pickle.loads(pickle.dumps(p))
    X = p.repair(p.optimum_x + np.random.default_rng(7).normal(size=(50, p.n_var)))
    assert np.array_equal(q.evaluate(X).fitness, p.evaluate(X).fitness) and q.optimum_notes == p.optimum_notes


def test_g04_agrees_with_the_projects_own_g04():
    ours, theirs = G04(), adapted("g4")
    rng = np.random.default_rng(4)
    X = np.vstack([ours.optimum_x, ours.xl + rng.random((500, 5)) * (ours.xu - ours.xl)])
    a, b = ours.evaluate(X), theirs.evaluate(X)
    assert np.allclose(a.fitness_raw, b.fitness_raw, rtol=1e-12) and np.array_equal(a.feasible, b.feasible)
    assert 0 < a.feasible.mean() < 1  # both kinds of design were compared
    assert b.fitness_raw[0] == pytest.approx(ours.optimum_fitness, rel=1e-9)
    assert theirs.optimum_fitness == pytest.approx(ours.optimum_fitness, rel=1e-12)


# -- the penalised fitness ------------------------------------------------------------------------
PROPERTY_INSTANCES = ("g1", "g4", "g6", "g7", "g8", "g9", "g10", "g13", "g24", "pressure_vessel")


@settings(max_examples=60, deadline=None)
@given(name=st.sampled_from(PROPERTY_INSTANCES), seed=st.integers(0, 2**32 - 1),
       spread=st.floats(1e-6, 0.3), n=st.integers(2, 60))
def test_every_feasible_design_scores_above_every_infeasible_one(instances, name, seed, spread, n):
    p = instances[name]
    rng = np.random.default_rng(seed)
    width = p.xu - p.xl
    near = p.optimum_x + spread * width * rng.standard_normal((n, p.n_var))  # feasible and infeasible ones
    X = p.repair(np.vstack([near, p.xl + rng.random((n, p.n_var)) * width]))
    ev = p.evaluate(X)
    assert np.all(np.isfinite(ev.fitness)) and np.all(ev.violation >= 0)
    assert np.array_equal(ev.feasible, ev.violation == 0)
    infeasible = ~ev.feasible
    assert np.array_equal(ev.fitness[infeasible], p.fitness_floor - ev.violation[infeasible])
    if ev.feasible.any() and infeasible.any():
        assert ev.fitness[ev.feasible].min() > ev.fitness[infeasible].max()
    i = int(rng.integers(len(X)))  # a design's fitness does not depend on its batch
    assert ev.fitness[i] == p.evaluate(X[i:i + 1]).fitness[0]


def test_a_feasible_design_below_the_floor_still_scores_above_the_infeasible_ones():
    # minimise x on [0, 10] subject to x <= 8: with the floor at -5 every feasible x > 5 lies below it
    p = ExternalProblem(lambda X: X[:, 0], lambda X: X[:, 0] - 8.0, [0.0], [10.0], fitness_floor=-5.0)
    ev = p.evaluate(np.array([[7.0], [8.0], [9.0]]))
    assert ev.feasible.tolist() == [True, True, False] and ev.fitness_raw[0] < p.fitness_floor  # what the clip is for
    assert ev.fitness[:2].min() > ev.fitness[2] == p.fitness_floor - ev.violation[2]
    # a violation too small to move a large floor (its ulp is about 1e-6) still scores below a clipped feasible design
    big = ExternalProblem(lambda X: 1e10 * X[:, 0], lambda X: X[:, 0] - 8.0, [0.0], [10.0], fitness_floor=-5e9)
    ev = big.evaluate(np.array([[7.0], [8.0 + 3e-9]]))
    assert ev.feasible.tolist() == [True, False] and ev.fitness[1] == big.fitness_floor
    assert ev.fitness[0] > ev.fitness[1]


def test_the_floor_lies_below_the_feasible_designs_of_a_box_sample(instances):
    """The default floor, from percentiles of the seeded sample, clips no feasible design of an
    independent sample of the box for these instances (g8's pole: a few, that tie at the floor)."""
    for name in ("g4", "g9", "g11", "g19", "g24"):
        p = instances[name]
        X = p.xl + np.random.default_rng(9).random((20 * FLOOR_SAMPLES, p.n_var)) * (p.xu - p.xl)
        ev = p.evaluate(X)
        assert ev.feasible.any() and ev.fitness_raw[ev.feasible].min() > p.fitness_floor, name


def test_a_design_whose_objective_is_not_finite_is_infeasible():
    p = ExternalProblem(lambda X: np.where(X[:, 0] > 0.5, np.nan, X[:, 0]), None, [0.0], [1.0])
    ev = p.evaluate(np.array([[0.25], [0.75]]))
    assert ev.feasible.tolist() == [True, False] and ev.violation[1] == NAN_VIOLATION
    assert np.isfinite(ev.fitness).all() and ev.fitness[0] > ev.fitness[1]


def test_an_equality_counts_as_met_within_its_tolerance():
    eps = 1e-3
    p = ExternalProblem(lambda X: X.sum(axis=1), None, [0.0, 0.0], [1.0, 1.0], equalities=lambda X: X[:, 0] - 0.5,
                        equality_tol=eps)
    ev = p.evaluate(np.array([[0.5 + eps / 2, 0.0], [0.5 - 2 * eps, 0.0]]))
    assert ev.feasible.tolist() == [True, False]
    assert ev.violation[1] == pytest.approx(eps, rel=1e-6)
    assert p.constraint_names == ("h1",)


# -- plain functions, integer and mixed-variable problems -----------------------------------------
def test_a_users_own_functions_join_with_their_optimum():
    # minimise (x1 - 1)^2 + (x2 - 2)^2 subject to x1 + x2 <= 2: the projection (0.5, 1.5), f* = 0.5
    def objective(X):
        return (X[:, 0] - 1.0) ** 2 + (X[:, 1] - 2.0) ** 2

    p = ExternalProblem(objective, lambda X: X[:, 0] + X[:, 1] - 2.0, [-5.0, -5.0], [5.0, 5.0], optimum=0.5,
                        optimum_x=[0.5, 1.5], var_names=("a", "b"), constraint_names=("sum",), name="projection")
    assert check_problem(p) is p and p.optimum_notes == () and p.reference_source == "given"
    ev = p.evaluate(p.optimum_set)
    assert ev.feasible[0] and ev.fitness[0] == -0.5 and p.optimum_fitness == -0.5
    assert p.describe([0.5, 1.5]) == {"a": 0.5, "b": 1.5}
    wrong = ExternalProblem(objective, lambda X: X[:, 0] + X[:, 1] - 2.0, [-5.0, -5.0], [5.0, 5.0], optimum=0.4,
                            optimum_x=[0.5, 1.5])
    assert any("not the published optimum" in n for n in wrong.optimum_notes)
    assert ExternalProblem(_square, None, [0.0], [1.0], optimum=0.0).reference_source == "given"
    one_by_one = ExternalProblem(lambda x: objective(x[None, :])[0], lambda x: x.sum() - 2.0, [-5.0, -5.0],
                                 [5.0, 5.0], elementwise=True, fitness_floor=p.fitness_floor)
    X = p.repair(np.random.default_rng(2).normal(size=(20, 2)) * 3)
    assert np.array_equal(one_by_one.evaluate(X).fitness, p.evaluate(X).fitness)


class IntegerKnapsack(PymooProblem):
    """Maximise 3 a + 2 b (minimise the negative) with 2 a + b <= 7 over integers 0..4: a = 2, b = 3, f* = -12
    (the other corners of the constraint: (1, 4) and (3, 1) give 11)."""

    def __init__(self):
        super().__init__(n_var=2, n_obj=1, n_ieq_constr=1, xl=0, xu=4, vtype=int)

    def _evaluate(self, x, out, *args, **kwargs):
        assert x.dtype.kind == "i", x.dtype  # the adapter hands integer genes over as integers
        out["F"] = -(3 * x[:, 0] + 2 * x[:, 1])
        out["G"] = 2 * x[:, 0] + x[:, 1] - 7

    def _calc_pareto_front(self):
        return -12.0


def test_an_integer_pymoo_problem_has_integer_genes():
    p = ExternalProblem.from_pymoo(IntegerKnapsack())
    assert p.kinds == (INTEGER, INTEGER) and p.integrality.all() and p.optimum_x is None
    assert p.repair([[2.6, 4.7]]).tolist() == [[3.0, 4.0]]
    X = np.array([[a, b] for a in range(5) for b in range(5)], float)
    ev = p.evaluate(X)
    assert np.max(ev.fitness) == p.optimum_fitness == 12.0 and X[np.argmax(ev.fitness)].tolist() == [2.0, 3.0]
    with pytest.raises(ValueError, match=r"gene 'x1' \(column 0\) of design 0 must be an integer .* got 2.5"):
        p.evaluate([[2.5, 1.0]])


class MixedVariables(ElementwiseProblem):
    def __init__(self, **vars_):
        super().__init__(vars=vars_ or {"on": Binary(), "mode": Choice(options=["slow", "fast"]),
                                        "n": Integer(bounds=(0, 3)), "z": Real(bounds=(-1.0, 2.0))},
                         n_obj=1, n_ieq_constr=1)

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = (X["z"] - 0.5) ** 2 + X["n"] + (2.0 if X["mode"] == "slow" else 0.0) + (1.0 if X["on"] else 0.0)
        out["G"] = [0.25 - X["z"]]


def test_a_mixed_variable_pymoo_problem_keeps_its_kinds_and_choices():
    src = MixedVariables()
    p = ExternalProblem.from_pymoo(src)
    assert p.var_names == ("on", "mode", "n", "z") and p.kinds == (INTEGER, CATEGORICAL, INTEGER, CONTINUOUS)
    assert p.choices[1] == ("slow", "fast") and check_problem(p) is p
    x = np.array([1.0, 0.0, 2.0, 0.75])
    want = src.evaluate(np.array([{"on": True, "mode": "slow", "n": 2, "z": 0.75}], dtype=object),
                        return_as_dictionary=True)["F"][0, 0]
    assert p.evaluate(x[None, :]).objectives[0, 0] == want == 0.0625 + 2 + 2 + 1
    assert p.describe(x)["mode"] == "slow"
    rec = run(p, "ga", budget=400, rng=1)
    assert record_error(rec.to_json()) is None and rec.feasible


# -- the project's optimisers on adapted instances ------------------------------------------------
@pytest.mark.parametrize(("name", "method", "gap"), [("g24", "de", 1e-2), ("g4", "ga", 5e-2)])
def test_the_projects_optimisers_run_on_an_adapted_instance(instances, name, method, gap):
    p = instances[name]
    rec = run(p, method, budget=2000, rng=0)
    assert record_error(rec.to_json()) is None, record_error(rec.to_json())
    assert rec.feasible and rec.nfev <= 2000 and set(rec.constraints) == set(p.constraint_names)
    assert rec.fitness <= p.optimum_fitness * (1 + 1e-9)  # no design beats the published optimum
    assert (p.optimum_fitness - rec.fitness) / abs(p.optimum_fitness) < gap
    again = run(p, method, budget=2000, rng=0)
    assert again.x == rec.x and again.fitness == rec.fitness  # same seed, same run


# -- bad input --------------------------------------------------------------------------------------
class Unbounded(PymooProblem):
    def __init__(self):
        super().__init__(n_var=2, n_obj=1)

    def _evaluate(self, x, out, *args, **kwargs):
        out["F"] = x.sum(axis=1)


def _square(X):
    return (X**2).sum(axis=1)


@pytest.mark.parametrize(("make", "error", "match"), [
    (lambda: pymoo_problems.get_problem("zdt1"), ValueError, r"ZDT1 has n_obj = 2: ExternalProblem wraps single"),
    (Unbounded, ValueError, r"Unbounded has no bounds: xl is None"),
    (lambda: 3.0, TypeError, r"from_pymoo takes a pymoo Problem .* got float without \['n_var'"),
    (lambda: PymooProblem(n_var=3, n_obj=1, xl=np.zeros(2), xu=np.ones(2)), ValueError,
     r"n_var = 3 but xl and xu hold 2 bounds"),
    (lambda: MixedVariables(z=Real()), ValueError, r"variable 'z' \(Real\) has no bounds: bounds = \(None, None\)"),
    (lambda: MixedVariables(z=Choice(options=[])), ValueError, r"variable 'z' is a Choice without options"),
])
def test_a_bad_pymoo_problem_is_refused_naming_the_field(make, error, match):
    with pytest.raises(error, match=match):
        ExternalProblem.from_pymoo(make())


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"xl": [0.0, np.nan]}, r"xl\[1\] \(gene 'x2'\) must be a finite number, got nan"),
    ({"xu": [np.inf, 1.0]}, r"xu\[0\] \(gene 'x1'\) must be a finite number, got inf"),
    ({"xl": [0.0, 2.0]}, r"gene 'x2' has xl = 2 > xu = 1 \(did you swap the lower and upper bounds\?\)"),
    ({"xl": None}, r"has no bounds: xl is None"),
    ({"xl": [0.0, 0.0, 0.0]}, r"xl and xu must have one bound per gene each, got 3 and 2"),
    ({"integrality": [True]}, r"integrality must hold one flag per gene \(2\), got shape \(1,\)"),
    ({"xl": [0.5, 0.0], "integrality": [True, False]}, r"integer gene 'x1' needs integral bounds, got xl = 0.5"),
    ({"var_names": ("a", "a")}, r"var_names must be 2 distinct names, got \['a', 'a'\]"),
    ({"constraint_names": ("c1", "c2")}, r"constraint_names must be 1 distinct names"),
    ({"equality_tol": -1e-4}, r"equality_tol must be a finite number >= 0, got -0.0001"),
    ({"fitness_floor": np.nan}, r"fitness_floor must be a finite number, got nan"),
    ({"optimum": np.inf}, r"optimum \(the published f\*\) must be a finite number, got inf"),
    ({"optimum_x": [1.0, 2.0, 3.0]}, r"optimum_x must hold 2 genes per design, got shape \(1, 3\)"),
    ({"objective": lambda X: np.column_stack([X[:, 0], X[:, 1]])}, r"the objective must give one value per design"),
    ({"objective": lambda X: np.full(len(X), np.nan)}, rf"not finite at any of {FLOOR_SAMPLES} designs sampled"),
    ({"constraints": lambda X: X[:, :1] if len(X) == 1 else X},  # 1 column at the probe, 2 in the floor's sample
     rf"the inequality constraints for {FLOOR_SAMPLES} designs must have shape \({FLOOR_SAMPLES}, 1\), got shape "
     rf"\({FLOOR_SAMPLES}, 2\)"),
    ({"objective": "x**2"}, r"objective must be a function of the population, got str"),
    ({"constraints": 0.0}, r"constraints must be a function of the population or None, got float"),
])
def test_bad_functions_or_bounds_are_refused_naming_the_field(kwargs, match):
    args = {"objective": _square, "constraints": lambda X: X[:, 0] - 0.5, "xl": [0.0, 0.0], "xu": [1.0, 1.0]}
    args.update(kwargs)
    error = TypeError if match.startswith(("objective must", "constraints must")) else ValueError
    with pytest.raises(error, match=match):
        ExternalProblem(args.pop("objective"), args.pop("constraints"), args.pop("xl"), args.pop("xu"), **args)


@pytest.mark.parametrize(("X", "match"), [
    ([[0.5, 0.5, 0.5]], r"a population must have shape \(n_pop, 2\) with genes \['x1', 'x2'\], got shape \(1, 3\)"),
    ([0.5, 0.5], r"got shape \(2,\)"),
    ([[0.5, 1.5]], r"gene 'x2' \(column 1\) of design 0 is above its upper bound \(bounds \[0, 1\]\), got 1.5"),
    ([[0.5, 0.5], [-0.1, 0.5]], r"gene 'x1' \(column 0\) of design 1 is below its lower bound"),
    ([[np.nan, 0.5]], r"gene 'x1' \(column 0\) of design 0 must be finite"),
    ([["0.5", "0.5"]], r"a population holds numbers"),
])
def test_a_bad_population_is_refused_naming_the_gene_and_value(X, match):
    p = ExternalProblem(_square, None, [0.0, 0.0], [1.0, 1.0])
    with pytest.raises(ValueError, match=match):
        p.evaluate(X)


def test_a_pymoo_problem_whose_reference_fails_is_adapted_with_a_note():
    class BrokenFront(Unbounded):
        def __init__(self):
            PymooProblem.__init__(self, n_var=2, n_obj=1, xl=0.0, xu=1.0)

        def _calc_pareto_front(self):
            raise FileNotFoundError("front.csv")

    p = ExternalProblem.from_pymoo(BrokenFront())
    assert p.known_optimum is None and p.optimum_fitness is None
    assert any("pareto_front() raised FileNotFoundError: front.csv" in n for n in p.optimum_notes), p.optimum_notes
