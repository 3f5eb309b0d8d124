"""Selectable genes: ``[design] fixed`` in a problem file holds continuous genes at the base
arm's values, and the optimisers see fewer variables (mixopt/problem/design_space.py)."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mixopt.optimisers import run
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.spec.checks import SpecError
from mixopt.spec.problem import default_problem_path, load_problem_spec

FIXED = ["joint_range_deg", "length_mm_2"]


def problem_file(tmp_path, fixed_line: str):
    """The default problem file with one more line in its [design] table."""
    text = default_problem_path().read_text()
    assert "\n[design]\n" in text
    arm = default_problem_path().parent
    text = text.replace("\n[design]\n", f"\n[design]\n{fixed_line}\n")
    path = tmp_path / "fixed.toml"
    # the arm file the default problem names, found beside the copy
    for line in text.splitlines():
        if line.startswith("arm = "):
            name = line.split("=", 1)[1].strip().strip('"')
            text = text.replace(line, f'arm = "{arm / name}"')
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def default():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def fixed(default, tmp_path_factory):
    path = problem_file(tmp_path_factory.mktemp("fixed"), f"fixed = {FIXED!r}".replace("'", '"'))
    # the default problem's sample, so that fitness values compare (a new sample would be drawn
    # over the smaller space otherwise)
    return load_problem(path, normalisation=default.normalisation)


def test_the_default_problem_fixes_nothing(default):
    assert default.spec.fixed_genes == () and default.space.fixed == ()
    assert default.n_var == 4 * 3 + 1 and len(default.var_names) == default.n_var


def test_fixed_genes_leave_the_gene_vector(default, fixed):
    assert fixed.spec.fixed_genes == ("length_mm_2", "joint_range_deg")  # layout order, whatever the file's
    assert fixed.n_var == default.n_var - 2 and fixed.space.n_continuous == default.space.n_continuous - 2
    assert fixed.var_names == tuple(k for k in default.var_names if k not in FIXED)
    keep = [i for i, k in enumerate(default.var_names) if k not in FIXED]
    np.testing.assert_array_equal(fixed.xl, default.xl[keep])
    np.testing.assert_array_equal(fixed.xu, default.xu[keep])
    np.testing.assert_array_equal(fixed.integrality, default.integrality[keep])
    np.testing.assert_array_equal(fixed.baseline_x, default.baseline_x[keep])


def test_the_evaluation_sees_the_fixed_genes_at_the_base_arms_values(default, fixed):
    keep = [i for i, k in enumerate(default.var_names) if k not in FIXED]
    rng = np.random.default_rng(3)
    X = default.space.latin_hypercube(6, 11)
    X[:, [default.var_names.index(k) for k in FIXED]] = default.baseline_x[[default.var_names.index(k) for k in FIXED]]
    a, b = default.evaluate(X), fixed.evaluate(X[:, keep])
    np.testing.assert_array_equal(a.fitness, b.fitness)
    np.testing.assert_array_equal(a.constraints, b.constraints)
    x = X[rng.integers(len(X)), keep]
    arm = fixed.decode(x)
    assert arm.working_range_rad == default.base.working_range_rad
    assert arm.segments[2].length_m == default.base.segments[2].length_m
    np.testing.assert_array_equal(fixed.encode(arm), x)


@pytest.mark.slow  # two symbolic models of the whole envelope (about 50 s): in CI's second command
def test_the_gradient_model_takes_the_free_genes_only(default, fixed):
    keep = [i for i, k in enumerate(default.var_names) if k not in FIXED]
    mats = [0, 0, 0]
    x1, F1, g1 = default.casadi_model(mats)
    x2, F2, g2 = fixed.casadi_model(mats)
    assert x2.shape[0] == x1.shape[0] - 2
    nc = default.space.n_continuous
    full = default.space.latin_hypercube(1, 5)[0, :nc]
    full[[default.var_names.index(k) for k in FIXED]] = default.baseline_x[[default.var_names.index(k) for k in FIXED]]
    f1 = ca.Function("f1", [x1], [F1, g1])(full)
    f2 = ca.Function("f2", [x2], [F2, g2])(full[[i for i in keep if i < nc]])
    # the same model: the fixed genes enter as constants, which CasADi folds (a last-digit change)
    assert float(f2[0]) == pytest.approx(float(f1[0]), rel=1e-14, abs=0)
    np.testing.assert_allclose(np.asarray(f2[1]), np.asarray(f1[1]), rtol=1e-12, atol=1e-12)


def test_ga_runs_on_a_problem_with_fixed_genes(default, fixed):
    rec = run(fixed, "ga", budget=200, rng=5, population=20)
    assert rec.nfev <= 200 and len(rec.x) == fixed.n_var and np.all(np.isfinite(rec.x))
    arm = fixed.decode(rec.x)
    assert arm.working_range_rad == default.base.working_range_rad
    assert arm.segments[2].length_m == default.base.segments[2].length_m
    assert fixed.evaluate(np.asarray(rec.x)[None]).fitness[0] == pytest.approx(rec.fitness, rel=1e-12)


@pytest.mark.parametrize("line, words", [
    ('fixed = ["joint_range_deg", "length_mm_7"]', ["design.fixed", "length_mm_7", "length_mm_2"]),
    ('fixed = ["material_1"]', ["design.fixed", "material_1", "one choice"]),
    ('fixed = "joint_range_deg"', ["design.fixed", "list"]),
    ('fixed = ["length_mm_0", "length_mm_0"]', ["design.fixed", "distinct"]),
])
def test_a_bad_fixed_list_names_the_file_and_the_field(tmp_path, line, words):
    path = problem_file(tmp_path, line)
    with pytest.raises(SpecError) as e:
        load_problem_spec(path)
    assert str(e.value).startswith(str(path)) and all(w in str(e.value) for w in words), str(e.value)


def test_fixing_every_continuous_gene_is_refused(tmp_path):
    every = [f"{g}_{s}" for s in range(3) for g in ("length_mm", "outer_diameter_mm", "wall_thickness_mm")]
    path = problem_file(tmp_path, f"fixed = {[*every, 'joint_range_deg']!r}".replace("'", '"'))
    with pytest.raises(SpecError, match="at least one must stay free"):
        load_problem_spec(path)


def test_an_arm_off_a_fixed_value_is_not_encoded_silently(default, fixed):
    arm = default.base.replace_segment(2, length_m=default.base.segments[2].length_m + 0.1)
    with pytest.raises(SpecError, match="'length_mm_2' is fixed"):
        fixed.encode(arm)


def test_fixing_other_genes_of_equal_bounds_is_another_normalisation_sample(tmp_path):
    """The sample is keyed by the problem: two files that fix different genes but leave equal
    bound vectors (lengths given the diameters' range, then a length or a diameter fixed) must
    not share a cached sample."""
    problems = []
    for k, gene in enumerate(("length_mm_0", "outer_diameter_mm_0")):
        folder = tmp_path / str(k)
        folder.mkdir()
        path = problem_file(folder, f'fixed = ["{gene}"]')
        text = path.read_text()
        assert "length_mm = [820.0, 1460.0]" in text
        path.write_text(text.replace("length_mm = [820.0, 1460.0]", "length_mm = [110.0, 245.0]"))
        problems.append(load_problem(path))
    a, b = problems
    np.testing.assert_array_equal(a.xl, b.xl)
    np.testing.assert_array_equal(a.xu, b.xu)
    assert a.fingerprint() != b.fingerprint()
