"""The working envelope: quadrature, the affine load decomposition, worst-case constraints."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.evaluation import Evaluator
from mixopt.evaluation.envelope import Envelope, aggregation, constraint_scope, grid_weights
from mixopt.problem import MixingArmProblem


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


# -- quadrature -----------------------------------------------------------------------------
@pytest.mark.parametrize("points", [3, 5, 9])
def test_simpson_weights_average_a_cubic_exactly(points):
    x = np.linspace(0.0, 1.0, points)
    assert grid_weights(points) @ x**3 == pytest.approx(0.25, abs=1e-14)


def test_trapezoid_weights_are_exact_for_lines_only():
    x = np.linspace(0.0, 1.0, 2)
    assert grid_weights(2) @ (3 * x + 1) == pytest.approx(2.5, abs=1e-14)
    assert abs(grid_weights(2) @ x**2 - 1 / 3) > 0.1  # the check can fail: a quadratic is not exact


@given(st.integers(1, 12))
@settings(max_examples=20, deadline=None)
def test_weights_are_positive_and_sum_to_one(points):
    w = grid_weights(points)
    assert len(w) == points and np.all(w > 0) and w.sum() == pytest.approx(1.0, abs=1e-14)


def test_envelope_rejects_bad_grids():
    with pytest.raises(ValueError, match="did you swap"):
        Envelope((500.0, 0.0), (0.3,), 147.0)
    with pytest.raises(ValueError, match="finite"):
        Envelope((float("nan"),), (0.3,), 147.0)
    with pytest.raises(ValueError, match="aggregate"):
        Envelope((0.0,), (0.3,), 147.0, aggregate="median")


def test_aggregation_rules_follow_the_metric_meaning():
    assert aggregation("efficiency_pct") == "mean"
    assert aggregation("efficiency_pct", "worst") == "min"
    assert aggregation("mass_kg", "worst") == "max"
    assert aggregation("min_safety_factor") == "min"
    assert aggregation("peak_torque_nm_2") == "max"
    assert constraint_scope("reach") == "angle" and constraint_scope("overload_1") == "condition"
    assert constraint_scope("torque_limit_0") == "design"


# -- the model ----------------------------------------------------------------------------------
def test_point_envelope_reproduces_the_single_condition_model(problem):
    """Drives sized at one condition and the arm evaluated there: the paper's design-point
    model, with the baseline on its calibrated figures of that reading (726 kg / 960 N/mm were
    the single-point calibration; the numbers below were measured with it)."""
    ev = problem.evaluator
    D = problem.space.to_evaluation(problem.baseline_x[None])
    c = ev.default_condition()
    point = Envelope((c[0],), (c[2],), c[1])
    rated = ev.size_drives(D, point)
    m, g = ev.evaluate_conditions(D, c, rated=rated)
    overload = [g[0, ev.constraint_names.index(f"overload_{j}")] for j in range(4)]
    # rated = margin x peak at the sizing condition: each drive runs at exactly 1 / margin
    assert overload == pytest.approx([1 / ev.config.sizing_margin - 1] * 4, abs=1e-12)


def test_load_decomposition_is_exact(problem):
    """Torques at a resistance L from the affine pass equal those of a pass run at L alone:
    the 3-load graph with loads (L, 0, 500) against the same graph with (L, L, L)."""
    ev = problem.evaluator
    X = np.vstack([problem.baseline_x, problem.space.latin_hypercube(2, seed=5)])
    D = problem.space.to_evaluation(X)
    L = 217.0
    m_grid, g_grid = ev.evaluate_grid(D, [L, 0.0, 500.0], [math.radians(20.0)])
    m_one, g_one = ev.evaluate_conditions(D, [L, ev.config.concrete_weight_n, math.radians(20.0)])
    assert np.allclose(m_grid[:, 0, 0], m_one, rtol=1e-12, atol=1e-9)
    assert np.allclose(g_grid[:, 0, 0], g_one, rtol=1e-12, atol=1e-12)


def test_drives_sized_over_the_envelope_carry_every_condition(problem):
    X = np.vstack([problem.baseline_x, problem.space.latin_hypercube(4, seed=9)])
    ev = problem.evaluate_grid(X, np.linspace(0, 500, 6), np.radians(np.linspace(13, 36, 5)))
    names = problem.constraint_names
    over = ev.constraints[..., [names.index(f"overload_{j}") for j in range(4)]]
    assert over.max() <= 1e-9  # peak torque within the rating at every condition of a denser grid


def test_envelope_constraints_are_the_worst_case_of_the_grid(problem):
    X = np.vstack([problem.baseline_x, problem.space.latin_hypercube(3, seed=2)])
    env = problem.envelope
    full = problem.evaluate(X)
    grid = problem.evaluate_grid(X, env.loads_n, env.angles_rad)
    assert np.allclose(full.constraints, grid.constraints.max(axis=(1, 2)), rtol=0, atol=0)
    w = env.weights
    k = problem.objective_names.index("efficiency_pct")
    assert np.allclose(full.objectives[:, k], np.einsum("pal,al->p", grid.objectives[..., k], w), rtol=1e-13)


def test_baseline_serves_the_whole_envelope(problem):
    check = problem.envelope_check(problem.baseline_x[None], density=4)[0]
    assert check["feasible"], check
    assert check["conditions"] >= 16 * problem.envelope.size // 2


def test_a_point_design_fails_the_envelope(problem):
    """Feasible at the paper's design condition (drives sized there, the old problem), but its
    tool leaves the pan over part of the boom-angle band: infeasible now."""
    ev = problem.evaluator
    x = problem.baseline_x.copy()
    names = problem.var_names
    x[names.index("length_mm_1")] = 1050.0  # a shorter stick: the tool falls short of the pan at low boom angles
    D = problem.space.to_evaluation(x[None])
    c = ev.default_condition()
    point = Envelope((c[0],), (c[2],), c[1])
    m_old, g_old = ev.evaluate(D, envelope=point)
    assert g_old.max() <= 0, dict(zip(problem.constraint_names, g_old[0]))
    e = problem.evaluate(x[None])
    assert not e.feasible[0]
    violated = {n for n, g in zip(problem.constraint_names, e.constraints[0]) if g > 0}
    assert violated & {"reach", "tip_height"}, violated
    assert not problem.envelope_check(x[None])[0]["feasible"]


def test_non_finite_condition_is_refused(problem):
    with pytest.raises(ValueError, match="boom_angle_rad"):
        problem.evaluate(problem.baseline_x[None], condition=[300.0, 147.0, float("nan")])


def test_empty_population_gives_an_empty_record(problem):
    e = problem.evaluate(np.empty((0, problem.n_var)))
    assert e.fitness.shape == (0,) and e.constraints.shape == (0, problem.n_constr)


@pytest.mark.slow  # the interpreted model over the whole envelope (about 45 s): in CI's second command
def test_compiled_and_interpreted_agree_on_the_envelope(problem):
    X = np.vstack([problem.baseline_x, problem.space.latin_hypercube(2, seed=11)])
    D = problem.space.to_evaluation(X)
    m1, g1 = problem.evaluator.evaluate(D)
    m2, g2 = Evaluator(compiled=False).evaluate(D)
    assert np.allclose(m1, m2, rtol=1e-10, atol=1e-12) and np.allclose(g1, g2, rtol=1e-10, atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.integers(1, 40), st.sampled_from(((3, 3), (1, 1), (5, 2), (2, 4))), st.sampled_from(("mean", "worst")),
       st.integers(0, 2**31))
def test_aggregate_metrics_is_bitwise_one_metric_at_a_time(n_pop, shape, how, seed):
    # the reference: each metric on its own (numpy's einsum per metric, max, min), the form the
    # committed results were computed with; the batched form must not change a single bit
    names = ("mass_kg", "stiffness_n_per_mm", "deflection_mm", "f1_hz", "peak_torque_nm_1", "energy_j", "reach_m")
    env = Envelope(tuple(np.linspace(0, 500, shape[1])), tuple(np.linspace(0.2, 0.6, shape[0])), 1000.0, how)
    rng = np.random.default_rng(seed)
    v = rng.standard_normal((n_pop, *shape, len(names))) * 10.0 ** rng.uniform(-3, 5, len(names))
    w = np.outer(grid_weights(shape[0]), grid_weights(shape[1]))
    ref = np.empty((n_pop, len(names)))
    for m, name in enumerate(names):
        k = aggregation(name, how)
        ref[:, m] = (np.einsum("pal,al->p", v[..., m], w) if k == "mean" else
                     v[..., m].max(axis=(1, 2)) if k == "max" else v[..., m].min(axis=(1, 2)))
    got = env.aggregate_metrics(v, names)
    assert np.array_equal(got, ref)
    # and a design's row does not depend on the batch it came in, nor on the memory layout
    # (the evaluator hands over a slice when it pads the loads)
    assert np.array_equal(env.aggregate_metrics(v[:1], names), ref[:1])
    strided = np.repeat(v, 2, axis=-1)[..., ::2]  # the same values, every other element in memory
    assert not strided.flags.c_contiguous and np.array_equal(env.aggregate_metrics(strided, names), ref)
