"""The numpy and CasADi sides of the gradient model agree at random designs and values.

Two pieces are written for numpy and again as CasADi expressions (``mixopt.problem.graph.parts``):

* the gene-to-design mapping (``DesignSpace.to_evaluation``): bit for bit, but the joint range,
  which the graph computes as ``x * pi / 180`` and numpy as ``x * (pi / 180)`` (one ulp apart,
  kept so, see ``graph.parts``);
* the envelope aggregation and the weighted score (``fitness``): the score is one function
  (``fitness.weighted_score``), clipped to ``SCORE_CLIP`` in numpy only; inside the clip the
  two agree bit for bit at one condition, and to round-off over the envelope (numpy's mean is
  an ``einsum``, the graph's a sum of products); outside it the graph goes on linearly.
"""

from __future__ import annotations

from dataclasses import replace
from functools import cache

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.evaluation.config import default_config
from mixopt.fitness.fitness import SCORE_CLIP, Normalisation, fitness, weighted_score
from mixopt.problem import MixingArmProblem
from mixopt.problem.graph import parts
from mixopt.spec.metrics import senses
from mixopt.spec.problem import Objective

#: a design space of fixed genes and restricted materials (one segment with a single choice)
FIXED = ("length_mm_2", "joint_range_deg")
MATERIALS = (("Q345", "40Cr", "Al6061", "CFRP"), ("Q345", "CFRP"), ("Q345",))
#: the paper's four objectives plus a mean-aggregated and a worst-case one
SIX = ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct", "energy_j", "f1_hz")


@cache
def problem(name: str) -> MixingArmProblem:
    default = MixingArmProblem()
    if name == "default":
        return default
    spec = default.spec
    if name == "fixed genes":
        segs = tuple(replace(s, materials=m) for s, m in zip(spec.segments, MATERIALS))
        return MixingArmProblem(spec=replace(spec, segments=segs, fixed_genes=FIXED),
                                normalisation=default.normalisation)
    # six objectives, their envelope aggregate "mean" or "worst"
    how = name.split()[-1]
    objectives = tuple(Objective(k, s, k) for k, s in zip(SIX, senses(SIX)))
    upper = ((1.5, 1.0, 1.5, 1.5, 1.5), (1.5, 1.0, 1.0, 1.0), (1.5, 1.0, 1.0), (1.0, 1.0), (1.0,))
    norm = Normalisation(np.array([500.0, 60.0, 150.0, 20.0, 2500.0, 1.2]),
                         np.array([830.0, 1750.0, 800.0, 47.0, 7800.0, 7.5]), np.zeros(6), np.ones(6), {},
                         SIX, senses(SIX))
    return MixingArmProblem(spec=replace(spec, objectives=objectives, ahp_upper_triangle=upper),
                            config=replace(default_config(), envelope_aggregate=how), normalisation=norm)


PROBLEMS = ("default", "fixed genes")
SCORED = ("default", "six objectives, mean", "six objectives, worst")


@cache
def design_function(name: str) -> ca.Function:
    pt = parts(problem(name), None)
    return ca.Function("design", [pt.x, pt.p], [pt.design])


@cache
def aggregate_function(name: str, at_condition: bool) -> tuple[ca.Function, int]:
    """``(F, g)`` of the graph from its per-condition calls' metrics and constraints."""
    p = problem(name)
    pt = parts(p, None, p.evaluator.default_condition() if at_condition else None)
    ev = p.evaluator
    L = ev.n_loads
    ms = [ca.SX.sym(f"m{a}", L * len(ev.metric_names)) for a in range(len(pt.columns))]
    gs = [ca.SX.sym(f"g{a}", L * len(ev.constraint_names)) for a in range(len(pt.columns))]
    F, g = pt.aggregate(ms, gs)
    return ca.Function("aggregate", [*ms, *gs], [F, g]), len(pt.columns)


def _design(p: MixingArmProblem, data) -> np.ndarray:
    """A random gene vector of ``p``'s box (any continuous value, any material choice)."""
    n = p.space.n_continuous
    u = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)))
    mats = [data.draw(st.integers(0, len(m) - 1)) for m in p.space.segment_materials]
    return np.concatenate([p.xl[:n] + u * (p.xu[:n] - p.xl[:n]), mats])


@settings(max_examples=60, deadline=None)
@given(st.sampled_from(PROBLEMS), st.data())
def test_the_gene_to_design_mapping_agrees(name, data):
    p = problem(name)
    x = _design(p, data)
    n, S = p.space.n_continuous, p.space.n_seg
    want = p.space.to_evaluation(x[None])[0]
    got = np.array(design_function(name)(x[:n], p.material_parameters(x[n:]))).ravel()
    r = 3 * S  # the joint range, rad
    other = np.arange(len(want)) != r
    np.testing.assert_array_equal(got[other], want[other])
    np.testing.assert_array_max_ulp(got[r], want[r], maxulp=1)


def _objective_values(norm: Normalisation, scores: np.ndarray) -> np.ndarray:
    """Objective values whose (unclipped) scores are about ``scores``."""
    s = np.where(np.asarray(norm.senses) < 0, 1.0 - scores, scores)
    return norm.minimum + s * (norm.maximum - norm.minimum)


@settings(max_examples=80, deadline=None)
@given(st.sampled_from(SCORED), st.data())
def test_the_score_agrees_at_one_condition_and_the_graph_is_the_unclipped_sum(name, data):
    p = problem(name)
    norm, idx = p.normalisation, [p.evaluator.metric_names.index(k) for k in p.objective_names]
    scores = np.array(data.draw(st.lists(st.floats(-1.6, 2.6), min_size=p.n_obj, max_size=p.n_obj)))
    values = _objective_values(norm, scores)
    fn, _ = aggregate_function(name, True)
    m = np.zeros(fn.size1_in(0))
    m[idx] = values  # the first load's metrics: the condition's
    F_graph = float(fn(m, np.zeros(fn.size1_in(1)))[0])
    raw = fitness(values[None], np.zeros((1, 1)), norm, p.weights)[0][0]
    unclipped = float(weighted_score(list(values), norm, p.weights, clip=False))
    assert F_graph == unclipped
    s = norm.scores(values[None])
    if np.all((s > SCORE_CLIP[0]) & (s < SCORE_CLIP[1])):
        assert F_graph == raw  # bit for bit


def test_beyond_the_clip_the_graph_goes_on_and_numpy_stops():
    p = problem("default")
    norm, idx = p.normalisation, [p.evaluator.metric_names.index(k) for k in p.objective_names]
    fn, _ = aggregate_function("default", True)
    values = _objective_values(norm, np.array([0.5, 3.0, 0.5, 0.5]))  # stiffness a score of 3
    m = np.zeros(fn.size1_in(0))
    m[idx] = values
    F_graph = float(fn(m, np.zeros(fn.size1_in(1)))[0])
    raw = fitness(values[None], np.zeros((1, 1)), norm, p.weights)[0][0]
    assert F_graph - raw == pytest.approx(p.weights[1] * (3.0 - SCORE_CLIP[1]), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.sampled_from(SCORED), st.integers(0, 2**32 - 1))
def test_the_envelope_aggregate_and_score_agree(name, seed):
    p = problem(name)
    ev, env, norm = p.evaluator, p.envelope, p.normalisation
    n_m, L = len(ev.metric_names), ev.n_loads
    fn, n_cols = aggregate_function(name, False)
    assert (n_cols, L) == env.shape
    rng = np.random.default_rng(seed)
    values = rng.uniform(-1.0, 1.0, (1, n_cols, L, n_m))  # (design, angle, load, metric)
    idx = [ev.metric_names.index(k) for k in p.objective_names]
    values[..., idx] = norm.minimum + rng.uniform(0.0, 1.0, (1, n_cols, L, p.n_obj)) * (norm.maximum - norm.minimum)
    g = np.zeros(fn.size1_in(n_cols))
    F_graph = float(fn(*[values[0, a].ravel() for a in range(n_cols)], *[g] * n_cols)[0])
    objectives = env.aggregate_metrics(values, ev.metric_names)[:, idx]
    raw = fitness(objectives, np.zeros((1, 1)), norm, p.weights)[0][0]
    np.testing.assert_allclose(F_graph, raw, rtol=1e-14, atol=1e-15)
    # the worst-case objective (f1_hz) is the lowest over the grid (its mean would move F by
    # far more than the tolerance above, as the graph's mean did before the metric table)
    if "f1_hz" in p.objective_names:
        k = p.objective_names.index("f1_hz")
        assert objectives[0, k] == values[..., idx[k]].min()
