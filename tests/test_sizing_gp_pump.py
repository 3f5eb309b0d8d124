"""The sizing sub-problem follows the problem's segment count: the 4-section pump boom.

The GP's posynomial is checked against the evaluation model's unit-load compliance, a GP
with one free segment against a brute-force grid of the numpy model, and the bounds,
materials and pose against the pump boom's own design space and cycle. The evaluation runs
interpreted (one baseline evaluation; a compiled 4-section library would cost minutes).
"""

from __future__ import annotations

import math
from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from mixopt.evaluation import structure as st
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.spec.problem import shipped_problem_path
from mixopt.studies.sizing_gp import SizingGP, SizingProblem, build_spec, cycle_poses, sizing_metrics


@pytest.fixture(scope="module")
def pump():
    mp = pytest.MonkeyPatch()
    mp.setenv("MIXOPT_CACHE_DIR", "/nonexistent-sizing-gp-pump")  # the spec needs no normalisation sample
    problem = load_problem(shipped_problem_path("pump_boom"), compiled=False)
    yield problem, build_spec(problem)
    mp.undo()


def test_spec_takes_the_pump_booms_segments_box_and_materials(pump):
    problem, spec = pump
    assert spec.n_seg == len(problem.base.segments) == 4
    assert spec.materials == problem.space.segment_materials[0] and len(spec.assignments) == 2**4
    assert spec.d_bounds_m == (problem.xl[1] / 1e3, problem.xu[1] / 1e3) != build_spec().d_bounds_m
    assert spec.points_xz.shape == (6, 2) and spec.mw.shape == (4, 4)
    prob = SizingProblem(spec)
    assert prob.n_var == 12 and prob.var_names[-1] == "material_3" and prob.n_constr == 5


def test_pose_is_a_sample_of_the_pump_booms_cycle(pump):
    """The worst pose is one of the cycle's samples: its pitch angles add up to the pump boom's
    tool pitch (-30 deg, not the mixing arm's -90) plus the pitch joints' kneading terms."""
    problem, spec = pump
    cfg = problem.evaluator.config
    poses = cycle_poses(cfg, 5)
    k = int(np.argmin(np.abs(poses - spec.pose_rad).sum(axis=1)))
    np.testing.assert_array_equal(poses[k], spec.pose_rad)
    knead = sum(math.radians(cfg.knead_amplitude_deg[j]) * math.sin(4 * math.pi * k / len(poses)
                                                                    + math.radians(cfg.knead_phase_deg[j]))
                for j in range(1, 5))
    assert spec.pose_rad[1:].sum() == pytest.approx(math.radians(cfg.tool_pitch_deg) + knead, abs=1e-12)


def test_compliance_is_the_unit_load_model_for_four_segments(pump):
    _, spec = pump
    rng = np.random.default_rng(5)
    (dl, dh), (tl, th) = spec.d_bounds_m, spec.t_bounds_m
    D, t, mats = rng.uniform(dl, dh, 4), rng.uniform(tl, th, 4), (0, 1, 1, 0)
    pts = [ca.DM([p[0], 0.0, p[1]]) for p in spec.points_xz]
    total = spec.fixed_compliance_m_per_n
    for s in range(4):
        A, I = math.pi * D[s] * t[s], math.pi * D[s] ** 3 * t[s] / 8
        C = np.array(ca.evalf(st.segment_compliance(pts[s + 1], pts[s + 2], pts[-1], spec.youngs[mats[s]],
                                                    spec.shear[mats[s]], A, I, 2 * I, spec.shear_coefficient)))
        total += C[2, 2]
    assert sizing_metrics(spec, D[None], t[None], mats)["compliance_m_per_n"][0] == pytest.approx(total, rel=1e-12)


def test_gp_on_the_pump_boom_matches_a_brute_force_grid(pump):
    """Segment 0 free, segments 1-3 fixed by equal bounds: the GP is never beaten by a 301 x 301
    grid of the numpy model, and the grid comes within its resolution."""
    _, spec = pump
    fixed_mm = [360.0, 8.0, 300.0, 7.0, 240.0, 6.0]
    b = [(spec.d_bounds_m, spec.t_bounds_m)] + [((d / 1e3, d / 1e3), (w / 1e3, w / 1e3))
                                                for d, w in zip(fixed_mm[::2], fixed_mm[1::2])]
    gp = SizingGP(spec, bounds=b)
    mats = (1, 0, 0, 1)
    k_max = gp.max_stiffness(mats)["stiffness_n_per_mm"]
    target = 0.9 * k_max
    r = gp.mass(mats, target)
    assert r is not None and r["verified"]
    (dl, dh), (tl, th) = spec.d_bounds_m, spec.t_bounds_m
    D0, t0 = np.meshgrid(np.linspace(dl * 1e3, dh * 1e3, 301), np.linspace(tl * 1e3, th * 1e3, 301))
    X = np.column_stack([D0.ravel(), t0.ravel()] + [np.full(D0.size, v) for v in fixed_mm])
    ev = SizingProblem(spec, materials=mats, target_n_per_mm=target).evaluate(X)
    assert ev.feasible.any()
    grid = float(np.where(ev.feasible, ev.objectives[:, 0], np.inf).min())
    assert r["tube_mass_kg"] <= grid * (1 + 1e-6) and grid <= r["tube_mass_kg"] * 1.01


def test_a_tilted_or_bent_arm_is_refused(pump):
    problem, _ = pump
    tilted = replace(problem.base, gravity_m_per_s2=(1.0, 0.0, -9.76))
    with pytest.raises(ValueError, match="planar and vertical"):
        build_spec(MixingArmProblem(base=tilted, spec=problem.spec, compiled=False))
    bent = replace(problem.base, turret_alpha_rad=math.radians(80.0))
    with pytest.raises(ValueError, match="alpha = 80"):
        build_spec(MixingArmProblem(base=bent, spec=problem.spec, compiled=False))
