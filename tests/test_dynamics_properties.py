"""Structural properties of rigid-body dynamics on random arms and states (hypothesis).

Arms come from a small cached bank (``conftest.arm_bank``: a few per topology n = 2..6);
hypothesis draws the topology, the arm and a seed for the state, so a failure prints a
reproducible (n, k, seed).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    ARMS_PER_TOPOLOGY,
    TOPOLOGIES,
    arm_bank,
    assert_rel_close,
    bank_dynamics,
    random_arm,
    random_state,
    random_wrench,
    rel_err,
)
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from mixopt.spec import ArmSpec

# M, C, G, RNEA and the Lagrangian form are all exact formulas evaluated in floating point;
# they agree to round-off amplified by the size of the graph (~1e-14). 1e-9 leaves margin
# for ill-conditioned random arms while catching any wrong term (errors are O(1)).
RTOL_ALGEBRA = 1e-9
# Central differences with h = 1e-6 of smooth trigonometric functions: truncation ~h^2,
# round-off ~eps |V| / h, i.e. about 1e-9 relative for the magnitudes here.
FD_STEP = 1e-6
RTOL_FD = 1e-6
# Identical C code called per sample or in a batch loop: the same operations, bitwise equal
# in practice; allow a few ulps in case the compiler vectorises the loop differently.
RTOL_BATCH = 1e-14
# Compiled C (-O2) versus CasADi's SX virtual machine on the same graph: same operation
# sequence, round-off differences only.
RTOL_BACKENDS = 1e-11

arm_choice = st.tuples(st.sampled_from(TOPOLOGIES), st.integers(0, ARMS_PER_TOPOLOGY - 1))
seeds = st.integers(0, 2**32 - 1)
PROPERTY = settings(max_examples=120, deadline=None)


def _setup(nk, seed):
    n, k = nk
    return n, bank_dynamics(n, k), np.random.default_rng(seed)


@PROPERTY
@given(arm_choice, seeds)
def test_mass_matrix_symmetric_positive_definite(nk, seed):
    n, dyn, rng = _setup(nk, seed)
    q, _, _ = random_state(rng, n)
    M = dyn.M(q)
    assert M.shape == (n, n)
    assert rel_err(M, M.T) <= 1e-14
    eig = np.linalg.eigvalsh(0.5 * (M + M.T))
    # every link has mass and an inertia tensor bounded below, so M is PD with margin
    assert eig.min() > 1e-9 * eig.max(), eig


@PROPERTY
@given(arm_choice, seeds)
def test_mdot_minus_2c_is_skew_symmetric(nk, seed):
    n, dyn, rng = _setup(nk, seed)
    q, qd, _ = random_state(rng, n)
    Mdot, C = dyn.M_dot(q, qd), dyn.C(q, qd)
    N = Mdot - 2 * C
    scale = np.linalg.norm(Mdot) + 2 * np.linalg.norm(C)
    assert np.linalg.norm(N + N.T) <= RTOL_ALGEBRA * scale
    # and the skew part is not trivially zero: C carries real velocity terms
    assert np.linalg.norm(C) > 0


@PROPERTY
@given(arm_choice, seeds)
def test_mdot_is_the_time_derivative_of_m(nk, seed):
    n, dyn, rng = _setup(nk, seed)
    q, qd, _ = random_state(rng, n)
    fd = (dyn.M(q + FD_STEP * qd) - dyn.M(q - FD_STEP * qd)) / (2 * FD_STEP)
    assert_rel_close(dyn.M_dot(q, qd), fd, RTOL_FD, floor=1e-6, what="Mdot vs FD")
    # Mdot = C + C^T (the Christoffel C)
    C = dyn.C(q, qd)
    assert_rel_close(dyn.M_dot(q, qd), C + C.T, RTOL_ALGEBRA, what="Mdot vs C + C^T")


@PROPERTY
@given(arm_choice, seeds, st.sampled_from([None, 3, 6]))
def test_rnea_equals_lagrangian_form(nk, seed, wrench_size):
    n, dyn, rng = _setup(nk, seed)
    q, qd, qdd = random_state(rng, n)
    w = None if wrench_size is None else random_wrench(rng, wrench_size)
    tau = dyn.inverse_dynamics(q, qd, qdd, w)
    assert_rel_close(tau, dyn.inverse_dynamics_lagrange(q, qd, qdd, w), RTOL_ALGEBRA, what="RNEA vs Lagrange")
    # and the Lagrangian form is what the pieces say: M qdd + C qd + G - J^T w
    w6 = np.zeros(6) if w is None else np.concatenate([w, np.zeros(6 - w.size)])
    expected = dyn.M(q) @ qdd + dyn.C(q, qd) @ qd + dyn.G(q) - dyn.jacobian(q).T @ w6
    assert_rel_close(tau, expected, RTOL_ALGEBRA, what="RNEA vs M qdd + C qd + G - J^T w")


@PROPERTY
@given(arm_choice, seeds)
def test_bias_and_gravity_from_rnea(nk, seed):
    """RNEA at qdd = 0 is C qd + G; at qd = qdd = 0 it is G; with g = 0 only M qdd + C qd remains."""
    n, dyn, rng = _setup(nk, seed)
    q, qd, qdd = random_state(rng, n)
    zero = np.zeros(n)
    assert_rel_close(dyn.inverse_dynamics(q, zero, zero), dyn.G(q), RTOL_ALGEBRA, floor=1e-9, what="G")
    assert_rel_close(dyn.inverse_dynamics(q, qd, zero), dyn.C(q, qd) @ qd + dyn.G(q), RTOL_ALGEBRA, what="bias")
    weightless = dyn.arm.replace(gravity_m_per_s2=(0.0, 0.0, 0.0)).dynamics()
    assert np.abs(weightless.G(q)).max() == 0.0
    assert_rel_close(weightless.inverse_dynamics(q, qd, qdd), dyn.M(q) @ qdd + dyn.C(q, qd) @ qd,
                     RTOL_ALGEBRA, what="no gravity")


@PROPERTY
@given(arm_choice, seeds, st.sampled_from([None, 3, 6]))
def test_forward_dynamics_inverts_inverse_dynamics(nk, seed, wrench_size):
    n, dyn, rng = _setup(nk, seed)
    q, qd, qdd = random_state(rng, n)
    w = None if wrench_size is None else random_wrench(rng, wrench_size)
    tau = dyn.inverse_dynamics(q, qd, qdd, w)
    # qdd back through a solve with M: error grows with cond(M)
    cond = np.linalg.cond(dyn.M(q))
    assert rel_err(dyn.forward_dynamics(q, qd, tau, w), qdd) <= 1e-13 * cond + 1e-12
    # torque round trip is backward stable
    tau2 = rng.uniform(-500, 500, n)
    assert_rel_close(dyn.inverse_dynamics(q, qd, dyn.forward_dynamics(q, qd, tau2, w), w), tau2, RTOL_ALGEBRA,
                     what="ID(FD(tau))")


@PROPERTY
@given(arm_choice, seeds)
def test_gravity_is_gradient_of_potential(nk, seed):
    n, dyn, rng = _setup(nk, seed)
    q, _, _ = random_state(rng, n)
    grad = np.array([(dyn.potential_energy(q + FD_STEP * e) - dyn.potential_energy(q - FD_STEP * e)) / (2 * FD_STEP)
                     for e in np.eye(n)])
    assert_rel_close(dyn.G(q), grad, RTOL_FD, floor=1e-6, what="G vs dV/dq")


@PROPERTY
@given(arm_choice, seeds)
def test_kinetic_energy_is_quadratic_form_of_m(nk, seed):
    n, dyn, rng = _setup(nk, seed)
    q, qd, _ = random_state(rng, n)
    T = dyn.kinetic_energy(q, qd)
    assert T > 0
    assert T == pytest.approx(0.5 * qd @ dyn.M(q) @ qd, rel=RTOL_ALGEBRA)


def _sub_arm(arm: ArmSpec, i: int, point) -> ArmSpec:
    """The first i + 1 links of ``arm`` with the tool at ``point`` (in frame i + 1)."""
    return ArmSpec(f"sub{i}", arm.links[:i + 1], arm.gravity_m_per_s2, tuple(point))


@pytest.mark.parametrize("n", TOPOLOGIES)
def test_energies_from_link_kinematics(n):
    """T and V rebuilt link by link from forward kinematics and Jacobians of sub-chains
    whose tool point is each link's COM (an independent route to the paper's Eq. 2-3)."""
    arm = arm_bank(n, 0)
    dyn = arm.dynamics()
    rng = np.random.default_rng([31, n])
    g = np.array(arm.gravity_m_per_s2)
    subs = [_sub_arm(arm, i, link.inertial.com_m).dynamics() for i, link in enumerate(arm.links)]
    for _ in range(3):
        q, qd, _ = random_state(rng, n)
        T = V = 0.0
        for i, (link, sub) in enumerate(zip(arm.links, subs)):
            Tf, J = sub.forward_kinematics(q[:i + 1]), sub.jacobian(q[:i + 1])
            twist = J @ qd[:i + 1]
            v, w = twist[:3], twist[3:]
            R, inertia = Tf[:3, :3], np.array(link.inertial.inertia_kg_m2)
            T += 0.5 * link.inertial.mass_kg * v @ v + 0.5 * w @ (R @ inertia @ R.T) @ w
            V -= link.inertial.mass_kg * g @ Tf[:3, 3]
        assert dyn.kinetic_energy(q, qd) == pytest.approx(T, rel=RTOL_ALGEBRA)
        assert dyn.potential_energy(q) == pytest.approx(V, rel=RTOL_ALGEBRA, abs=1e-9)


# -- batching and backends ----------------------------------------------------------------
def _all_outputs(dyn, q, qd, qdd, tau, w):
    return {
        "M": dyn.M(q), "C": dyn.C(q, qd), "M_dot": dyn.M_dot(q, qd), "G": dyn.G(q),
        "ID": dyn.inverse_dynamics(q, qd, qdd, w), "ID_lagrange": dyn.inverse_dynamics_lagrange(q, qd, qdd, w),
        "FD": dyn.forward_dynamics(q, qd, tau, w), "FK": dyn.forward_kinematics(q), "J": dyn.jacobian(q),
        "T": dyn.kinetic_energy(q, qd), "V": dyn.potential_energy(q),
    }


@settings(max_examples=40, deadline=None)
@given(arm_choice, seeds, st.integers(1, 7), st.sampled_from(["none", "force", "wrench", "shared"]))
def test_batched_calls_equal_per_sample_calls(nk, seed, N, wrench_kind):
    n, dyn, rng = _setup(nk, seed)
    q, qd, qdd = (rng.uniform(-3, 3, (n, N)) for _ in range(3))
    tau = rng.uniform(-300, 300, (n, N))
    w = {"none": None, "force": random_wrench(rng, 3 * N).reshape(3, N),
         "wrench": random_wrench(rng, 6 * N).reshape(6, N), "shared": random_wrench(rng, 6)}[wrench_kind]
    batch = _all_outputs(dyn, q, qd, qdd, tau, w)
    assert batch["M"].shape == (N, n, n) and batch["FK"].shape == (N, 4, 4) and batch["J"].shape == (N, 6, n)
    assert batch["G"].shape == (n, N) and batch["T"].shape == (N,)
    for s in range(N):
        ws = None if w is None else (w if w.ndim == 1 else w[:, s])
        single = _all_outputs(dyn, q[:, s], qd[:, s], qdd[:, s], tau[:, s], ws)
        for key, val in single.items():
            got = batch[key][s] if np.ndim(batch[key]) in (1, 3) else batch[key][:, s]
            assert_rel_close(got, val, RTOL_BATCH, floor=1e-300, what=f"{key} sample {s}")


@pytest.mark.parametrize("n", TOPOLOGIES)
def test_compiled_and_interpreted_agree(n):
    fast, slow = bank_dynamics(n, 1, True), bank_dynamics(n, 1, False)
    assert fast.topology.compiled and not slow.topology.compiled
    rng = np.random.default_rng([41, n])
    N = 4
    q, qd, qdd = (rng.uniform(-3, 3, (n, N)) for _ in range(3))
    tau, w = rng.uniform(-300, 300, (n, N)), rng.uniform(-100, 100, (6, N))
    a, b = _all_outputs(fast, q, qd, qdd, tau, w), _all_outputs(slow, q, qd, qdd, tau, w)
    for key in a:
        assert np.shape(a[key]) == np.shape(b[key]), key
        assert_rel_close(a[key], b[key], RTOL_BACKENDS, what=key)
    # single samples through the interpreter too
    a1 = _all_outputs(fast, q[:, 0], qd[:, 0], qdd[:, 0], tau[:, 0], w[:3, 0])
    b1 = _all_outputs(slow, q[:, 0], qd[:, 0], qdd[:, 0], tau[:, 0], w[:3, 0])
    for key in a1:
        assert_rel_close(a1[key], b1[key], RTOL_BACKENDS, what=f"{key} single")


# -- energy conservation --------------------------------------------------------------------
# DOP853 at rtol 1e-10 / atol 1e-12 over 2 s keeps the integration error in T + V well below
# 1e-7 of the energy scale; a wrong C or G term breaks conservation at O(1e-2) or worse.
RTOL_ENERGY = 1e-7
SIM_TIME_S = 2.0


@pytest.mark.parametrize("n, seed", [(2, 0), (3, 1), (4, 2), (2, 3), (3, 4), (4, 5)])
def test_free_motion_conserves_energy(n, seed):
    rng = np.random.default_rng([51, n, seed])
    arm = random_arm(rng, n, random_gravity=True)  # a tilted gravity always does work
    dyn = arm.dynamics()
    zero = np.zeros(n)

    def rhs(_t, x):
        return np.concatenate([x[n:], dyn.forward_dynamics(x[:n], x[n:], zero)])

    q0, qd0, _ = random_state(rng, n, qd_scale=1.0)
    sol = solve_ivp(rhs, (0.0, SIM_TIME_S), np.concatenate([q0, qd0]), method="DOP853", rtol=1e-10, atol=1e-12,
                    dense_output=False, t_eval=np.linspace(0.0, SIM_TIME_S, 41))
    assert sol.success, sol.message
    q, qd = sol.y[:n], sol.y[n:]
    T, V = dyn.kinetic_energy(q, qd), dyn.potential_energy(q)
    E = T + V
    scale = np.abs(T).max() + np.abs(V).max()
    # the motion is not trivial: energy sloshes between T and V
    assert np.ptp(T) > 1e-2 * scale and np.ptp(V) > 1e-2 * scale
    assert np.abs(E - E[0]).max() <= RTOL_ENERGY * scale, (np.abs(E - E[0]).max() / scale)


def _christoffel_coriolis(n: int):
    """Reference: the n^3 Christoffel-symbol form of C that mixopt used before issue 13,
    ``C_ij = sum_k 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i) qd_k``, built here on its own."""
    import casadi as ca

    from mixopt.model import symbolic

    s = symbolic.symbols(n)
    ch = symbolic.chain(s.q, s.p, n)
    T, _ = symbolic.energies(ch, s.qd)
    M = ca.hessian(T, s.qd)[0]
    dM = [ca.jacobian(M[:, i], s.q) for i in range(n)]  # dM[i][j, k] = d M_ji / d q_k
    C = ca.SX.zeros(n, n)
    for i in range(n):
        for j in range(n):
            C[i, j] = sum(0.5 * (dM[j][i, k] + dM[k][i, j] - dM[j][k, i]) * s.qd[k] for k in range(n))
    return ca.Function("christoffel_C", [s.q, s.qd, s.p], [C])


@pytest.mark.parametrize("n", [4, 6])
def test_coriolis_matrix_equals_the_christoffel_form(n):
    ref = _christoffel_coriolis(n)
    rng = np.random.default_rng([13, n])
    for k in range(ARMS_PER_TOPOLOGY):
        arm = arm_bank(n, k)
        dyn = arm.dynamics(compiled=False)
        for _ in range(5):
            q, qd, _ = random_state(rng, n)
            expected = np.array(ref(q, qd, arm.parameters()))
            assert np.abs(expected).max() > 1e-3  # a real velocity term, not a zero matrix
            assert_rel_close(dyn.C(q, qd), expected, 1e-12)


def test_coriolis_matrix_is_not_its_transpose_or_half_mdot():
    """The Christoffel reference tells a wrong C that the skew-symmetry test lets through:
    ``C^T`` and ``Mdot / 2`` both make ``Mdot - 2C`` skew-symmetric, and both differ from it."""
    n = 4
    ref = _christoffel_coriolis(n)
    arm = arm_bank(n, 0)
    dyn = arm.dynamics(compiled=False)
    q, qd, _ = random_state(np.random.default_rng(7), n)
    expected = np.array(ref(q, qd, arm.parameters()))
    assert rel_err(dyn.C(q, qd).T, expected) > 1e-3
    assert rel_err(0.5 * dyn.M_dot(q, qd), expected) > 1e-3


def test_functions_are_derived_only_when_asked_for():
    from mixopt.model.dynamics import TopologyFunctions

    topo = TopologyFunctions(3, compiled=False)
    assert topo._fns == {}
    topo["inverse_dynamics"]
    assert set(topo._fns) == {"inverse_dynamics"}
    with pytest.raises(KeyError, match="unknown dynamics function"):
        topo["christoffel"]
