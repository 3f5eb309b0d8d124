"""AHP, normalisation, weighted-sum fitness and constraint handling."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.fitness import ahp, default_settings, fitness, from_upper_triangle, load_normalisation
from mixopt.fitness.fitness import SCORE_CLIP, SENSES, Normalisation, settings_from_dict
from mixopt.fitness.provenance import model_fingerprint
from mixopt.spec import SpecError


def test_ahp_textbook_case():
    """Saaty's 3x3 example as published with the R package Prize (ahp() example output)."""
    r = ahp([[1, 2, 5], [1 / 2, 1, 3], [1 / 5, 1 / 3, 1]])
    assert r.weights == pytest.approx([0.5815521, 0.3089956, 0.1094523], abs=5e-8)
    assert r.consistency_ratio < 0.01


def test_ahp_consistent_matrix_has_zero_ci():
    w = np.array([0.4, 0.3, 0.2, 0.1])
    r = ahp(np.outer(w, 1 / w))
    assert r.weights == pytest.approx(w, rel=1e-12)
    assert r.lambda_max == pytest.approx(4, rel=1e-12)
    assert abs(r.consistency_index) < 1e-12


def test_ahp_flags_inconsistency():
    r = ahp(from_upper_triangle([[9, 1 / 9], [9]]))  # a > b, b > c, but c > a
    assert r.consistency_ratio > 0.10
    with pytest.raises(SpecError, match="inconsistent"):
        settings_from_dict({"criteria": ["mass", "stiffness", "strength", "efficiency"],
                            "upper_triangle": [[9, 1 / 9, 9], [9, 1 / 9], [9]],
                            "normalisation": {"samples": 10, "seed": 1}})


def test_default_weights_are_the_papers():
    s = default_settings()
    assert s.weights == pytest.approx([0.30, 0.25, 0.25, 0.20], abs=0.002)
    assert s.ahp.consistency_ratio < 0.10


@pytest.mark.parametrize("bad", [[[0, 1, 1], [1, 1], [1]], [[1, 1], [1, 1], [1]], [[float("nan"), 1, 1], [1, 1], [1]]])
def test_bad_pairwise_judgments_name_the_entry(bad):
    with pytest.raises(SpecError, match=r"upper_triangle|judgment"):
        from_upper_triangle(bad)


def _norm():
    return Normalisation(np.array([500.0, 100.0, 200.0, 20.0]), np.array([1000.0, 1500.0, 800.0, 60.0]),
                         np.zeros(4), np.ones(4), {})


def test_scores_invert_mass_and_clip():
    n = _norm()
    s = n.scores(np.array([[500.0, 1500.0, 800.0, 60.0], [1000.0, 100.0, 200.0, 20.0], [-1e9, 1e9, 1e9, 1e9]]))
    assert s[0] == pytest.approx([1, 1, 1, 1]) and s[1] == pytest.approx([0, 0, 0, 0])
    assert s[2] == pytest.approx([SCORE_CLIP[1]] * 4)


def test_feasible_always_ranks_above_infeasible_and_never_nan():
    n = _norm()
    w = np.array([0.3, 0.25, 0.25, 0.2])
    obj = np.array([[1e9, -1e9, -1e9, -1e9],   # awful but feasible
                    [500.0, 1500.0, 800.0, 60.0],  # excellent but slightly infeasible
                    [np.nan, np.nan, np.nan, np.nan]])
    g = np.array([[-1.0, -1.0], [1e-6, -1.0], [np.nan, 0.0]])
    raw, pen, feas, viol = fitness(obj, g, n, w)
    assert feas.tolist() == [True, False, False]
    assert pen[0] > pen[1] > pen[2]
    assert np.all(np.isfinite(pen)) and np.all(np.isfinite(raw))


def test_round_off_on_an_active_constraint_is_feasible():
    from mixopt.fitness.fitness import FEASIBILITY_TOL

    n = _norm()
    obj = np.array([[700.0, 900.0, 500.0, 40.0]] * 3)
    g = np.array([[2.8e-12, 0.0], [0.0, 0.0], [10 * FEASIBILITY_TOL, 0.0]])
    raw, pen, feas, viol = fitness(obj, g, n, np.full(4, 0.25))
    assert feas.tolist() == [True, True, False]
    assert pen[0] == raw[0] and pen[2] < -1


def test_stored_normalisation_belongs_to_this_model():
    """Fails when the model changed without regenerating the stored sample (benchmarks.sampling)."""
    n = load_normalisation()
    assert n.provenance["model"] == model_fingerprint(), (
        "stored normalisation is stale: run `python3 tasks.py run sampling --write-normalisation`")
    assert np.all(n.maximum > n.minimum)


def test_stored_normalisation_is_reproducible():
    from mixopt.commands.sampling import sample
    from mixopt.fitness.fitness import OBJECTIVES

    s = default_settings()
    problem, X, metrics, _ = sample(s.samples, s.seed)
    names = problem.evaluator.metric_names
    obj = metrics[:, [names.index(k) for k in OBJECTIVES]]
    n = load_normalisation()
    assert obj.min(0) == pytest.approx(n.minimum, rel=1e-12)
    assert obj.max(0) == pytest.approx(n.maximum, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.sampled_from((0.0, 1.0, -3.5, 1e300, -1e300, float("inf"), float("-inf"), float("nan"), 0.25,
                                 7.0)), min_size=4, max_size=4))
def test_scores_equal_the_nan_to_num_form_bitwise(row):
    # the form the committed results were computed with: NaN -> the clip's bottom via nan_to_num
    # (which also maps +-inf to +-max float), then the clip
    norm = Normalisation(np.array([0.0, 1.0, -2.0, 3.0]), np.array([2.0, 5.0, 2.0, 4.0]), np.zeros(4), np.ones(4), {})
    o = np.array([row, row[::-1]], float)
    raw = (o - norm.minimum) / (norm.maximum - norm.minimum)
    raw = np.where(np.array(SENSES) < 0, 1.0 - raw, raw)
    ref = np.clip(np.nan_to_num(raw, nan=SCORE_CLIP[0]), *SCORE_CLIP)
    assert np.array_equal(norm.scores(o), ref)
