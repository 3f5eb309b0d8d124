"""The sizing sub-problem's geometric program: against a brute-force grid, the unit-load model,
random search and the bounds the front's hypervolume and gaps rest on."""

import math

import casadi as ca
import numpy as np
import pytest

from mixopt.evaluation import structure as st
from mixopt.studies.sizing_front import gp_fronts, mass_bounds, run_study
from mixopt.studies.sizing_gp import SizingGP, SizingProblem, build_spec, sizing_metrics


@pytest.fixture(scope="module")
def spec():
    return build_spec()


def _grid_min(spec, materials, fixed, target, load_spec=None, n=401):
    """Brute force: segment 0's (D, t) on an n x n grid, segments 1-2 fixed, numpy model."""
    D0, t0 = np.meshgrid(np.linspace(110, 245, n), np.linspace(4, 20, n))
    X = np.column_stack([D0.ravel(), t0.ravel()] + [np.full(D0.size, v) for v in fixed])
    ev = SizingProblem(load_spec or spec, materials=materials, target_n_per_mm=target).evaluate(X)
    m = np.where(ev.feasible, ev.objectives[:, 0], np.inf)
    return float(m.min()), X[int(np.argmin(m))]


@pytest.mark.parametrize("materials,tool_load,target", [((0, 0, 0), None, 900.0), ((2, 0, 3), None, 700.0),
                                                        ((2, 1, 1), 6e4, 100.0)])
def test_gp_matches_a_brute_force_grid(spec, materials, tool_load, target):
    """A 2-variable GP (segment 0 free, the others fixed by equal bounds) against a 401 x 401
    grid of the numpy model: the GP is never beaten and the grid comes within its resolution.
    The third case has a 60 kN tool load, so the stress constraint binds instead of stiffness."""
    s = spec if tool_load is None else build_spec(max_tool_load_n=tool_load)
    fixed_mm = [200.0, 8.0, 160.0, 6.0]
    b = [((0.110, 0.245), (0.004, 0.020)), ((0.2, 0.2), (0.008, 0.008)), ((0.16, 0.16), (0.006, 0.006))]
    gp = SizingGP(s, bounds=b)
    r = gp.mass(materials, target)
    assert r is not None and r["verified"]
    grid, x_best = _grid_min(s, materials, fixed_mm, target)
    assert r["tube_mass_kg"] <= grid * (1 + 1e-6)
    # grid spacing 0.34 mm in D, 0.04 mm in t: the grid's best is within 1 % of the optimum
    assert grid <= r["tube_mass_kg"] * 1.01
    m = sizing_metrics(s, np.array([r["D_mm"]]) / 1e3, np.array([r["t_mm"]]) / 1e3, materials)
    if tool_load is None:
        assert m["stiffness_n_per_mm"][0] == pytest.approx(target, rel=1e-5)  # the target binds
    else:
        assert m["stress_ratio"][0].max() == pytest.approx(1.0, rel=1e-5)  # the stress limit binds


def test_compliance_is_the_unit_load_model_at_the_pose(spec):
    """The GP's posynomial (lever-arm coefficients) equals the evaluation model's unit-load
    compliance (``segment_compliance``, vertical entry) with the same thin-wall sections,
    plus the turret and the frozen joints."""
    rng = np.random.default_rng(3)
    D = rng.uniform(0.11, 0.245, spec.n_seg)
    t = rng.uniform(0.004, 0.02, spec.n_seg)
    mats = (1, 2, 3)
    pts = [ca.DM([p[0], 0.0, p[1]]) for p in spec.points_xz]
    total = spec.fixed_compliance_m_per_n
    for s in range(spec.n_seg):
        A, I = math.pi * D[s] * t[s], math.pi * D[s] ** 3 * t[s] / 8
        E, G = spec.youngs[mats[s]], spec.shear[mats[s]]
        C = np.array(ca.evalf(st.segment_compliance(pts[s + 1], pts[s + 2], pts[4], E, G, A, I, 2 * I,
                                                    spec.shear_coefficient)))
        total += C[2, 2]
    ours = sizing_metrics(spec, D[None], t[None], mats)["compliance_m_per_n"][0]
    assert ours == pytest.approx(total, rel=1e-12)


def test_gp_optimum_is_not_beaten_by_random_search(spec):
    """All six section genes free, one assignment: 40,000 random designs of the numpy model
    never beat the GP at the target, and the GP's design is feasible there."""
    mats, target = (3, 0, 2), 500.0
    r = SizingGP(spec).mass(mats, target)
    prob = SizingProblem(spec, materials=mats, target_n_per_mm=target)
    X = prob.xl + np.random.default_rng(0).random((40_000, prob.n_var)) * (prob.xu - prob.xl)
    ev = prob.evaluate(X)
    assert ev.feasible.any()
    assert ev.objectives[ev.feasible, 0].min() >= r["tube_mass_kg"]
    x = np.ravel(np.column_stack([r["D_mm"], r["t_mm"]]))
    assert np.all(prob.evaluate(x[None]).constraints <= 1e-6)


def test_mass_bounds_bracket_the_exact_front(spec):
    """The convexity / monotonicity bounds between swept targets contain the exact GP value."""
    gp = SizingGP(spec)
    mats = (3, 2, 0)
    fronts = gp_fronts(spec, np.geomspace(60, 1100, 12), gp=gp, assignments=[mats])
    a = fronts["assignments"][0]
    ks = np.geomspace(a["nodes_k"][0] * 1.01, a["nodes_k"][-1] * 0.999, 15)
    lo, hi = mass_bounds(a["nodes_k"], a["nodes_m"], ks)
    exact = np.array([gp.mass(mats, k)["tube_mass_kg"] for k in ks])
    assert np.all(lo <= exact * (1 + 1e-6)) and np.all(exact <= hi * (1 + 1e-6))
    assert np.median(hi / lo) < 1.02  # tight where the front is not steep (12 targets only)


def test_small_study_runs_and_no_optimiser_beats_the_certified_front(spec):
    out = run_study(spec, materials=(0, 0, 0), n_targets=10, budget=400, nsga2_seeds=1, ga_seeds=1,
                    ga_target_fractions=(0.5,))
    assert out["gp_solver"]["failed_numpy_verification"] == 0
    gaps = out["nsga2"]["runs"][0]["mass_gap_pct"]
    assert gaps and min(gaps) >= -1e-4
    lo, hi = out["hv_envelope"]
    assert 0 < lo <= hi and out["nsga2"]["runs"][0]["hv_ratio"][0] <= 1 + 1e-6
    g = out["ga"][0]
    assert all(r["mass_gap_pct"] is None or r["mass_gap_pct"] >= -1e-4 for r in g["runs"])
    assert out["full_model_check"] and "full_stiffness_n_per_mm" in out["full_model_check"][0]
