"""Cross-check against MuJoCo, an independent multibody engine, through our URDF export.

The loader is written here (not taken from ``mixopt.interop``) so the test depends only on
the URDF text: the MuJoCo compiler block keeps every body (``fusestatic="false"``) and the
inertias as written (``balanceinertia="false"``); constraints and contacts are disabled so
joint limits add no forces; armature and damping must be zero (checked).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import assert_rel_close, random_arm, random_inertia, random_state, random_wrench

import mixopt
from mixopt.spec import ArmSpec, Inertial, dh_link

mujoco = pytest.importorskip("mujoco")

# Two independent double-precision implementations of the same rigid-body model: they
# agree to ~1e-15 relative; 1e-8 catches any modelling or export error (which is O(1e-3)+).
RTOL_MJ = 1e-8
FLOOR = 1e-12  # absolute floor for vectors that happen to vanish (e.g. G with g || axes)
# MuJoCo's forward dynamics solves with M: round-off amplified by cond(M) on top.
EPS_COND = 1e-15

MJ_BLOCK = '<mujoco><compiler discardvisual="true" fusestatic="false" balanceinertia="false"/></mujoco>'
STATES_PER_ARM = 4
CASES = [(n, seed) for n in (2, 3, 4, 5, 6) for seed in range(3)]


def to_mujoco(arm):
    """MjModel of ``arm`` from its URDF with the compiler block as first child of <robot>."""
    urdf = arm.to_urdf()
    start = urdf.index("<robot")
    end = urdf.index(">", start) + 1
    m = mujoco.MjModel.from_xml_string(urdf[:end] + "\n  " + MJ_BLOCK + urdf[end:])
    m.opt.gravity[:] = arm.gravity_m_per_s2
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT) | int(mujoco.mjtDisableBit.mjDSBL_CONTACT)
    return m


def _arm(n, seed):
    return random_arm(np.random.default_rng([61, n, seed]), n, name=f"mj_{n}_{seed}")


def _check_model(m, arm):
    n = arm.n_joints
    assert m.nq == m.nv == n
    assert np.all(m.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    assert np.all(m.dof_armature == 0.0) and np.all(m.dof_damping == 0.0)
    assert np.all(m.dof_frictionloss == 0.0) and np.all(m.jnt_stiffness == 0.0)
    # bodies: world, base, one per link, tool; link masses in order, fixed bodies massless
    assert m.nbody == n + 3
    np.testing.assert_allclose(m.body_mass[2:2 + n], [l.inertial.mass_kg for l in arm.links], rtol=1e-15)
    assert m.body_mass[1] == 0.0 and m.body_mass[-1] == 0.0
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    assert tool == n + 2
    return tool


def _compare_states(arm, rng, n_states=STATES_PER_ARM):
    dyn = arm.dynamics()
    m = to_mujoco(arm)
    tool = _check_model(m, arm)
    d = mujoco.MjData(m)
    n = arm.n_joints
    for _ in range(n_states):
        q, qd, qdd = random_state(rng, n)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        M = np.zeros((n, n))
        mujoco.mj_fullM(m, d, M)
        assert_rel_close(dyn.M(q), M, RTOL_MJ, FLOOR, "M")
        assert_rel_close(dyn.C(q, qd) @ qd + dyn.G(q), d.qfrc_bias, RTOL_MJ, FLOOR, "C qd + G")
        assert_rel_close(dyn.inverse_dynamics(q, qd, np.zeros(n)), d.qfrc_bias, RTOL_MJ, FLOOR, "RNEA bias")
        T = dyn.forward_kinematics(q)
        assert_rel_close(T[:3, 3], d.xpos[tool], RTOL_MJ, FLOOR, "tool position")
        assert_rel_close(T[:3, :3], d.xmat[tool].reshape(3, 3), RTOL_MJ, FLOOR, "tool orientation")
        d.qacc[:] = qdd  # after mj_forward, which overwrote qacc
        mujoco.mj_inverse(m, d)
        assert_rel_close(dyn.inverse_dynamics(q, qd, qdd), d.qfrc_inverse, RTOL_MJ, FLOOR, "inverse dynamics")
        # tool Jacobian at the tool point (MuJoCo: translational, rotational, world frame)
        jp, jr = np.zeros((3, n)), np.zeros((3, n))
        mujoco.mj_jac(m, d, jp, jr, d.xpos[tool].copy(), tool)
        assert_rel_close(dyn.jacobian(q), np.vstack([jp, jr]), RTOL_MJ, FLOOR, "jacobian")


@pytest.mark.parametrize("n, seed", CASES)
def test_random_arm_matches_mujoco(n, seed):
    _compare_states(_arm(n, seed), np.random.default_rng([62, n, seed]))


def test_random_arm_with_tilted_gravity_matches_mujoco():
    rng = np.random.default_rng(63)
    for n in (3, 5):
        arm = random_arm(rng, n, random_gravity=True)
        assert arm.gravity_m_per_s2[2] != -9.81
        _compare_states(arm, rng, n_states=2)


def test_reference_arm_matches_mujoco():
    arm = mixopt.reference_arm()
    rng = np.random.default_rng(64)
    _compare_states(arm, rng, n_states=6)
    # and in its joint ranges (where the arm actually works)
    dyn, m = arm.dynamics(), to_mujoco(arm)
    d = mujoco.MjData(m)
    lo, hi = arm.joint_limits_rad.T
    for _ in range(4):
        q, qd, qdd = rng.uniform(lo, hi), rng.uniform(-1, 1, arm.n_joints), rng.uniform(-2, 2, arm.n_joints)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        assert_rel_close(dyn.inverse_dynamics(q, qd, qdd), d.qfrc_inverse, RTOL_MJ, FLOOR, "reference arm")


def _special_arm(alphas_deg, offsets_deg, seed):
    """An arm on the exact special angles (+-90, 180 deg): rpy gimbal lock in the URDF origins."""
    rng = np.random.default_rng(seed)
    links = []
    for i, (alpha, offset) in enumerate(zip(alphas_deg, offsets_deg)):
        mass = float(rng.uniform(1, 20))
        links.append(dh_link(f"s{i}", a_m=float(rng.uniform(-1, 1)), d_m=float(rng.uniform(-0.5, 0.5)),
                             alpha_deg=alpha, theta_offset_deg=offset,
                             inertial=Inertial(mass, tuple(rng.uniform(-0.4, 0.4, 3)),
                                               random_inertia(rng, mass), f"s{i}")))
    return ArmSpec("special", tuple(links), (0.0, 0.0, -9.81), tuple(rng.uniform(-0.3, 0.3, 3)))


@pytest.mark.parametrize("alphas, offsets", [
    ((90, 90, 90, -90), (0, 90, -90, 180)),
    ((-90, -90, 90, 180, 0), (90, -90, 90, 90, 180)),
    ((90, 0, -90), (-90, 180, 90)),
])
def test_special_angle_arm_matches_mujoco(alphas, offsets):
    arm = _special_arm(alphas, offsets, seed=len(alphas))
    _compare_states(arm, np.random.default_rng(66))


def _xfrc_at_body_com(d, body, point, wrench):
    """Express a wrench acting at ``point`` as MuJoCo's xfrc_applied, which acts at xipos."""
    f, moment = wrench[:3], wrench[3:]
    return np.concatenate([f, moment + np.cross(point - d.xipos[body], f)])


@pytest.mark.parametrize("n, size", [(2, 3), (3, 6), (4, 6), (5, 3), (6, 6)])
def test_external_wrench_matches_mujoco(n, size):
    """f_ext exerted by the environment on the tool point, in MuJoCo two ways:
    forward dynamics with xfrc_applied on the tool body, and mj_inverse minus mj_applyFT."""
    rng = np.random.default_rng([65, n, size])
    arm = _arm(n, 0)
    dyn, m = arm.dynamics(), to_mujoco(arm)
    tool = _check_model(m, arm)
    d = mujoco.MjData(m)
    for _ in range(3):
        q, qd, qdd = random_state(rng, n)
        w = random_wrench(rng, size)
        w6 = np.concatenate([w, np.zeros(6 - size)])
        tau = dyn.inverse_dynamics(q, qd, qdd, w)
        # forward: actuators tau plus the tool wrench must produce qdd
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_kinematics(m, d)
        p = d.xpos[tool].copy()
        d.xfrc_applied[:] = 0.0
        d.xfrc_applied[tool] = _xfrc_at_body_com(d, tool, p, w6)
        d.qfrc_applied[:] = tau
        mujoco.mj_forward(m, d)
        cond = np.linalg.cond(dyn.M(q))
        assert_rel_close(d.qacc, qdd, RTOL_MJ + EPS_COND * cond, FLOOR, "qacc under f_ext")
        # inverse: tau = (M qdd + bias) - J^T w with J^T w from mj_applyFT at the tool point
        d.xfrc_applied[:] = 0.0
        d.qfrc_applied[:] = 0.0
        mujoco.mj_forward(m, d)
        d.qacc[:] = qdd
        mujoco.mj_inverse(m, d)
        jtw = np.zeros(n)
        mujoco.mj_applyFT(m, d, w6[:3].copy(), w6[3:].copy(), p, tool, jtw)
        assert_rel_close(tau, d.qfrc_inverse - jtw, RTOL_MJ, FLOOR, "inverse dynamics with f_ext")
        # the wrench matters (guards against a silently ignored f_ext)
        assert np.linalg.norm(jtw) > 1e-3 * np.linalg.norm(tau)


def test_reference_arm_external_force_matches_mujoco():
    arm = mixopt.reference_arm()
    dyn, m = arm.dynamics(), to_mujoco(arm)
    tool = _check_model(m, arm)
    d = mujoco.MjData(m)
    n = arm.n_joints
    lo, hi = arm.joint_limits_rad.T
    q = lo + np.linspace(0.2, 0.8, n) * (hi - lo)  # a working pose inside the joint ranges
    qd, qdd = np.linspace(0.2, -0.1, n), np.linspace(0.5, -1.0, n)
    force = np.array([150.0, -80.0, -600.0])  # a mixing reaction on the head, N
    tau = dyn.inverse_dynamics(q, qd, qdd, force)
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(m, d)
    d.qacc[:] = qdd
    mujoco.mj_inverse(m, d)
    jtw = np.zeros(n)
    mujoco.mj_applyFT(m, d, force, np.zeros(3), d.xpos[tool].copy(), tool, jtw)
    assert_rel_close(tau, d.qfrc_inverse - jtw, RTOL_MJ, FLOOR, "reference arm with f_ext")
