"""The model-validation study (mixopt.validation): its checks must pass on our model and
fail when the model drifts, and its counting and fitting tools must give textbook answers."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from mixopt.problem import MixingArmProblem
from mixopt.spec.arm import Inertial
from mixopt.validation import calibration as vcal
from mixopt.validation import cases as V
from mixopt.validation import fatigue as vfat
from mixopt.validation import loads as vld
from mixopt.validation import multibody as vmb
from mixopt.validation import structure as vst

pytest.importorskip("mujoco")
pytest.importorskip("Pynite")
pytest.importorskip("rainflow")


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def baseline(problem):
    return V.sized_design(problem, problem.baseline_x, "baseline")


def _with_link_mass_scaled(arm, link: int, factor: float):
    links = list(arm.links)
    i = links[link].inertial
    links[link] = replace(links[link], inertial=Inertial(i.mass_kg * factor, i.com_m, i.inertia_kg_m2, i.label))
    return replace(arm, links=tuple(links))


# -- shared machinery ---------------------------------------------------------------------------
def test_cycle_trajectory_is_the_evaluation_cycle_at_any_time(problem, baseline):
    """The Fourier interpolant reproduces cycle.py's exact samples (and derivatives) on another grid."""
    for cycle in (V.DEFAULT_CYCLES[0], V.DEFAULT_CYCLES[3]):
        cond = V.resolve_cycle(problem, baseline, cycle)
        exact = V.grid_samples(problem, cond, 37)
        got = V.CycleTrajectory.from_cycle(problem, cond).at(np.arange(37) * cond.period_s / 37)
        for a, b in zip(got, exact):
            assert np.allclose(a, b, rtol=0, atol=1e-12)


def test_internal_wrenches_reproduce_the_evaluation(problem, baseline):
    """Torques equal the rigid-body inverse dynamics; root stresses and energy equal the evaluation's."""
    cfg = problem.evaluator.config
    cond = V.resolve_cycle(problem, baseline, V.DEFAULT_CYCLES[0])
    q, qd, qdd, shape = V.grid_samples(problem, cond, cfg.samples)
    f = V.tool_force(cond, V.tool_velocity(baseline.dynamics, q, qd), shape)
    w = vld.internal_wrenches(baseline.arm, q, qd, qdd, f)
    tau = baseline.dynamics.inverse_dynamics(q, qd, qdd, f)
    assert np.allclose(w["tau"], tau, rtol=1e-12, atol=1e-9)
    assert np.max(np.abs(tau), axis=1) == pytest.approx(
        [baseline.condition_metrics[f"peak_torque_nm_{j}"] for j in range(4)], rel=1e-9)
    vm = vld.root_von_mises(baseline.mixing_arm, w).max(axis=1) / 1e6
    assert vm == pytest.approx([baseline.condition_metrics[f"peak_stress_mpa_{i}"] for i in range(4)], rel=1e-9)
    energy = V.design_model_energy(tau, qd, cond.period_s / cfg.samples, baseline.rated_torque_nm,
                                   V.cycle_constants(problem))
    assert energy == pytest.approx(baseline.condition_metrics["energy_j"], rel=1e-9)


def test_optimised_design_choice(problem, tmp_path):
    other = list(problem.space.latin_hypercube(1, 3)[0])
    doc = {"runs": [{"method": "ga", "fitness": 0.5, "feasible": True, "x": list(problem.baseline_x)},
                    {"method": "ga", "fitness": 0.7, "feasible": True, "x": other},
                    {"method": "pso", "fitness": 0.9, "feasible": True, "x": list(problem.baseline_x)}]}
    path = tmp_path / "compare.json"
    path.write_text(json.dumps(doc))
    x, src = V.optimised_x(problem, "auto", compare_path=path)
    assert np.array_equal(x, doc["runs"][1]["x"]) and "GA" in src
    x, src = V.optimised_x(problem, "lhs", compare_path=path, lhs_samples=50)
    assert problem.evaluate(x[None]).feasible[0] and "Latin hypercube" in src
    with pytest.raises(FileNotFoundError, match="compare"):
        V.optimised_x(problem, "compare", compare_path=tmp_path / "missing.json")
    with pytest.raises(ValueError, match="source must be"):
        V.optimised_x(problem, "best")


# -- 1a: the ideal MuJoCo model ------------------------------------------------------------------------
def test_mujoco_inverse_dynamics_agrees_and_catches_a_drift(problem, baseline):
    for cycle in (V.DEFAULT_CYCLES[0], V.DEFAULT_CYCLES[2]):
        r = vmb.ideal_torque_check(problem, baseline, cycle)
        assert r["passed"] and r["relative_error"] < vmb.IDEAL_RTOL, r
    drifted = _with_link_mass_scaled(baseline.arm, 2, 1.01).dynamics()
    r = vmb.ideal_torque_check(problem, baseline, V.DEFAULT_CYCLES[0], dynamics=drifted)
    assert not r["passed"] and r["relative_error"] > 10 * vmb.IDEAL_RTOL, r
    # and the other way round: an export that drifted from our model
    r = vmb.ideal_torque_check(problem, baseline, V.DEFAULT_CYCLES[0],
                               mujoco_arm=_with_link_mass_scaled(baseline.arm, 1, 0.99))
    assert not r["passed"], r


# -- 2: finite elements ---------------------------------------------------------------------------------
@pytest.mark.parametrize("length, diameter, wall, material", [(1.3, 0.23, 0.012, "Q345"), (3.0, 0.11, 0.004, "Al6061"),
                                                               (0.82, 0.245, 0.02, "CFRP")])
def test_fe_straight_tube_is_beam_theory(problem, length, diameter, wall, material):
    """A clamped tube with a tip load: Euler-Bernoulli is exact for PyNite's beam element."""
    m = problem.base.catalogue[material]
    r = vst.cantilever_check(length, diameter, wall, m.youngs_modulus_pa, m.shear_modulus_pa)
    assert r["relative_error"] < 1e-9 and r["torsion_relative_error"] < 1e-9, r
    # the Timoshenko term our model adds is the only difference, and it shrinks with slenderness
    assert 0 < r["shear_share"] < 0.2


def test_fe_frame_matches_the_analytic_compliance(problem, baseline):
    cfg = problem.evaluator.config
    wp = vst.worst_poses(problem, baseline)
    assert wp["stiffness_n_per_mm"] == pytest.approx(baseline.condition_metrics["stiffness_n_per_mm"], rel=1e-9)
    q = wp["q"][:, wp["vertical_sample"]]
    C_fe = vst.fe_compliance(baseline, q, cfg)
    C_eb = vst.analytic_compliance(baseline, q, cfg, shear=False)[0]
    assert np.linalg.norm(C_fe - C_eb) / np.linalg.norm(C_eb) < 1e-4
    # a softer joint in the FE model shows up (the check is not blind to the springs)
    halved = baseline.metrics["rated_torque_nm_1"] / 2
    soft = replace(baseline, metrics={**baseline.metrics, "rated_torque_nm_1": halved})
    assert vst.fe_compliance(soft, q, cfg)[2, 2] > 1.01 * C_fe[2, 2]


# -- 3: stability -----------------------------------------------------------------------------------------
def test_closed_loop_is_stable_and_a_negative_gain_is_caught(problem, baseline):
    kp, kd = vmb.controller_gains(problem, baseline, vmb.JointPD())
    g = vmb.stability_grid(problem, baseline, (0.0, 60.0, 120.0, 180.0), (0.0, 90.0), kp=kp, kd=kd)
    assert g["all_left_half_plane"] and g["max_real_part"] < 0
    q = V.nominal_pose(problem, math.radians(30))
    assert vmb.closed_loop_eigenvalues(baseline.arm, q, -kp, kd).real.max() > 0
    assert vmb.closed_loop_eigenvalues(baseline.arm, q, kp, -kd).real.max() > 0
    # the slew angle does not change the dynamics (gravity along the slew axis)
    a = np.sort_complex(vmb.closed_loop_eigenvalues(baseline.arm, V.nominal_pose(problem, 0.5, 0.0), kp, kd))
    b = np.sort_complex(vmb.closed_loop_eigenvalues(baseline.arm, V.nominal_pose(problem, 0.5, 1.3), kp, kd))
    assert np.allclose(a, b, rtol=1e-9, atol=1e-9)


# -- 5: calibration ---------------------------------------------------------------------------------------------
def test_calibration_recovers_the_perturbed_parameters(baseline):
    r = vcal.calibrate(baseline.arm, 30, seed=7)
    assert r["success"]
    s = r["setup"]
    # the three parallel pitch axes: two of their d offsets cannot be told apart from the third
    assert len(r["fixed_unidentifiable"]) == 2 and set(r["fixed_unidentifiable"]) <= {"d_2", "d_3", "d_4"}
    # pose error down to the measurement noise, identified parameters well inside the tolerances
    assert r["pose_error_before"]["position_rms_mm"] > 10 * r["pose_error_after"]["position_rms_mm"]
    assert r["pose_error_after"]["position_rms_mm"] < 1.5 * r["pose_error_true_parameters"]["position_rms_mm"]
    assert r["max_identified_length_error_mm"] < 0.15 * s["length_tolerance_m"] * 1e3
    assert r["max_identified_angle_error_deg"] < 0.1 * math.degrees(s["angle_tolerance_rad"])
    fitted = vcal.calibrate(baseline.arm, 30, seed=7, fit_base=True)
    assert {"d_1", "theta_offset_1"} <= set(fitted["fixed_unidentifiable"])


# -- 6: fatigue -------------------------------------------------------------------------------------------------------
def test_rainflow_and_damage_of_a_sine_are_textbook():
    periods, amp, mean = 5, 60.0, 40.0
    t = np.linspace(0, periods, 64 * periods, endpoint=False)
    cycles = vfat.rainflow_periodic(mean + amp * np.sin(2 * np.pi * t + 0.3))
    assert sum(c for _, _, c in cycles) == pytest.approx(periods)
    assert all(r == pytest.approx(2 * amp, rel=1e-3) and m == pytest.approx(mean, abs=0.1) for r, m, _ in cycles)
    ec3 = vfat.SN_CURVES["Q345"]["detail"]  # EN 1993-1-9 detail 71, m = 3, gamma_Mf = 1.15
    n_fail = 2e6 * (71.0 / (2 * amp * 1.15)) ** 3
    assert ec3.damage(cycles) == pytest.approx(periods / n_fail, rel=2e-3)
    assert ec3.endurance_range_mpa == pytest.approx(71.0 * 0.4 ** (1 / 3) / 1.15)
    # below the cut-off nothing counts; a tensile mean hurts parent material (Goodman)
    small = vfat.rainflow_periodic(5.0 * np.sin(2 * np.pi * t))
    assert ec3.damage(small) == 0.0
    parent = vfat.SN_CURVES["Q345"]["parent"]
    assert parent.cycles_to_failure(480.0, 100.0) < parent.cycles_to_failure(480.0, 0.0)
    al = vfat.SN_CURVES["Al6061"]["parent"]  # no endurance limit
    assert np.isfinite(al.cycles_to_failure(1.0))


def test_fatigue_assessment_of_the_baseline(problem, baseline):
    a = vfat.fatigue_assessment(problem, baseline, V.DEFAULT_CYCLES[0], samples=64)
    assert a["cycles_per_year"] == pytest.approx(8 * 3600 * 250 / 6)
    vm = [t["peak_von_mises_mpa"] for t in a["tubes"]]
    assert vm == pytest.approx([baseline.condition_metrics[f"peak_stress_mpa_{i}"] for i in range(4)], rel=0.05)
    assert all(t["max_range_mpa"] > 0 for t in a["tubes"])


# -- the command ------------------------------------------------------------------------------------------------------
def test_validate_quick_writes_its_outputs(tmp_path):
    from mixopt.commands.validate import main

    assert main(["--quick", "--out", str(tmp_path), "--optimised", "lhs"]) == 0
    doc = json.loads((tmp_path / "validation.json").read_text())
    md = (tmp_path / "validation.md").read_text()
    assert list(doc)[:4] == ["code_version", "machine", "settings", "quick"] and doc["quick"] is True  # the contract's header
    assert set(doc["claims"]) == {"C8", "C16", "C17", "C18"}
    for k, c in doc["claims"].items():
        assert c["verdict"] in ("reproduced", "partly reproduced", "not reproduced"), k
        assert k in md and c["verdict"] in md
    assert "not a physical test" in md and "independent" in md
    assert doc["ideal_check"]["all_passed"]
    ideal = [r for r in doc["multibody"]["runs"] if r["effects"] == "ideal"]
    assert ideal and all(r["torque_rmse_pct"]["overall"] < 0.5 for r in ideal)
    for name in ("tracking", "rmse", "energy", "convergence", "stability", "fe", "calibration", "fatigue"):
        assert (tmp_path / f"validation_{name}.png").stat().st_size > 10_000
