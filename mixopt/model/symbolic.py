"""Layer 2: symbolic derivation of a serial revolute arm's dynamics in CasADi.

Everything here is parametric in the arm: the D-H rows, inertial data, drive armature
(``J_m G^2``, on the diagonal of M and in the Newton-Euler torque ``tau_i += J_m G^2 qdd_i``),
gravity and tool offset enter as one parameter vector ``p`` (layout :data:`mixopt.spec.arm.GLOBAL_PARAMS`
then :data:`mixopt.spec.arm.LINK_PARAMS` per link), so the functions depend only on the
number of joints (the *topology*) and one compiled library serves every design.

Quantities and the textbook route to each:

* forward kinematics, paper Eq. 7-8: ``T = prod_i A_i``;
* geometric Jacobian of the tool point, columns ``[z_{j-1} x (p - o_{j-1}); z_{j-1}]``;
* kinetic energy ``T = sum_i 1/2 m_i |v_ci|^2 + 1/2 w_i^T I_i w_i`` and potential
  ``V = -sum_i m_i g . p_ci`` (paper Eq. 2-3);
* ``M = d^2 T / dqd^2`` (Hessian), ``G = dV/dq`` and ``C_ij = sum_k c_ijk qd_k`` with the
  Christoffel symbols ``c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)`` (paper Eq. 1, 4),
  built as the equal ``1/2 d(C qd)/dqd`` of the Newton-Euler velocity torques (see
  :func:`coriolis_matrix`; the symbols themselves are n^3 terms);
* inverse dynamics by the recursive Newton-Euler algorithm in link frames (Luh, Walker and
  Paul 1980; Craig, *Introduction to Robotics*, sec. 6.5, standard-D-H form as in Corke's
  ``rne_dh``): the same torques as ``M qdd + C qd + G`` with a far smaller graph, which the
  tests check; an external tool wrench ``w = [f; m]`` (base frame, exerted *on* the tool)
  enters as ``- J^T w``;
* forward dynamics ``qdd = M^{-1} (tau + J^T w - C qd - G)`` by a symbolic linear solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca

from ..spec.arm import GLOBAL_PARAMS, LINK_PARAMS, n_params

Z0 = ca.SX([0, 0, 1])


@dataclass(frozen=True)
class LinkSymbols:
    a: ca.SX
    alpha: ca.SX
    d: ca.SX
    offset: ca.SX
    mass: ca.SX
    com: ca.SX  # 3x1, link frame
    inertia: ca.SX  # 3x3 about the COM, link axes
    armature: ca.SX  # rotor inertia reflected to the joint, J_m G^2


def unpack(p: ca.SX, n: int) -> tuple[ca.SX, ca.SX, list[LinkSymbols]]:
    """Split a parameter vector into gravity (3,), tool offset (3,) and per-link symbols."""
    g, tool = p[0:3], p[3:6]
    links = []
    k = len(GLOBAL_PARAMS)
    for _ in range(n):
        v = p[k:k + len(LINK_PARAMS)]
        k += len(LINK_PARAMS)
        ixx, iyy, izz, ixy, ixz, iyz = (v[8 + j] for j in range(6))
        inertia = ca.vertcat(ca.horzcat(ixx, ixy, ixz), ca.horzcat(ixy, iyy, iyz), ca.horzcat(ixz, iyz, izz))
        links.append(LinkSymbols(v[0], v[1], v[2], v[3], v[4], v[5:8], inertia, v[LINK_PARAMS.index("armature")]))
    return g, tool, links


def dh_rotation(theta, alpha) -> ca.SX:
    """Rotation part of paper Eq. 7 (frame i-1 to frame i)."""
    ct, st, c_a, s_a = ca.cos(theta), ca.sin(theta), ca.cos(alpha), ca.sin(alpha)
    return ca.vertcat(ca.horzcat(ct, -st * c_a, st * s_a),
                      ca.horzcat(st, ct * c_a, -ct * s_a),
                      ca.horzcat(0, s_a, c_a))


def dh_transform(theta, d, a, alpha) -> ca.SX:
    """Paper Eq. 7: ``A = Rz(theta) Tz(d) Tx(a) Rx(alpha)`` as a 4x4 homogeneous matrix."""
    r = dh_rotation(theta, alpha)
    pos = ca.vertcat(a * ca.cos(theta), a * ca.sin(theta), d)
    return ca.vertcat(ca.horzcat(r, pos), ca.horzcat(ca.SX.zeros(1, 3), 1))


@dataclass
class Chain:
    """Base-frame rotations ``R[i]`` and origins ``o[i]`` of frames 0..n, plus link data."""

    R: list
    o: list
    rel_R: list  # R_{i-1,i}, i = 1..n (index i-1)
    links: list
    gravity: ca.SX
    tool: ca.SX

    @property
    def tool_point(self) -> ca.SX:
        return self.o[-1] + ca.mtimes(self.R[-1], self.tool)


def chain(q: ca.SX, p: ca.SX, n: int) -> Chain:
    """Forward kinematics (paper Eq. 8), frame by frame."""
    g, tool, links = unpack(p, n)
    R, o, rel = [ca.SX.eye(3)], [ca.SX.zeros(3)], []
    for i, L in enumerate(links):
        theta = q[i] + L.offset
        r = dh_rotation(theta, L.alpha)
        pos = ca.vertcat(L.a * ca.cos(theta), L.a * ca.sin(theta), L.d)
        o.append(o[-1] + ca.mtimes(R[-1], pos))
        R.append(ca.mtimes(R[-1], r))
        rel.append(r)
    return Chain(R, o, rel, links, g, tool)


def forward_kinematics(ch: Chain) -> ca.SX:
    """4x4 base-to-tool transform."""
    return ca.vertcat(ca.horzcat(ch.R[-1], ch.tool_point), ca.horzcat(ca.SX.zeros(1, 3), 1))


def geometric_jacobian(ch: Chain) -> ca.SX:
    """6 x n Jacobian of the tool point: linear rows first, angular rows last (base frame)."""
    pt = ch.tool_point
    cols = []
    for j in range(len(ch.links)):
        z = ch.R[j][:, 2]
        cols.append(ca.vertcat(ca.cross(z, pt - ch.o[j]), z))
    return ca.horzcat(*cols)


def energies(ch: Chain, qd: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Kinetic and potential energy (paper Eq. 2-3)."""
    T: Any = 0  # the energies as SX sums (start from a plain 0, as CasADi folds it)
    V: Any = 0
    omega = ca.SX.zeros(3)
    for i, L in enumerate(ch.links):
        omega = omega + ch.R[i][:, 2] * qd[i]  # base frame
        pc = ch.o[i + 1] + ca.mtimes(ch.R[i + 1], L.com)
        # v_c = sum_j z_{j-1} x (p_c - o_{j-1}) qd_j: the geometric form gives a graph
        # about 3x smaller than differentiating p_c (and so a smaller M and C)
        vc = sum((ca.cross(ch.R[j][:, 2], pc - ch.o[j]) * qd[j] for j in range(i + 1)), ca.SX.zeros(3))
        w_local = ca.mtimes(ch.R[i + 1].T, omega)
        # the rotor's armature J_m G^2 qd_i^2 / 2: it adds J_m G^2 to M_ii and nothing else
        T += (0.5 * L.mass * ca.dot(vc, vc) + 0.5 * ca.dot(w_local, ca.mtimes(L.inertia, w_local))
              + 0.5 * L.armature * qd[i] ** 2)
        V += -L.mass * ca.dot(ch.gravity, pc)
    return T, V


def lagrangian_terms(ch: Chain, q: ca.SX, qd: ca.SX) -> dict[str, ca.SX]:
    """M (Hessian of T), G (gradient of V), Mdot, and the vector ``Cqd = C qd`` (what the
    Lagrangian inverse dynamics needs), all from the energies."""
    n = q.numel()
    T, V = energies(ch, qd)
    M = ca.hessian(T, qd)[0]
    G = ca.gradient(V, q)
    Mdot = ca.reshape(ca.jtimes(ca.vec(M), q, qd), n, n)
    # C qd straight from the Euler-Lagrange equations: d/dt (dT/dqd) - dT/dq - M qdd =
    # d(M qd)/dq qd - dT/dq, equal to C qd term by term; M qd is the gradient of T in qd, and
    # the product a directional derivative: no n x n x n array, no matrix C
    Cqd = ca.jtimes(ca.gradient(T, qd), q, qd) - ca.gradient(T, q)
    return {"T": T, "V": V, "M": M, "G": G, "Mdot": Mdot, "Cqd": Cqd}


def coriolis_matrix(ch: Chain, qd: ca.SX) -> ca.SX:
    """The Coriolis matrix of the Christoffel symbols of M, ``C_ij = sum_k c_ijk qd_k`` with
    ``c_ijk = 1/2 (dM_ij/dq_k + dM_ik/dq_j - dM_jk/dq_i)``, without the n^3 symbols.

    The velocity torques ``h = C qd = sum_jk c_ijk qd_j qd_k`` are the Newton-Euler torques at
    zero acceleration less gravity; ``c_ijk`` is symmetric in ``j, k`` (M is symmetric), so
    ``dh_i/dqd_j = 2 sum_k c_ijk qd_k = 2 C_ij``: ``C = 1/2 dh/dqd``, the Christoffel C
    exactly, and ``Mdot - 2 C`` is skew-symmetric. (Gravity does not depend on ``qd`` and
    drops out of the Jacobian.) At 12 joints the graph has 21 k instructions instead of the
    symbols' 135 k, and the compiler's time and memory fall with it.
    """
    return 0.5 * ca.jacobian(rnea(ch, qd, ca.SX.zeros(qd.numel())), qd)


@dataclass
class LinkMotion:
    """Link-frame velocity and accelerations of one link (RNEA forward pass)."""

    w: ca.SX  # angular velocity, frame i
    wd: ca.SX  # angular acceleration, frame i
    vd: ca.SX  # linear acceleration of origin i, frame i (gravity included as -g)
    pstar: ca.SX  # o_{i-1} -> o_i in frame i
    axis: ca.SX  # z_{i-1} in frame i (the joint axis)


def rnea_forward(ch: Chain, qd: ca.SX, qdd: ca.SX) -> list[LinkMotion]:
    """Forward (outward) pass of Newton-Euler: depends on kinematics only, not on inertias."""
    w = ca.SX.zeros(3)
    wd = ca.SX.zeros(3)
    vd = -ch.gravity  # base acceleration that stands in for gravity
    out = []
    for i, L in enumerate(ch.links):
        Rt = ch.rel_R[i].T
        ps = ca.vertcat(L.a, L.d * ca.sin(L.alpha), L.d * ca.cos(L.alpha))
        w_prev = w
        w = ca.mtimes(Rt, w_prev + Z0 * qd[i])
        wd = ca.mtimes(Rt, wd + Z0 * qdd[i] + ca.cross(w_prev, Z0 * qd[i]))
        vd = ca.cross(wd, ps) + ca.cross(w, ca.cross(w, ps)) + ca.mtimes(Rt, vd)
        out.append(LinkMotion(w, wd, vd, ps, ch.rel_R[i][2, :].T))
    return out


def rnea_backward_step(mo: LinkMotion, mass, com, inertia, f_next, m_next):
    """One inward step: the wrench ``(f_i, m_i)`` link i-1 exerts on link i at ``o_{i-1}``
    (frame i), given ``(f_next, m_next)`` that link i exerts on link i+1 at ``o_i``, already
    rotated into frame i. Returns ``(f_i, m_i, tau_i)``."""
    vcd = ca.cross(mo.wd, com) + ca.cross(mo.w, ca.cross(mo.w, com)) + mo.vd
    F = mass * vcd
    N = ca.mtimes(inertia, mo.wd) + ca.cross(mo.w, ca.mtimes(inertia, mo.w))
    m = m_next + ca.cross(mo.pstar, f_next) + ca.cross(mo.pstar + com, F) + N
    f = f_next + F
    return f, m, ca.dot(m, mo.axis)


def rnea(ch: Chain, qd: ca.SX, qdd: ca.SX) -> ca.SX:
    """Recursive Newton-Euler inverse dynamics (gravity included), link-frame form."""
    motion = rnea_forward(ch, qd, qdd)
    n = len(ch.links)
    f, m = ca.SX.zeros(3), ca.SX.zeros(3)
    tau: list[Any] = [None] * n
    for i in reversed(range(n)):
        if i + 1 < n:
            R_next = ch.rel_R[i + 1]
            f, m = ca.mtimes(R_next, f), ca.mtimes(R_next, m)
        L = ch.links[i]
        f, m, tau[i] = rnea_backward_step(motion[i], L.mass, L.com, L.inertia, f, m)
        tau[i] += L.armature * qdd[i]  # the rotor's inertia torque, reflected through the gear
    return ca.vertcat(*tau)


@dataclass(frozen=True)
class Symbols:
    q: ca.SX
    qd: ca.SX
    qdd: ca.SX
    tau: ca.SX
    w: ca.SX
    p: ca.SX


def symbols(n: int) -> Symbols:
    return Symbols(ca.SX.sym("q", n), ca.SX.sym("qd", n), ca.SX.sym("qdd", n), ca.SX.sym("tau", n),
                   ca.SX.sym("w", 6), ca.SX.sym("p", n_params(n)))


#: inputs and outputs of each named function, in the order the functions are listed
SIGNATURES = {
    "forward_kinematics": (("q", "p"), ("T",)),
    "jacobian": (("q", "p"), ("J",)),
    "kinetic_energy": (("q", "qd", "p"), ("T",)),
    "potential_energy": (("q", "p"), ("V",)),
    "mass_matrix": (("q", "p"), ("M",)),
    "mass_matrix_dot": (("q", "qd", "p"), ("Mdot",)),
    "coriolis_matrix": (("q", "qd", "p"), ("C",)),
    "gravity": (("q", "p"), ("G",)),
    "inverse_dynamics": (("q", "qd", "qdd", "w", "p"), ("tau",)),
    "inverse_dynamics_lagrange": (("q", "qd", "qdd", "w", "p"), ("tau",)),
    "forward_dynamics": (("q", "qd", "tau", "w", "p"), ("qdd",)),
}


def _expression(name: str, s: Symbols, ch: Chain, lag) -> ca.SX:
    """The output of function ``name``; ``lag()`` gives the Lagrangian terms (derived on first use)."""
    n = s.q.numel()
    if name == "forward_kinematics":
        return forward_kinematics(ch)
    if name == "jacobian":
        return geometric_jacobian(ch)
    if name == "coriolis_matrix":
        return coriolis_matrix(ch, s.qd)
    if name in ("kinetic_energy", "potential_energy", "mass_matrix", "mass_matrix_dot", "gravity"):
        key = {"kinetic_energy": "T", "potential_energy": "V", "mass_matrix": "M", "mass_matrix_dot": "Mdot",
               "gravity": "G"}[name]
        return lag()[key]
    Jtw = ca.mtimes(geometric_jacobian(ch).T, s.w)
    if name == "inverse_dynamics":
        return rnea(ch, s.qd, s.qdd) - Jtw
    if name == "inverse_dynamics_lagrange":
        L = lag()
        return ca.mtimes(L["M"], s.qdd) + L["Cqd"] + L["G"] - Jtw
    if name == "forward_dynamics":
        bias = rnea(ch, s.qd, ca.SX.zeros(n))  # C qd + G
        return ca.solve(lag()["M"], s.tau + Jtw - bias)
    raise KeyError(f"unknown dynamics function {name!r}; known: {list(SIGNATURES)}")


def build_functions(n: int, names=None) -> dict[str, ca.Function]:
    """The named ``casadi.Function`` objects of an ``n``-joint revolute arm (SX, common
    subexpressions merged): all of :data:`SIGNATURES`, or only ``names``. Only what the
    requested functions need is derived (the Lagrangian terms only for the functions that
    use them), so asking for the Newton-Euler inverse dynamics of a long arm stays cheap."""
    names = list(SIGNATURES) if names is None else list(names)
    unknown = [k for k in names if k not in SIGNATURES]
    if unknown:
        raise KeyError(f"unknown dynamics function(s) {unknown}; known: {list(SIGNATURES)}")
    s = symbols(n)
    ch = chain(s.q, s.p, n)
    terms: dict = {}

    def lag():
        if not terms:
            terms.update(lagrangian_terms(ch, s.q, s.qd))
        return terms

    sym = {"q": s.q, "qd": s.qd, "qdd": s.qdd, "tau": s.tau, "w": s.w, "p": s.p}
    out = {}
    for name in names:
        ins, outs = SIGNATURES[name]
        out[name] = ca.Function(name, [sym[k] for k in ins], [ca.densify(_expression(name, s, ch, lag))],
                                list(ins), list(outs), {"cse": True})
    return out
