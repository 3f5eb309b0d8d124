"""The complete arm format: drive data (armature), base transform, tool rotation, massless links.

The armature and the base placement are checked two ways: against the arm without them (M
changes by exactly ``diag(J_m G^2)``, nothing else moves) and against MuJoCo, an independent
engine that takes the armature as ``dof_armature`` and the base placement from our URDF.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import assert_rel_close, random_arm, random_rotation, random_state, random_wrench

from mixopt.spec import ArmSpec, Inertial, SpecError, dh_link, load_arm
from mixopt.spec.arm import Drive, rotation_from_rpy
from mixopt.spec.problem import default_problem_path
from mixopt.spec.urdf import urdf_omissions

RTOL_MJ = 1e-8  # as in test_mujoco_crosscheck: two double-precision engines, O(1e-15) apart
FLOOR = 1e-12
EPS_COND = 1e-15


def _with_drives(arm: ArmSpec, rng, *, friction: bool = False, base: bool = True) -> ArmSpec:
    """``arm`` with heavy-machinery drives (gear ratios 50-200, armature of the order of the
    link inertias), a random base placement and a random tool rotation."""
    links = []
    for l in arm.links:
        drive = Drive(float(rng.uniform(50, 200)), float(rng.uniform(1e-5, 5e-4)),
                      float(rng.uniform(0, 20)) if friction else 0.0, float(rng.uniform(0, 30)) if friction else 0.0,
                      label=f"{l.name}.drive")
        links.append(l.__class__(l.name, l.a_m, l.alpha_rad, l.d_m, l.theta_offset_rad, l.q_min_rad, l.q_max_rad,
                                 l.inertial, drive))
    kw = dict(tool_rotation=tuple(map(tuple, random_rotation(rng))))
    if base:
        kw |= dict(base_rotation=tuple(map(tuple, random_rotation(rng))),
                   base_position_m=tuple(rng.uniform(-1, 1, 3)))
    return arm.replace(links=tuple(links), **kw)


def _without_drives(arm: ArmSpec) -> ArmSpec:
    return arm.replace(links=tuple(l.__class__(l.name, l.a_m, l.alpha_rad, l.d_m, l.theta_offset_rad, l.q_min_rad,
                                               l.q_max_rad, l.inertial) for l in arm.links))


@pytest.mark.parametrize("n", [2, 4, 6])
def test_armature_adds_exactly_diag_jm_g2_and_nothing_else(n):
    rng = np.random.default_rng([151, n])
    arm = _with_drives(random_arm(rng, n), rng, base=False)
    bare = _without_drives(arm)
    armature = np.array([l.drive.rotor_inertia_kg_m2 * l.drive.gear_ratio**2 for l in arm.links])
    np.testing.assert_array_equal(arm.armature_kg_m2, armature)
    assert np.all(armature > 0.05)  # large enough to matter: heavy-machinery gear ratios
    dyn, ref = arm.dynamics(), bare.dynamics()
    for _ in range(3):
        q, qd, qdd = random_state(rng, n)
        M, M0 = dyn.M(q), ref.M(q)
        off = ~np.eye(n, dtype=bool)
        np.testing.assert_array_equal(M[off], M0[off])
        # the diagonal gains J_m G^2, to the rounding of one addition
        np.testing.assert_allclose(np.diag(M) - np.diag(M0), armature, rtol=0, atol=4 * np.finfo(float).eps * np.abs(M).max())
        # the rotor changes the inertia torque only: C and G are the arm's own
        np.testing.assert_array_equal(dyn.C(q, qd), ref.C(q, qd))
        np.testing.assert_array_equal(dyn.G(q), ref.G(q))
        tau = dyn.inverse_dynamics(q, qd, qdd)
        assert_rel_close(tau - ref.inverse_dynamics(q, qd, qdd), armature * qdd, 1e-10, FLOOR, "armature torque")
        assert_rel_close(dyn.inverse_dynamics_lagrange(q, qd, qdd), tau, 1e-10, FLOOR, "Lagrange vs RNEA")
        assert_rel_close(dyn.forward_dynamics(q, qd, tau), qdd, 1e-9, FLOOR, "forward dynamics")


def test_armature_compiled_and_interpreted_agree():
    rng = np.random.default_rng(152)
    arm = _with_drives(random_arm(rng, 4), rng)
    comp, interp = arm.dynamics(compiled=True), arm.dynamics(compiled=False)
    q, qd, qdd = (rng.uniform(-2, 2, (4, 5)) for _ in range(3))
    w = rng.uniform(-100, 100, (6, 5))
    for name, args in [("M", (q,)), ("C", (q, qd)), ("G", (q,)), ("inverse_dynamics", (q, qd, qdd, w)),
                       ("forward_dynamics", (q, qd, qdd, w)), ("forward_kinematics", (q,)), ("jacobian", (q,))]:
        np.testing.assert_allclose(getattr(comp, name)(*args), getattr(interp, name)(*args), rtol=1e-12, atol=1e-12,
                                   err_msg=name)


def test_base_transform_moves_the_world_quantities_only():
    """A base rotation turns gravity into frame 0; placing the arm's base and gravity together
    must give the same joint torques as the unplaced arm."""
    rng = np.random.default_rng(153)
    arm = random_arm(rng, 4, random_gravity=False)
    R = random_rotation(rng)
    placed = arm.replace(base_rotation=tuple(map(tuple, R)), base_position_m=(0.3, -0.2, 1.0),
                         gravity_m_per_s2=tuple(R @ np.array(arm.gravity_m_per_s2)))
    d0, d1 = arm.dynamics(), placed.dynamics()
    q, qd, qdd = random_state(rng, 4)
    w = random_wrench(rng)
    w_world = np.concatenate([R @ w[:3], R @ w[3:]])
    assert_rel_close(d1.inverse_dynamics(q, qd, qdd, w_world), d0.inverse_dynamics(q, qd, qdd, w), 1e-12, FLOOR, "tau")
    T = d1.forward_kinematics(q)
    np.testing.assert_allclose(T, placed.base_transform @ d0.forward_kinematics(q), atol=1e-12)
    # and the check can fail: the same arm with gravity left in the world frame differs
    unrotated = arm.replace(base_rotation=tuple(map(tuple, R)))
    assert np.abs(unrotated.dynamics().G(q) - d0.G(q)).max() > 1e-3


# ------------------------------------------------------------------------------ MuJoCo
mujoco = pytest.importorskip("mujoco")
MJ_BLOCK = '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false"/></mujoco>'


def _mujoco(arm):
    urdf = arm.to_urdf()
    start = urdf.index("<robot")
    end = urdf.index(">", start) + 1
    m = mujoco.MjModel.from_xml_string(urdf[:end] + "\n  " + MJ_BLOCK + urdf[end:])
    m.opt.gravity[:] = arm.gravity_m_per_s2
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return m


@pytest.mark.parametrize("n, seed", [(3, 0), (5, 1), (6, 2)])
def test_armature_base_and_tool_frames_match_mujoco(n, seed):
    rng = np.random.default_rng([154, n, seed])
    arm = _with_drives(random_arm(rng, n, random_gravity=True), rng, friction=True)
    m = _mujoco(arm)
    # the URDF carries the friction (as <dynamics>) but not the armature: it says so
    np.testing.assert_allclose(m.dof_damping, [l.drive.viscous_friction_nm_s_per_rad for l in arm.links], rtol=1e-15)
    np.testing.assert_allclose(m.dof_frictionloss, [l.drive.coulomb_friction_nm for l in arm.links], rtol=1e-15)
    assert np.all(m.dof_armature == 0.0)
    assert any("armature" in s for s in urdf_omissions(arm)) and "armature" in arm.to_urdf().split("<robot")[0]
    # friction enters the energy model, not the rigid-body dynamics: compare without it
    m.dof_damping[:], m.dof_frictionloss[:] = 0.0, 0.0
    m.dof_armature[:] = arm.armature_kg_m2
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    dyn, d = arm.dynamics(), mujoco.MjData(m)
    for _ in range(3):
        q, qd, qdd = random_state(rng, n)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        M = np.zeros((n, n))
        mujoco.mj_fullM(m, d, M)
        assert_rel_close(dyn.M(q), M, RTOL_MJ, FLOOR, "M with armature")
        assert_rel_close(dyn.inverse_dynamics(q, qd, np.zeros(n)), d.qfrc_bias, RTOL_MJ, FLOOR, "bias, placed base")
        T = dyn.forward_kinematics(q)
        assert_rel_close(T[:3, 3], d.xpos[tool], RTOL_MJ, FLOOR, "tool position, world")
        assert_rel_close(T[:3, :3], d.xmat[tool].reshape(3, 3), RTOL_MJ, FLOOR, "tool orientation, world")
        jp, jr = np.zeros((3, n)), np.zeros((3, n))
        mujoco.mj_jac(m, d, jp, jr, d.xpos[tool].copy(), tool)
        assert_rel_close(dyn.jacobian(q), np.vstack([jp, jr]), RTOL_MJ, FLOOR, "jacobian, world")
        d.qacc[:] = qdd
        mujoco.mj_inverse(m, d)
        assert_rel_close(dyn.inverse_dynamics(q, qd, qdd), d.qfrc_inverse, RTOL_MJ, FLOOR, "inverse dynamics")
        # a world-frame tool wrench, through mj_applyFT at the tool point
        w = random_wrench(rng)
        jtw = np.zeros(n)
        mujoco.mj_applyFT(m, d, w[:3].copy(), w[3:].copy(), d.xpos[tool].copy(), tool, jtw)
        assert_rel_close(dyn.inverse_dynamics(q, qd, qdd, w), d.qfrc_inverse - jtw, RTOL_MJ, FLOOR, "with f_ext")
        # forward dynamics with armature: MuJoCo's qacc under our torques
        d.qfrc_applied[:] = dyn.inverse_dynamics(q, qd, qdd)
        mujoco.mj_forward(m, d)
        assert_rel_close(d.qacc, qdd, RTOL_MJ + EPS_COND * np.linalg.cond(M), FLOOR, "qacc with armature")
        d.qfrc_applied[:] = 0.0


# ------------------------------------------------------------------------------ files
ARM_TOML = """
name = "drive test"
base_position_m = [0.0, 0.0, 0.6]
base_rpy_deg = [0.0, 0.0, 90.0]
tool_offset_m = [0.1, 0.0, 0.0]
tool_rpy_deg = [0.0, 90.0, 0.0]

[[link]]
name = "slew"
alpha_deg = 90.0
d_m = 0.5
mass_kg = 30.0
com_m = [0.0, -0.2, 0.0]
inertia_kg_m2 = {ixx = 1.0, iyy = 0.8, izz = 1.0, ixy = 0.05}
[link.drive]
gear_ratio = 150.0
rotor_inertia_kg_m2 = 2e-4
viscous_friction_nm_s_per_rad = 5.0
coulomb_friction_nm = 20.0

[[link]]
name = "offset"
a_m = 0.2
mass_kg = 0.0

[[link]]
name = "boom"
a_m = 1.2
mass_kg = 20.0
com_m = [-0.6, 0.0, 0.0]
inertia_kg_m2 = [[0.1, 0, 0], [0, 2.4, 0], [0, 0, 2.4]]
"""


def test_arm_file_with_drives_base_tool_and_massless_link(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(ARM_TOML)
    arm = load_arm(path)
    slew, offset, boom = arm.links
    assert slew.drive == Drive(150.0, 2e-4, 5.0, 20.0, label="slew.drive")
    assert slew.drive.armature_kg_m2 == pytest.approx(4.5, rel=1e-15)
    assert slew.inertial.inertia_kg_m2 == ((1.0, 0.05, 0.0), (0.05, 0.8, 0.0), (0.0, 0.0, 1.0))
    assert offset.inertial.mass_kg == 0.0 and offset.inertial.inertia_kg_m2 == ((0.0,) * 3,) * 3
    assert boom.drive.is_ideal
    np.testing.assert_allclose(arm.base_rotation, rotation_from_rpy(0, 0, math.pi / 2), atol=1e-15)
    np.testing.assert_allclose(arm.tool_rotation, rotation_from_rpy(0, math.pi / 2, 0), atol=1e-15)
    assert arm.base_position_m == (0.0, 0.0, 0.6)
    # the massless link is a pure frame: the dynamics run and M stays positive definite
    q = np.array([0.3, -0.4, 0.5])
    assert np.all(np.linalg.eigvalsh(arm.dynamics().M(q)) > 0)
    assert arm.dynamics().M(q)[0, 0] > 4.5  # the armature is in


@pytest.mark.parametrize("old, new, match", [
    ("ixy = 0.05}", "ixy = 0.05, Iyz = 0.1}", r"arm\.toml: slew\.inertia_kg_m2 .*unknown \['Iyz'\]"),
    ("inertia_kg_m2 = {ixx = 1.0, iyy = 0.8, izz = 1.0, ixy = 0.05}", "inertia_kg_m2 = [1.0, 0.8, 1.0, 0.05, 0, 0]",
     r"arm\.toml: slew\.inertia_kg_m2: a flat 6-vector with products of inertia is ambiguous"),
    ("mass_kg = 0.0", "mass_kg = 0.0\ninertia_kg_m2 = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]",
     r"arm\.toml: offset\.inertia_kg_m2 must be zero for a massless link"),
    ("mass_kg = 30.0", "mass_kg = -30.0", r"arm\.toml: slew\.mass_kg must be >= 0, got -30\.0"),
    ("gear_ratio = 150.0", "gear_ratio = 0.0", r"arm\.toml: slew\.drive\.gear_ratio must be > 0, got 0\.0"),
    ("rotor_inertia_kg_m2 = 2e-4", "rotor_inertia_kg_m2 = -2e-4",
     r"arm\.toml: slew\.drive\.rotor_inertia_kg_m2 must be >= 0, got -0\.0002"),
    ("coulomb_friction_nm = 20.0", "coulomb_nm = 20.0", r"arm\.toml: slew\.drive has unknown fields \['coulomb_nm'\]"),
    ("base_rpy_deg = [0.0, 0.0, 90.0]", "base_rpy_deg = [0.0, 0.0, 90.0]\nbase_rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]",
     r"arm\.toml: give 'base_rpy_deg' or 'base_rotation', not both"),
    ("tool_rpy_deg = [0.0, 90.0, 0.0]", "tool_rotation = [[1, 0, 0], [0, 1, 0], [0, 0, 2]]",
     r"arm\.toml: arm\.tool_rotation must be a rotation matrix"),
    ("base_position_m = [0.0, 0.0, 0.6]", "base_position_m = [0.0, 0.6]",
     r"arm\.toml: arm\.base_position_m must have shape \(3,\)"),
])
def test_bad_arm_file_names_file_field_and_value(tmp_path, old, new, match):
    assert old in ARM_TOML
    path = tmp_path / "arm.toml"
    path.write_text(ARM_TOML.replace(old, new))
    with pytest.raises(SpecError, match=match):
        load_arm(path)


def test_massless_links_in_code():
    none = Inertial(0.0, (0, 0, 0), np.zeros((3, 3)), "wrist_offset")
    point = Inertial(3.0, (0.1, 0, 0), np.zeros((3, 3)), "point_mass")  # semi-definite: a point mass
    lumped = Inertial.combine([(0.0, np.zeros(3), np.zeros((3, 3)))], label="empty")
    assert lumped.mass_kg == 0.0
    arm = ArmSpec("m", (dh_link("a", a_m=0.5, inertial=point), dh_link("b", a_m=0.3, inertial=none)))
    assert arm.total_mass_kg == 3.0
    q = np.array([0.2, 0.7])
    M = arm.dynamics().M(q)
    assert M[1, 1] == 0.0  # nothing moves with joint b: M is singular, as it must be


# ------------------------------------------------------------------------------ tube-level arms
def _mixing_arm_text(old: str = "", new: str = "") -> str:
    text = (default_problem_path().parent / "reference_arm.toml").read_text()
    assert old in text
    return text.replace(old, new, 1)


def test_tube_level_arm_takes_joint_friction_and_line_mass(tmp_path):
    text = _mixing_arm_text('actuator_mass_kg = 84.4', 'actuator_mass_kg = 84.4\nviscous_friction_nm_s_per_rad = 50.0\n'
                                                       'coulomb_friction_nm = 120.0')
    head, _, segments = text.partition("[[segment]]")
    text = head + "[[segment]]" + segments.replace('material = "Q345"\n', 'material = "Q345"\nline_mass_kg_per_m = 10.0\n')
    path = tmp_path / "arm.toml"
    path.write_text(text)
    arm = load_arm(path)
    spec = arm.structure
    assert (spec.joints[0].viscous_friction_nm_s_per_rad, spec.joints[0].coulomb_friction_nm) == (50.0, 120.0)
    assert arm.links[0].drive.coulomb_friction_nm == 120.0  # the rigid-body arm carries it (and URDF writes it)
    assert 'friction="120"' in arm.to_urdf()
    seg = spec.segments[0]
    assert seg.line_mass_kg_per_m == 10.0 and seg.line_mass_kg == pytest.approx(10.0 * seg.length_m, rel=1e-15)
    bare = tmp_path / "bare.toml"
    bare.write_text(_mixing_arm_text())
    assert arm.total_mass_kg - load_arm(bare).total_mass_kg == pytest.approx(
        sum(s.line_mass_kg for s in spec.segments), rel=1e-12)


@pytest.mark.parametrize("old, new, match", [
    ('actuator_mass_kg = 84.4', 'actuator_mass_kg = 84.4\ncoulomb_friction_nm = -1.0',
     r"arm\.toml: slew\.coulomb_friction_nm must be >= 0, got -1\.0"),
    ('length_mm = 1300', 'length_mm = 1300\nline_mass_kg_per_m = -3.0',
     r"arm\.toml: boom\.line_mass_kg_per_m must be >= 0, got -3\.0"),
])
def test_bad_tube_level_arm_names_file_and_field(tmp_path, old, new, match):
    path = tmp_path / "arm.toml"
    path.write_text(_mixing_arm_text(old, new))
    with pytest.raises(SpecError, match=match):
        load_arm(path)
