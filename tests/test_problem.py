"""The design space and MixingArmProblem: encoding, validation, batching."""

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import mixopt
from mixopt.problem import Evaluation, MixingArmProblem
from mixopt.spec import SpecError


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


def test_public_api_names(problem):
    assert isinstance(mixopt.MixingArmProblem(), MixingArmProblem)
    assert problem.n_var == 13 and problem.n_obj == 4
    assert problem.xl.shape == problem.xu.shape == (13,)
    assert problem.integrality.sum() == 3
    assert problem.var_names[9] == "joint_range_deg"
    # Table 3 bounds
    assert problem.xl[[0, 1, 9]].tolist() == [820, 110, 25] and problem.xu[[0, 1, 9]].tolist() == [1460, 245, 170]


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1))
def test_decode_encode_round_trip(seed):
    problem = MixingArmProblem(normalisation=load_norm())
    x = problem.space.latin_hypercube(1, seed)[0]
    assert problem.encode(problem.decode(x)) == pytest.approx(x, rel=1e-12, abs=1e-12)


_NORM = []


def load_norm():
    if not _NORM:
        from mixopt.fitness import load_normalisation

        _NORM.append(load_normalisation())
    return _NORM[0]


def test_baseline_round_trip(problem):
    assert problem.decode(problem.baseline_x) == problem.base


def test_evaluate_shapes_and_batch_consistency(problem):
    X = problem.space.latin_hypercube(7, seed=5)
    e = problem.evaluate(X)
    assert e.objectives.shape == (7, 4) and e.constraints.shape == (7, problem.n_constr)
    assert e.fitness.shape == e.feasible.shape == (7,)
    single = problem.evaluate(X[3:4])
    assert single.metrics[0] == pytest.approx(e.metrics[3], rel=1e-13)


@pytest.mark.parametrize("col,value,msg", [
    (0, 2000.0, r"gene 'length_mm_0' \(column 0\) of design 0 is above its upper bound 1460"),
    (4, 50.0, r"gene 'outer_diameter_mm_1' \(column 4\) of design 0 is below its lower bound 110"),
    (2, float("nan"), r"gene 'wall_thickness_mm_0' \(column 2\) of design 0 must be finite, got nan"),
    (10, 1.5, r"gene 'material_0' \(column 10\) of design 0 must be an integer material index"),
    (12, 4.0, r"gene 'material_2' \(column 12\) of design 0 is above its upper bound 3"),
    (9, -5.0, r"gene 'joint_range_deg' \(column 9\) of design 0 is below its lower bound 25"),
])
def test_bad_genes_name_the_gene(problem, col, value, msg):
    X = problem.baseline_x[None].copy()
    X[0, col] = value
    with pytest.raises(SpecError, match=msg):
        problem.evaluate(X)


def test_wrong_population_shape_says_what_it_expected(problem):
    with pytest.raises(SpecError, match=r"shape \(n_pop, 13\)"):
        problem.evaluate(np.zeros((3, 12)))
    with pytest.raises(SpecError, match=r"shape \(n_pop, 13\)"):
        problem.evaluate(np.zeros(13))


def test_casadi_model_matches_evaluate_without_smoothing(problem):
    import casadi as ca

    n = problem.space.n_continuous
    x, F, g = problem.casadi_model(problem.baseline_x[n:], smooth=None)
    Fv, gv = ca.Function("f", [x], [F, g])(problem.baseline_x[:n])
    e = problem.evaluate(problem.baseline_x[None])
    assert float(Fv) == pytest.approx(e.fitness_raw[0], rel=1e-10)
    # each gradient row is one constraint at one condition; its worst case over the envelope is
    # the evaluation's constraint (the drive-overload rows hold by construction and are left out)
    rows = np.array([j for j, _, _ in problem.gradient_constraint_rows()])
    gv = np.array(gv).ravel()
    used = sorted(set(rows))
    worst = np.array([gv[rows == j].max() for j in used])
    assert worst == pytest.approx(e.constraints[0][used], rel=1e-10, abs=1e-12)


def test_bad_weights_are_rejected():
    with pytest.raises(ValueError, match="weights"):
        MixingArmProblem(weights=[0.5, 0.5, 0.5, 0.5])


@settings(max_examples=40, deadline=None)
@given(st.integers(1, 12), st.integers(0, 3), st.data())
def test_evaluation_take_and_concat_are_inverse(n, n_metrics, data):
    """Splitting a record into row blocks (take) and joining them (concat) gives it back exactly,
    metrics included; a record without X or metrics (a plug-in's own type) is read by ``of``."""
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31 - 1)))
    ev = Evaluation(rng.random((n, 3)), rng.random((n, 2)), rng.random((n, 4)) - 0.5, rng.random(n), rng.random(n),
                    rng.random(n) > 0.5, rng.random(n), rng.random((n, n_metrics)) if n_metrics else None,
                    tuple(f"m{i}" for i in range(n_metrics)), ("a", "b", "c", "d"))
    cuts = sorted(data.draw(st.lists(st.integers(0, n), max_size=4)))
    edges = [0, *cuts, n]
    back = Evaluation.concat(ev.take(slice(a, b)) for a, b in zip(edges[:-1], edges[1:]))
    for k in ("X", "objectives", "constraints", "fitness", "fitness_raw", "feasible", "violation", "metrics"):
        a, b = getattr(ev, k), getattr(back, k)
        assert (a is None and b is None) or np.array_equal(a, b), k
    assert back.metric_names == ev.metric_names and back.constraint_names == ev.constraint_names
    idx = rng.permutation(n)[: max(1, n // 2)]
    assert np.array_equal(ev.take(idx).fitness, ev.fitness[idx])

    @dataclass(frozen=True)
    class Foreign:  # the six arrays of the optimiser protocol, nothing else
        fitness: list
        fitness_raw: list
        feasible: list
        violation: list
        objectives: list
        constraints: list

    f = Foreign(*(getattr(ev, k).tolist() for k in ("fitness", "fitness_raw", "feasible", "violation", "objectives",
                                                    "constraints")))
    got = Evaluation.of(f)
    assert got.X.shape == (n, 0) and got.metrics is None
    assert np.array_equal(got.objectives, ev.objectives) and got.feasible.dtype == bool
    # a counter keeps no metrics per design; a record that has none is returned as it is
    assert Evaluation.of(ev, metrics=False).metrics is None and Evaluation.of(got) is got


def test_evaluation_concat_refuses_nothing():
    with pytest.raises(ValueError, match="at least one part"):
        Evaluation.concat([])
