"""Dynamics and kinematics against hand-derived closed forms.

* Two-link planar arm: M, C, G of Spong, Hutchinson & Vidyasagar, *Robot Modeling and
  Control*, sec. 7.4.1 (also Craig, *Introduction to Robotics*, sec. 6.8), with
  ``h = -m2 l1 lc2 sin q2``.
* Forward kinematics of that arm and of a slewing 3-joint spatial arm (alpha_1 = 90 deg)
  at hand-computed poses, and in general by the textbook formulas.
* Geometric Jacobian: closed form, central finite differences of the tool position,
  ``casadi.jacobian`` of the symbolic forward kinematics, and its angular rows against
  ``dR/dq_j R^T = [w_j]x``.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from conftest import arm_bank, assert_rel_close, random_arm

from mixopt.model.dynamics import symbolic_functions
from mixopt.spec import ArmSpec, Inertial, dh_link

# Closed forms and the package do the same arithmetic in a different order: a few ulps.
RTOL_EXACT = 1e-12
# Central differences with step 1e-6: truncation ~h^2 ~ 1e-12, round-off ~eps/h ~ 1e-10.
FD_STEP = 1e-6
RTOL_FD = 1e-8

G0 = 9.81

# -- two-link planar arm ----------------------------------------------------------------
L1, L2 = 1.1, 0.8  # link lengths, m
LC1, LC2 = 0.45, 0.35  # joint-to-COM distances, m
M1, M2 = 12.0, 7.0  # kg
I1, I2 = 1.3, 0.6  # inertia about the COM, about z (the joint axes), kg m^2


def _rod_like(izz: float) -> tuple:
    """A slender-body tensor with the given izz (ixx small, iyy = izz: triangle inequality holds)."""
    return ((0.1 * izz, 0, 0), (0, izz, 0), (0, 0, izz))


def planar_2r(tool=(0.0, 0.0, 0.0)) -> ArmSpec:
    # In standard D-H frame i sits at the distal end of link i, x_i along the link, so the
    # COM at distance lc_i from joint i is at x = -(l_i - lc_i) in frame i.
    links = (
        dh_link("l1", a_m=L1, inertial=Inertial(M1, (-L1 + LC1, 0, 0), _rod_like(I1), "l1")),
        dh_link("l2", a_m=L2, inertial=Inertial(M2, (-L2 + LC2, 0, 0), _rod_like(I2), "l2")),
    )
    # gravity along -y of the base, so it acts in the plane of motion
    return ArmSpec("planar 2R", links, (0.0, -G0, 0.0), tool)


def spong_M(q):
    c2 = math.cos(q[1])
    m11 = M1 * LC1**2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + I1 + I2
    m12 = M2 * (LC2**2 + L1 * LC2 * c2) + I2
    m22 = M2 * LC2**2 + I2
    return np.array([[m11, m12], [m12, m22]])


def spong_C(q, qd):
    h = -M2 * L1 * LC2 * math.sin(q[1])
    return np.array([[h * qd[1], h * qd[1] + h * qd[0]], [-h * qd[0], 0.0]])


def spong_G(q):
    c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
    g1 = (M1 * LC1 + M2 * L1) * G0 * c1 + M2 * LC2 * G0 * c12
    g2 = M2 * LC2 * G0 * c12
    return np.array([g1, g2])


@pytest.fixture(scope="module")
def planar():
    return planar_2r().dynamics()


def _planar_states():
    rng = np.random.default_rng(7401)
    fixed = [np.array(v, float) for v in ([0, 0], [math.pi / 2, 0], [0, math.pi / 2], [-2.0, 2.5], [3.0, -1.0])]
    return fixed + [rng.uniform(-math.pi, math.pi, 2) for _ in range(5)]


@pytest.mark.parametrize("q", _planar_states())
def test_planar_mass_matrix_and_gravity(planar, q):
    assert_rel_close(planar.M(q), spong_M(q), RTOL_EXACT, what="M")
    assert_rel_close(planar.G(q), spong_G(q), RTOL_EXACT, floor=1e-9, what="G")


def test_planar_coriolis_matrix(planar):
    rng = np.random.default_rng(7402)
    for q in _planar_states():
        qd = rng.uniform(-3, 3, 2)
        assert_rel_close(planar.C(q, qd), spong_C(q, qd), RTOL_EXACT, floor=1e-9, what="C")


def test_planar_inverse_and_forward_dynamics(planar):
    rng = np.random.default_rng(7403)
    for q in _planar_states():
        qd, qdd = rng.uniform(-3, 3, 2), rng.uniform(-10, 10, 2)
        tau = spong_M(q) @ qdd + spong_C(q, qd) @ qd + spong_G(q)
        assert_rel_close(planar.inverse_dynamics(q, qd, qdd), tau, RTOL_EXACT, what="RNEA tau")
        assert_rel_close(planar.inverse_dynamics_lagrange(q, qd, qdd), tau, RTOL_EXACT, what="Lagrange tau")
        # M is well conditioned here, so the solve loses at most a few digits
        assert_rel_close(planar.forward_dynamics(q, qd, tau), qdd, 1e-10, what="forward dynamics")


def test_planar_energies(planar):
    rng = np.random.default_rng(7404)
    for q in _planar_states():
        qd = rng.uniform(-3, 3, 2)
        assert planar.kinetic_energy(q, qd) == pytest.approx(0.5 * qd @ spong_M(q) @ qd, rel=RTOL_EXACT)
        # V = sum m g y_c with y up (gravity along -y)
        y1 = LC1 * math.sin(q[0])
        y2 = L1 * math.sin(q[0]) + LC2 * math.sin(q[0] + q[1])
        assert planar.potential_energy(q) == pytest.approx(G0 * (M1 * y1 + M2 * y2), rel=RTOL_EXACT, abs=1e-9)


@pytest.mark.parametrize("q, xy", [
    ((0.0, 0.0), (L1 + L2, 0.0)),
    ((math.pi / 2, 0.0), (0.0, L1 + L2)),
    ((0.0, math.pi / 2), (L1, L2)),
    ((math.pi / 2, -math.pi / 2), (L2, L1)),
    ((math.pi, 0.0), (-(L1 + L2), 0.0)),
    ((math.pi / 4, math.pi / 4), (L1 / math.sqrt(2), L1 / math.sqrt(2) + L2)),
])
def test_planar_forward_kinematics_poses(planar, q, xy):
    T = planar.forward_kinematics(np.array(q))
    np.testing.assert_allclose(T[:3, 3], [xy[0], xy[1], 0.0], atol=1e-14)
    phi = q[0] + q[1]
    Rz = np.array([[math.cos(phi), -math.sin(phi), 0], [math.sin(phi), math.cos(phi), 0], [0, 0, 1]])
    np.testing.assert_allclose(T[:3, :3], Rz, atol=1e-14)
    np.testing.assert_array_equal(T[3], [0, 0, 0, 1])


def test_planar_jacobian_closed_form(planar):
    for q in _planar_states():
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        J = np.array([[-L1 * s1 - L2 * s12, -L2 * s12],
                      [L1 * c1 + L2 * c12, L2 * c12],
                      [0, 0], [0, 0], [0, 0], [1, 1]])
        assert_rel_close(planar.jacobian(q), J, RTOL_EXACT, what="planar J")


# -- a slewing 3-joint spatial arm --------------------------------------------------------
D1, A2, A3 = 0.9, 1.3, 1.15


def slewing_arm(tool=(0.0, 0.0, 0.0), offsets_deg=(0.0, 0.0, 0.0)) -> ArmSpec:
    box = ((0.5, 0, 0), (0, 0.6, 0), (0, 0, 0.7))
    links = (
        dh_link("slew", d_m=D1, alpha_deg=90.0, theta_offset_deg=offsets_deg[0],
                inertial=Inertial(30.0, (0, -0.4, 0), box, "slew")),
        dh_link("boom", a_m=A2, theta_offset_deg=offsets_deg[1],
                inertial=Inertial(20.0, (-0.6, 0, 0), box, "boom")),
        dh_link("stick", a_m=A3, theta_offset_deg=offsets_deg[2],
                inertial=Inertial(10.0, (-0.5, 0, 0), box, "stick")),
    )
    return ArmSpec("slewing 3R", links, (0, 0, -G0), tool)


def slewing_fk(q, tool=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Hand-derived: R = Rz(q1) Rx(90 deg) Rz(q2 + q3), p = o_3 + R t."""
    c1, s1 = math.cos(q[0]), math.sin(q[0])
    c23, s23 = math.cos(q[1] + q[2]), math.sin(q[1] + q[2])
    reach = A2 * math.cos(q[1]) + A3 * c23
    o3 = np.array([c1 * reach, s1 * reach, D1 + A2 * math.sin(q[1]) + A3 * s23])
    R = np.array([[c1 * c23, -c1 * s23, s1], [s1 * c23, -s1 * s23, -c1], [s23, c23, 0.0]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, o3 + R @ np.asarray(tool)
    return T


@pytest.mark.parametrize("q, p", [
    ((0.0, 0.0, 0.0), (A2 + A3, 0.0, D1)),
    ((math.pi / 2, 0.0, 0.0), (0.0, A2 + A3, D1)),
    ((0.0, math.pi / 2, 0.0), (0.0, 0.0, D1 + A2 + A3)),
    ((0.0, math.pi / 2, -math.pi / 2), (A3, 0.0, D1 + A2)),
    ((math.pi, 0.0, math.pi / 2), (-A2, 0.0, D1 + A3)),
    ((-math.pi / 2, -math.pi / 2, math.pi / 2), (0.0, -A3, D1 - A2)),
])
def test_slewing_arm_forward_kinematics_poses(q, p):
    T = slewing_arm().dynamics().forward_kinematics(np.array(q))
    np.testing.assert_allclose(T[:3, 3], p, atol=1e-14)
    np.testing.assert_allclose(T, slewing_fk(q), atol=1e-14)


def test_slewing_arm_forward_kinematics_general_with_tool_offset():
    rng = np.random.default_rng(7411)
    tool = (0.12, -0.2, 0.33)
    dyn = slewing_arm(tool).dynamics()
    for _ in range(10):
        q = rng.uniform(-math.pi, math.pi, 3)
        T = dyn.forward_kinematics(q)
        np.testing.assert_allclose(T, slewing_fk(q, tool), atol=1e-13)
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-14)


def test_theta_offsets_shift_the_joint_zero():
    offsets = np.array([25.0, -40.0, 110.0])
    plain, shifted = slewing_arm().dynamics(), slewing_arm(offsets_deg=tuple(offsets)).dynamics()
    q = np.array([0.3, -0.7, 1.1])
    np.testing.assert_allclose(shifted.forward_kinematics(q), plain.forward_kinematics(q + np.radians(offsets)),
                               atol=1e-14)
    assert not np.allclose(shifted.forward_kinematics(q), plain.forward_kinematics(q))


def test_slewing_arm_jacobian_closed_form():
    dyn = slewing_arm().dynamics()
    rng = np.random.default_rng(7412)
    for _ in range(5):
        q = rng.uniform(-math.pi, math.pi, 3)
        c1, s1 = math.cos(q[0]), math.sin(q[0])
        s2, c2 = math.sin(q[1]), math.cos(q[1])
        s23, c23 = math.sin(q[1] + q[2]), math.cos(q[1] + q[2])
        reach, up = A2 * c2 + A3 * c23, A2 * s2 + A3 * s23
        J = np.array([
            [-s1 * reach, -c1 * up, -c1 * A3 * s23],
            [c1 * reach, -s1 * up, -s1 * A3 * s23],
            [0.0, reach, A3 * c23],
            [0.0, s1, s1],  # z_0 = (0, 0, 1); z_1 = z_2 = (s1, -c1, 0)
            [0.0, -c1, -c1],
            [1.0, 0.0, 0.0],
        ])
        assert_rel_close(dyn.jacobian(q), J, RTOL_EXACT, what="slewing J")


# -- Jacobian of random arms: finite differences and casadi.jacobian ---------------------
RANDOM_ARMS = [(n, k) for n in (2, 3, 4, 5, 6) for k in (0, 1)]


def _fd_tool_jacobian(dyn, q):
    """Central differences of the tool position and of the orientation (dR/dq_j R^T)."""
    n = q.size
    Jv, Jw = np.zeros((3, n)), np.zeros((3, n))
    R = dyn.forward_kinematics(q)[:3, :3]
    for j in range(n):
        e = np.zeros(n)
        e[j] = FD_STEP
        Tp, Tm = dyn.forward_kinematics(q + e), dyn.forward_kinematics(q - e)
        Jv[:, j] = (Tp[:3, 3] - Tm[:3, 3]) / (2 * FD_STEP)
        S = (Tp[:3, :3] - Tm[:3, :3]) / (2 * FD_STEP) @ R.T  # = [w_j]x, skew-symmetric
        assert np.abs(S + S.T).max() < 1e-8
        Jw[:, j] = (S[2, 1], S[0, 2], S[1, 0])
    return Jv, Jw


@pytest.mark.parametrize("n, k", RANDOM_ARMS)
def test_jacobian_matches_finite_differences(n, k):
    dyn = arm_bank(n, k).dynamics()
    rng = np.random.default_rng([7421, n, k])
    for _ in range(3):
        q = rng.uniform(-math.pi, math.pi, n)
        J = dyn.jacobian(q)
        assert J.shape == (6, n)
        Jv, Jw = _fd_tool_jacobian(dyn, q)
        assert_rel_close(J[:3], Jv, RTOL_FD, what="linear rows vs FD")
        assert_rel_close(J[3:], Jw, RTOL_FD, what="angular rows vs FD")


@pytest.mark.parametrize("n, k", RANDOM_ARMS)
def test_jacobian_matches_casadi_jacobian(n, k):
    arm = arm_bank(n, k)
    fk = symbolic_functions(n)["forward_kinematics"]
    q = ca.SX.sym("q", n)
    pos = fk(q, arm.parameters())[:3, 3]
    dpos = ca.Function("dpos", [q], [ca.jacobian(pos, q)])
    dyn = arm.dynamics()
    rng = np.random.default_rng([7422, n, k])
    for _ in range(3):
        qv = rng.uniform(-math.pi, math.pi, n)
        assert_rel_close(dyn.jacobian(qv)[:3], np.array(dpos(qv)), RTOL_EXACT * 10, what="J_v vs casadi")


def test_jacobian_angular_rows_are_joint_axes():
    """Column j's angular part is z_{j-1}: for a 3-joint arm, z_0 = base z and z_1 from frame 1."""
    rng = np.random.default_rng(7431)
    for _ in range(5):
        arm = random_arm(rng, 3)
        dyn = arm.dynamics()
        q = rng.uniform(-math.pi, math.pi, 3)
        J = dyn.jacobian(q)
        np.testing.assert_allclose(J[3:, 0], [0, 0, 1], atol=1e-15)
        one = ArmSpec("first link", arm.links[:1], arm.gravity_m_per_s2)
        z1 = one.dynamics().forward_kinematics(q[:1])[:3, 2]
        np.testing.assert_allclose(J[3:, 1], z1, atol=1e-14)
        two = ArmSpec("first two links", arm.links[:2], arm.gravity_m_per_s2)
        z2 = two.dynamics().forward_kinematics(q[:2])[:3, 2]
        np.testing.assert_allclose(J[3:, 2], z2, atol=1e-14)
