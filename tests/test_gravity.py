"""The evaluation honours the base arm's gravity vector and the turret joint's D-H row.

Gravity's unit direction and the turret row are structure of the evaluation graph
(:class:`mixopt.evaluation.mechanics.Layout`); the default's bit-for-bit outputs are pinned by
``tests/test_problem_file.py``. Nobody wrote the answers below: each test compares two
descriptions of one physical machine (a rotated problem), or a closed form of the geometry.

The graphs run interpreted on a short cycle (8 samples) and a 2 x 2 envelope: a compiled
library per layout would cost minutes, and the invariances hold at any sample count.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import replace
from importlib import resources

import casadi as ca
import numpy as np
import pytest

from mixopt.evaluation import mechanics as mech
from mixopt.evaluation import model
from mixopt.evaluation.config import default_config
from mixopt.evaluation.evaluator import Evaluator, layout_of
from mixopt.fitness.fitness import Normalisation
from mixopt.problem import MixingArmProblem
from mixopt.problem.normalisation import problem_data, problem_fingerprint
from mixopt.spec.arm import rotation_from_rpy
from mixopt.spec.checks import SpecError
from mixopt.spec.config import mixing_arm_from_dict, reference_mixing_arm

G = 9.81
CFG = default_config().replace(samples=8, envelope_load_points=2, envelope_angle_points=2)


def _rz(phi: float) -> np.ndarray:
    return rotation_from_rpy(0.0, 0.0, phi)


def _arm(gravity=(0.0, 0.0, -G), slew_offset=0.0, **turret):
    ref = reference_mixing_arm()
    joints = (replace(ref.joints[0], theta_offset_rad=slew_offset), *ref.joints[1:])
    return replace(ref, gravity_m_per_s2=tuple(float(v) for v in gravity), joints=joints, **turret)


def _ev(arm, config=CFG) -> Evaluator:
    return Evaluator(config, arm, compiled=False)


def _designs(ev: Evaluator) -> np.ndarray:
    """The baseline and two designs off it (longer, thinner; shorter, thicker)."""
    x = ev.design_vector(ev.base)
    d1, d2 = x.copy(), x.copy()
    d1[[0, 3, 6]] *= 1.15
    d1[[2, 5, 8]] *= 0.8
    d2[[1, 4, 7]] *= 1.1
    d2[9] *= 0.7  # the slew sweep
    return np.array([x, d1, d2])


def test_default_layout_is_vertical_gravity_and_the_straight_turret():
    layout = layout_of(reference_mixing_arm())
    assert layout == mech.DEFAULT_LAYOUT
    assert layout.gravity_direction == (0.0, 0.0, -1.0) and layout.up == (0.0, 0.0, 1.0)


def test_rotating_gravity_with_the_slew_zero_leaves_every_metric():
    """Tilted gravity ``g`` with the slew's zero at 0, and ``Rz(phi) g`` with the slew's zero at
    ``phi``: the second machine is the first turned about the slew axis, so every metric
    (torques, stresses, stiffness along gravity, reach, tip height, f1, energy) is the same."""
    g = rotation_from_rpy(math.radians(12.0), math.radians(-25.0), 0.0) @ np.array([0.0, 0.0, -G])
    phi = math.radians(40.0)
    a, b = _ev(_arm(g)), _ev(_arm(_rz(phi) @ g, slew_offset=phi))
    assert a.layout.gravity_direction[0] != 0.0 and a.layout.gravity_direction[1] != 0.0  # tilted both ways
    X = _designs(a)
    ma, ga = a.evaluate(X)
    mb, gb = b.evaluate(X)
    assert np.all(np.isfinite(ma))
    np.testing.assert_allclose(mb, ma, rtol=1e-12, atol=0)
    np.testing.assert_allclose(gb, ga, rtol=1e-12, atol=0)
    # and the tilt is not a no-op: the vertical machine gives other numbers
    mv, _ = _ev(_arm()).evaluate(X)
    assert np.max(np.abs(mv - ma) / (np.abs(ma) + 1e-9)) > 1e-3


def test_gravity_tilted_in_the_arm_plane_is_the_boom_raised_by_the_tilt():
    """With the slew still (joint range 0) the arm moves in the x-z plane about pitch axes
    along ``-y``. Gravity turned by ``beta`` about ``-y`` the other way (``Ry(beta) g``) is the
    vertical machine with the boom raised by ``beta`` (and the tool pitch with it): the pitch
    torques and the segments' stresses are those of the raised vertical machine, while the
    slew axis, which the tilt does not turn with the arm, sees other loads."""
    beta = math.radians(20.0)
    tilted = _ev(_arm(rotation_from_rpy(0.0, beta, 0.0) @ np.array([0.0, 0.0, -G])))
    raised = _ev(_arm(), CFG.replace(tool_pitch_deg=CFG.tool_pitch_deg + math.degrees(beta)))
    x = tilted.design_vector(tilted.base)
    x[9] = 0.0  # no slew sweep: the arm stays in its plane
    rated = tilted.size_drives(x)  # the same drives (so the same actuator masses) for both
    cond = tilted.default_condition()
    m_t, _ = tilted.evaluate_conditions(x, cond, rated=rated)
    m_r, _ = raised.evaluate_conditions(x, cond + np.array([0.0, 0.0, beta]), rated=rated)
    names = tilted.metric_names
    same = [k for k in names if k.startswith("peak_torque_nm_") and not k.endswith("_0")]
    same += [f"peak_stress_mpa_{t}" for t in range(1, tilted.n_seg + 1)] + ["strength_margin_mpa", "useful_work_j"]
    idx = [names.index(k) for k in same]
    np.testing.assert_allclose(m_t[0, idx], m_r[0, idx], rtol=1e-12)
    turret = names.index("peak_stress_mpa_0")
    assert abs(m_t[0, turret] / m_r[0, turret] - 1) > 1e-3  # the turret is not turned with the arm
    # the boom raised without the tilt is another machine: the comparison can fail
    m_v, _ = raised.evaluate_conditions(x, cond, rated=rated)
    assert np.max(np.abs(m_v[0, idx] / m_t[0, idx] - 1)) > 1e-3


def test_tip_height_is_measured_along_minus_gravity():
    """Gravity reversed (``+z``): the tool hangs "up", and its height along ``-g`` flips sign;
    the reach (from the slew axis, the machine's own frame) does not change."""
    up, down = _ev(_arm()), _ev(_arm((0.0, 0.0, G)))
    assert down.layout.up == (0.0, 0.0, -1.0)
    x = up.design_vector(up.base)
    rated = up.size_drives(x)
    mu, _ = up.evaluate_conditions(x, up.default_condition(), rated=rated)
    md, _ = down.evaluate_conditions(x, up.default_condition(), rated=rated)
    h, r = up.metric_names.index("tip_height_m"), up.metric_names.index("reach_m")
    assert md[0, h] == -mu[0, h] and md[0, r] == mu[0, r] and mu[0, h] != 0.0


def test_zero_gravity_is_refused_naming_the_field():
    with pytest.raises(ValueError, match=r"gravity_m_per_s2 must be a finite, non-zero .*got \(0.0, 0.0, 0.0\)"):
        _ev(_arm((0.0, 0.0, 0.0)))
    layout_of(_arm((0.0, 1e-300, 0.0)))  # tiny is a direction still: the check is on zero, not size


def test_nan_gravity_is_refused_naming_the_field():
    with pytest.raises(SpecError, match=r"gravity_m_per_s2\[1\] must be finite, got nan"):
        _arm((0.0, math.nan, -G))
    with pytest.raises(ValueError, match="gravity_m_per_s2"):
        layout_of(replace(reference_mixing_arm(), gravity_m_per_s2=(0.0, 0.0, 0.0)))


# -- the turret's D-H row ------------------------------------------------------------------------
def test_the_turret_row_comes_from_the_arm():
    arm = _arm(slew_offset=0.3, turret_a_m=0.25, turret_alpha_rad=math.radians(80.0))
    layout = layout_of(arm)
    assert (layout.turret_a_m, layout.turret_alpha_rad, layout.turret_theta_offset_rad) == \
        (0.25, math.radians(80.0), 0.3)
    row = arm.to_arm().links[0]
    assert (row.a_m, row.alpha_rad, row.d_m, row.theta_offset_rad) == (0.25, math.radians(80.0), 0.9, 0.3)


@pytest.mark.parametrize("a, alpha_deg", [(0.0, 90.0), (0.25, 90.0), (0.2, 70.0)])
def test_turret_centre_sits_on_the_slew_axis_in_both_paths(a, alpha_deg):
    """The turret tube's centre, carried to the base by the turret's D-H transform, is on the
    slew axis at half height, in the rigid-body arm (numpy) and in the evaluation graph's
    link 1 (CasADi), which also agree on its mass and inertia."""
    arm = _arm(turret_a_m=a, turret_alpha_rad=math.radians(alpha_deg))
    ev = _ev(arm)
    alpha, d = math.radians(alpha_deg), arm.turret.length_m
    R = np.array([[1, 0, 0], [0, math.cos(alpha), -math.sin(alpha)], [0, math.sin(alpha), math.cos(alpha)]])
    o1 = np.array([a, 0.0, d])
    tube = arm.turret
    # the numpy path: the turret part alone (the lumped link also holds the shoulder drive, at o_1)
    link = arm.to_arm().links[0].inertial
    m_act = arm.joints[1].actuator_mass_kg
    com_tube = np.array(link.com_m) * link.mass_kg / tube.mass_kg  # the drive sits at the origin
    np.testing.assert_allclose(o1 + R @ com_tube, [0.0, 0.0, d / 2], atol=1e-12)
    # the graph's link 1 (tube + drive) equals the numpy one
    X = dict(zip(ev.design_names, ev.design_vector(arm)))
    K = dict(zip(model.constant_names(ev.n_seg), ev.constants))
    tbs = mech.tubes(X, K, ev.n_seg, ev.layout)
    mass, com, inertia = mech.link_inertial(0, tbs, m_act, K)
    assert float(ca.evalf(mass)) == pytest.approx(link.mass_kg, rel=1e-14)
    np.testing.assert_allclose(np.array(ca.evalf(com)).ravel(), link.com_m, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(np.array(ca.evalf(inertia)), link.inertia_kg_m2, rtol=1e-12, atol=1e-12)


def test_turret_bracket_moves_the_arm_out_by_its_length():
    """A bracket ``a`` on the turret top carries the whole arm radially out by ``a``: with the
    slew still, the reach grows by exactly ``a``, the tip height and the pitch torques do not
    change (uniform gravity, a translation), and the turret's root sees the longer lever."""
    a = 0.3
    plain, bracket = _ev(_arm()), _ev(_arm(turret_a_m=a))
    x = plain.design_vector(plain.base)
    x[9] = 0.0
    rated = plain.size_drives(x)
    cond = plain.default_condition()
    mp, _ = plain.evaluate_conditions(x, cond, rated=rated)
    mb, _ = bracket.evaluate_conditions(x, cond, rated=rated)
    k = {n: i for i, n in enumerate(plain.metric_names)}
    assert mb[0, k["reach_m"]] == pytest.approx(mp[0, k["reach_m"]] + a, rel=1e-13)
    assert mb[0, k["tip_height_m"]] == pytest.approx(mp[0, k["tip_height_m"]], rel=1e-13)
    for j in range(1, plain.n_seg + 1):
        assert mb[0, k[f"peak_torque_nm_{j}"]] == pytest.approx(mp[0, k[f"peak_torque_nm_{j}"]], rel=1e-12)
    assert mb[0, k["peak_stress_mpa_0"]] > 1.01 * mp[0, k["peak_stress_mpa_0"]]


def test_the_turret_row_loads_from_the_arm_file(tmp_path):
    text = resources.files("mixopt.spec.data").joinpath("reference_arm.toml").read_text()
    bent = text.replace("height_mm = 900", "height_mm = 900\na_mm = 250\nalpha_deg = 80")
    arm = mixing_arm_from_dict(tomllib.loads(bent), source="bent.toml")
    assert (arm.turret_a_m, arm.turret_alpha_rad) == (0.25, math.radians(80.0))
    plain = mixing_arm_from_dict(tomllib.loads(text), source="plain.toml")
    assert (plain.turret_a_m, plain.turret_alpha_rad) == (0.0, math.pi / 2)  # the defaults: the old row, exactly
    with pytest.raises(SpecError, match=r"bad.toml.*turret.alpha_deg must be a number, got 'x'"):
        mixing_arm_from_dict(tomllib.loads(text.replace("height_mm = 900", 'height_mm = 900\nalpha_deg = "x"')),
                             source="bad.toml")


def test_the_turret_row_keys_the_normalisation_sample():
    """Two problems that differ only in the turret row must not share a cached sample, and the
    default's key stays what the stored sample was made under."""
    norm = Normalisation(np.zeros(4), np.ones(4), np.zeros(4), np.ones(4), {})  # given: nothing is sampled here
    default = MixingArmProblem(compiled=False, normalisation=norm)
    plain = MixingArmProblem(base=_arm(), compiled=False, normalisation=norm)
    bracket = MixingArmProblem(base=_arm(turret_a_m=0.25), compiled=False, normalisation=norm)
    bent = MixingArmProblem(base=_arm(turret_alpha_rad=math.radians(80.0)), compiled=False, normalisation=norm)
    keys = [problem_fingerprint(p) for p in (default, plain, bracket, bent)]
    assert keys[0] == keys[1] and len(set(keys[1:])) == 3
    assert "turret_row" not in problem_data(default)["arm"]


def test_the_actuator_density_reaches_the_evaluation_and_keys_the_sample():
    """The arm's actuator density is the evaluation's (not a constant of the code): it moves the
    drives' rotational inertia, hence the inertial torques, and keys the normalisation sample."""
    norm = Normalisation(np.zeros(4), np.ones(4), np.zeros(4), np.ones(4), {})
    plain = MixingArmProblem(base=_arm(), compiled=False, normalisation=norm)
    dense = MixingArmProblem(base=_arm(actuator_density_kg_per_m3=8000.0), compiled=False, normalisation=norm)
    names = model.constant_names(plain.evaluator.n_seg)
    i = names.index("actuator_density_kg_per_m3")
    assert plain.evaluator.constants[i] == 3000.0 and dense.evaluator.constants[i] == 8000.0
    ev_p, ev_d = _ev(_arm()), _ev(_arm(actuator_density_kg_per_m3=8000.0))
    x = _designs(ev_p)
    m_p, m_d = ev_p.evaluate(x)[0], ev_d.evaluate(x)[0]
    torque = [k for k, n in enumerate(ev_p.metric_names) if n.startswith("peak_torque_nm_")]
    # each drive sits at the end of the link below it: its inertia is in the torque of every joint
    # under it, and not in the last joint's (beyond which only the head is)
    assert np.all(m_p[:, torque[:-1]] != m_d[:, torque[:-1]])
    np.testing.assert_array_equal(m_p[:, torque[-1]], m_d[:, torque[-1]])
    np.testing.assert_array_equal(m_p[:, ev_p.metric_names.index("tube_mass_kg")],
                                  m_d[:, ev_p.metric_names.index("tube_mass_kg")])
    assert problem_fingerprint(plain) != problem_fingerprint(dense)
    assert "actuator_density_kg_per_m3" not in problem_data(plain)["arm"]
