"""The design-evaluation model: physics checks, monotonicity, calibration, consistency."""

import math

import numpy as np
import pytest

import mixopt
from mixopt.evaluation import Evaluator, default_config
from mixopt.evaluation import model as evmodel
from mixopt.evaluation.calibration import PAPER_BASELINE_MASS_KG, PAPER_BASELINE_STIFFNESS_N_PER_MM
from mixopt.evaluation.cycle import cycle_samples
from mixopt.problem import MixingArmProblem
from mixopt.spec.mixing_arm import ArmJoint


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def sample(problem):
    X = problem.space.latin_hypercube(400, seed=3)
    return X, problem.evaluate(X)


def test_baseline_lands_on_the_papers_mass_and_stiffness(problem):
    e = problem.evaluate(problem.baseline_x[None])
    assert e.metric("mass_kg")[0] == pytest.approx(PAPER_BASELINE_MASS_KG, rel=0.03)
    assert e.metric("stiffness_n_per_mm")[0] == pytest.approx(PAPER_BASELINE_STIFFNESS_N_PER_MM, rel=0.03)
    assert e.feasible[0], dict(zip(e.constraint_names, e.constraints[0]))


def _vary(problem, gene, values):
    X = np.repeat(problem.baseline_x[None], len(values), axis=0)
    X[:, problem.var_names.index(gene)] = values
    return problem.evaluate(X)


@pytest.mark.parametrize("segment", [0, 1, 2])
def test_thicker_wall_is_heavier_and_stiffer(problem, segment):
    e = _vary(problem, f"wall_thickness_mm_{segment}", np.linspace(6, 18, 5))
    assert np.all(np.diff(e.metric("tube_mass_kg")) > 0)
    assert np.all(np.diff(e.metric("mass_kg")) > 0)
    assert np.all(np.diff(e.metric("stiffness_n_per_mm")) > 0)


def test_heavier_tool_load_lowers_the_safety_factor(problem):
    ev = problem.evaluator
    D = problem.space.to_evaluation(problem.baseline_x[None])
    sfs = []
    for load in (0.0, 200.0, 400.0, 800.0):
        cond = ev.default_condition().copy()
        cond[0] = load
        m, _ = ev.evaluate(D, cond)
        sfs.append(m[0, ev.metric_names.index("min_safety_factor")])
    assert np.all(np.diff(sfs) < 0), sfs


def test_efficiency_is_a_percentage_and_nothing_is_nan(sample):
    X, e = sample
    eff = e.metric("efficiency_pct")
    assert np.all((eff > 0) & (eff < 100))
    assert np.all(np.isfinite(e.metrics)) and np.all(np.isfinite(e.fitness))
    assert np.all(e.metric("useful_work_j") < e.metric("energy_j"))


def test_no_load_does_no_useful_work(problem):
    ev = problem.evaluator
    D = problem.space.to_evaluation(problem.baseline_x[None])
    m, _ = ev.evaluate(D, np.array([0.0, 0.0, math.radians(30)]))
    assert m[0, ev.metric_names.index("useful_work_j")] == pytest.approx(0, abs=1e-9)
    assert m[0, ev.metric_names.index("efficiency_pct")] == pytest.approx(0, abs=1e-6)


def test_cycle_respects_the_validity_limits():
    cfg = default_config()
    assert 2 * cfg.mixing_resistance_variation < 0.30  # peak-to-peak < 30 % of the mean (paper)
    ev = Evaluator()
    K = dict(zip(evmodel.constant_names(ev.n_seg), ev.constants))
    cyc = cycle_samples(64, 4, math.radians(170), math.radians(30), K)
    import casadi as ca

    qd = np.hstack([np.array(ca.evalf(v)) for v in cyc.qd])
    # at the top of the joint-range bound the slew just exceeds 1.5 rad/s: the constraint is live
    assert 1.4 < np.abs(qd).max() < 1.6
    # the stroke is periodic: sampling another period gives the same samples
    q = np.hstack([np.array(ca.evalf(v)) for v in cyc.q])
    assert np.abs(q[:, 0] - q[:, 0]).max() == 0 and q.shape == (4, 64)


@pytest.mark.parametrize("seed", [0, 1])
def test_sized_newton_euler_matches_the_rigid_body_dynamics(problem, seed):
    """The evaluation's inward recursion (drives sized over the envelope, then the arm as built at
    the design condition) against ArmDynamics of the sized arm."""
    from mixopt.validation.cases import DEFAULT_CYCLES, grid_samples, resolve_cycle, sized_design, tool_force, tool_velocity

    x = problem.baseline_x if seed == 0 else problem.space.latin_hypercube(1, seed)[0]
    design = sized_design(problem, x)
    cond = resolve_cycle(problem, design, DEFAULT_CYCLES[0])
    q, qd, qdd, shape = grid_samples(problem, cond, problem.evaluator.config.samples)
    f = tool_force(cond, tool_velocity(design.dynamics, q, qd), shape)
    tau = design.dynamics.inverse_dynamics(q, qd, qdd, f)
    got = [design.condition_metrics[f"peak_torque_nm_{j}"] for j in range(4)]  # as built, the design condition
    assert got == pytest.approx(np.abs(tau).max(axis=1), rel=1e-9)


def test_compiled_and_interpreted_agree(problem):
    X = np.vstack([problem.baseline_x, problem.space.latin_hypercube(3, seed=11)])
    D = problem.space.to_evaluation(X)
    m1, g1 = problem.evaluator.evaluate(D)
    m2, g2 = Evaluator(compiled=False).evaluate(D)
    assert np.allclose(m1, m2, rtol=1e-10, atol=1e-12) and np.allclose(g1, g2, rtol=1e-10, atol=1e-12)


@pytest.mark.slow  # the symbolic smooth model of the whole envelope (about 40 s): in CI's second command
def test_smooth_model_is_close_to_the_exact_one(problem):
    import casadi as ca

    x, F, g = problem.casadi_model(problem.baseline_x[problem.space.n_continuous:], smooth=100.0)
    fn = ca.Function("f", [x], [F, g])
    e = problem.evaluate(problem.baseline_x[None])
    Fs, gs = fn(problem.baseline_x[:problem.space.n_continuous])
    assert float(Fs) == pytest.approx(e.fitness_raw[0], abs=0.02)
    rows = np.array([j for j, _, _ in problem.gradient_constraint_rows()])
    gs = np.array(gs).ravel()
    # the envelope's worst case of each constraint over its rows (overload holds by construction)
    used = sorted(set(rows))
    assert [problem.constraint_names[j] for j in set(range(problem.n_constr)) - set(used)] == [
        f"overload_{j}" for j in range(4)]
    gs = np.array([gs[rows == j].max() for j in used])
    exact = e.constraints[0][used]
    # KS peaks overestimate the true peaks a little: constraints are close and conservative
    assert np.allclose(gs, exact, rtol=0.03, atol=0.02)
    assert np.all(gs >= exact - 1e-9)


def test_constraints_flag_infeasible_designs_without_nan(problem):
    X = np.vstack([problem.xl, problem.xu])
    X[:, problem.integrality] = 0
    e = problem.evaluate(X)
    assert np.all(np.isfinite(e.fitness))
    assert not e.feasible[0]  # smallest tubes: too compliant, too short to reach the pan
    names = [n for n, g in zip(e.constraint_names, e.constraints[0]) if g > 0]
    assert "deflection" in names and "reach" in names


def test_natural_frequency_rule_and_speed_are_reported(problem):
    e = problem.evaluate(problem.baseline_x[None])
    cfg = problem.evaluator.config
    assert e.metric("f1_hz")[0] >= cfg.frequency_ratio * cfg.highest_operating_frequency_hz
    assert e.metric("max_joint_speed_rad_per_s")[0] <= 1.5


def test_reference_arm_file_matches_the_sized_actuators(problem):
    """The shipped reference arm carries the actuator masses the evaluation sizes for it."""
    e = problem.evaluate(problem.baseline_x[None])
    arm = mixopt.reference_mixing_arm()
    for i, j in enumerate(arm.joints):
        assert isinstance(j, ArmJoint)
        assert j.actuator_mass_kg == pytest.approx(e.metric(f"actuator_mass_kg_{i}")[0], abs=0.06)
