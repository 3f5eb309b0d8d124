"""Building blocks of the evaluation graph: tubes, cycle kinematics, the sized Newton-Euler pass.

Each function takes CasADi SX and returns SX, so the graph builders in
:mod:`mixopt.evaluation.model` assemble the drive-sizing graph and the per-condition graph
from the same pieces; nothing here is written twice.

The inward (tool-to-base) Newton-Euler pass is the one implementation of the recursion in the
evaluation layer. It runs several *load columns* through one set of link inertias:

* a **full** column carries the link dynamics (inertial forces, gravity) plus an external
  force at the tool;
* a **static** column carries only an external force (no link mass), so it is the response
  of the arm, as a lever, to that force.

With the drives given (their masses fixed), the recursion is linear in the tool force, so the
torques and root wrenches at a mixing resistance ``L`` are exactly
``full(weight) + L * static(unit drag)``; one pass serves every load of the working envelope.
When the drives are sized instead, actuator ``j`` is sized from its own peak torque over all
columns and samples before it is placed on link ``j-1`` (exact, no fixed-point iteration).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca

from ..model import symbolic
from . import structure as st
from .cycle import CycleSamples, cycle_samples


@dataclass(frozen=True)
class Ops:
    """Peak, absolute value and positive part: exact, or smooth (``rho`` > 0) for gradients.

    Smooth peaks are Kreisselmeier-Steinhauser aggregates on a fixed reference ``scale`` of
    the quantity, ``KS = s + scale / rho * log(sum exp(rho (x_i - s) / scale))``; the shift
    ``s`` (the exact max) cancels analytically and only prevents overflow. KS exceeds the true
    max by at most ``scale * log(N) / rho``, and by much less when one sample dominates.

    ``lib`` is the module the operations come from: CasADi (the default, for the graphs) or
    numpy (``Ops(lib=np)``), so a formula written on ``Ops`` (such as :func:`drive_energy`)
    also runs, elementwise, on numpy arrays; the two share every name used here.
    """

    rho: float | ca.SX | None = None  # an SX symbol: rho is an input of the graph
    lib: Any = ca

    def max(self, xs, scale=1.0):
        xs = list(xs)
        shift = xs[0]
        for x in xs[1:]:
            shift = self.lib.fmax(shift, x)
        if self.rho is None:
            return shift
        return shift + scale / self.rho * self.lib.log(sum(self.lib.exp(self.rho * (x - shift) / scale) for x in xs))

    def min(self, xs, scale=1.0):
        return -self.max([-x for x in xs], scale)

    def abs(self, x, scale=1.0):
        return self.lib.fabs(x) if self.rho is None else self.lib.sqrt(x**2 + (1e-3 * scale) ** 2)

    def sign(self, x, scale=1.0):
        """``sign(x)``; smooth: ``x / |x|_smooth`` (width 1e-3 * scale)."""
        return self.lib.sign(x) if self.rho is None else x / self.abs(x, scale)

    def pos(self, x, scale=1.0):
        """max(0, x); smooth: softplus with a width of 1e-3 * scale."""
        if self.rho is None:
            return self.lib.fmax(x, 0)
        s = 1e-3 * scale
        return s * self.lib.log1p(self.lib.exp(-self.lib.fabs(x) / s)) + self.lib.fmax(x, 0)


@dataclass(frozen=True)
class Layout:
    """What of the base arm the evaluation graph bakes in as structure (with the segment count,
    it selects the compiled library): the unit direction of gravity and the turret joint's D-H
    row but its height ``d`` (a numeric input, the turret tube's length).

    Structure, not inputs, so that the default - gravity along ``-z``, the turret row ``(0,
    pi/2, d, 0)`` - builds the very graph it always did (zeros and ones fold away), and its
    outputs stay bit for bit; gravity's magnitude stays a numeric input.
    """

    gravity_direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    turret_a_m: float = 0.0
    turret_alpha_rad: float = math.pi / 2
    turret_theta_offset_rad: float = 0.0

    @property
    def up(self) -> tuple[float, ...]:
        """The direction heights are measured along (``-gravity``)."""
        return tuple(-u + 0.0 for u in self.gravity_direction)  # + 0.0: no signed zeros

    @property
    def straight_turret(self) -> bool:
        """The turret row of the default: no offset, the next axes turned horizontal."""
        return self.turret_a_m == 0.0 and self.turret_alpha_rad == math.pi / 2

    @property
    def turret_axis(self) -> tuple[float, float, float]:
        """The slew axis ``z_0`` in frame 1 (``Rx(alpha)^T z``): the turret tube's axis."""
        if self.straight_turret:
            return (0.0, 1.0, 0.0)
        return (0.0, math.sin(self.turret_alpha_rad), math.cos(self.turret_alpha_rad))

    def key(self) -> tuple:
        return (tuple(self.gravity_direction), self.turret_a_m, self.turret_alpha_rad, self.turret_theta_offset_rad)


DEFAULT_LAYOUT = Layout()


def scaled(direction, magnitude) -> ca.SX:
    """``magnitude * direction`` (a constant unit vector), zeros and unit entries folded exactly."""
    return ca.vertcat(*[_times(u, magnitude) for u in direction])


def _times(u: float, x):
    if u == 0.0:
        return 0
    if u == 1.0:
        return x
    if u == -1.0:
        return -x
    return u * x


def along(v, direction):
    """``direction . v`` for a constant unit ``direction`` (an axis picks the entry itself)."""
    terms = [_times(u, v[i]) for i, u in enumerate(direction) if u != 0.0]
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def quadratic(C, direction):
    """``direction^T C direction`` for a constant unit ``direction`` (an axis picks ``C_kk``)."""
    nz = [i for i, u in enumerate(direction) if u != 0.0]
    if len(nz) == 1 and abs(direction[nz[0]]) == 1.0:
        return C[nz[0], nz[0]]
    u = ca.DM(list(direction))
    return ca.mtimes([u.T, C, u])


def tubes(X: dict, K: dict, n_seg: int, layout: Layout = DEFAULT_LAYOUT) -> list[dict]:
    """Turret (index 0) and segments: geometry, material, section properties, mass, axis, COM.

    Link frames: the turret lies along the slew axis, ``layout.turret_axis`` in frame 1 (spans
    ``[-d, 0]`` along it from the turret top ``(-a, 0, 0)``; the offset ``a`` is a rigid
    bracket); segment ``i`` along ``x_i`` (spans ``[-a, 0]``). ``axis`` is the tube's axis in
    its link frame, ``axis_index`` the coordinate it lies along (None: oblique).
    """
    out = [dict(L=K["turret_height_m"], D=K["turret_outer_diameter_m"], t=K["turret_wall_thickness_m"],
                rho=K["turret_density_kg_per_m3"], E=K["turret_youngs_modulus_pa"], G=K["turret_shear_modulus_pa"],
                yld=K["turret_yield_strength_pa"], cost=K["turret_relative_cost_per_kg"])]
    for s in range(n_seg):
        out.append(dict(L=X[f"length_m_{s}"], D=X[f"outer_diameter_m_{s}"], t=X[f"wall_thickness_m_{s}"],
                        rho=X[f"density_kg_per_m3_{s}"], E=X[f"youngs_modulus_pa_{s}"],
                        G=X[f"shear_modulus_pa_{s}"], yld=X[f"yield_strength_pa_{s}"],
                        cost=X[f"relative_cost_per_kg_{s}"]))
    for i, tb in enumerate(out):
        tb["A"], tb["I"], tb["J"], tb["ro"], tb["ri"] = st.section(tb["D"], tb["t"])
        tb["m_material"] = tb["rho"] * tb["A"] * tb["L"]
        # what the segment carries (a pump boom's concrete-filled pipe) weighs and moves with
        # it, distributed as the tube; it adds no stiffness, strength or material cost
        tb["m"] = tb["m_material"] if i == 0 else tb["m_material"] + K[f"line_mass_kg_per_m_{i - 1}"] * tb["L"]
    e = layout.turret_axis
    out[0]["axis"] = e
    if layout.straight_turret:
        out[0]["axis_index"], out[0]["com"] = 1, ca.vertcat(0, -out[0]["L"] / 2, 0)
    else:
        out[0]["axis_index"] = None
        out[0]["com"] = ca.vertcat(-layout.turret_a_m, 0, 0) - out[0]["L"] / 2 * ca.DM(list(e))
    for tb in out[1:]:
        tb["axis"], tb["axis_index"], tb["com"] = (1.0, 0.0, 0.0), 0, ca.vertcat(-tb["L"] / 2, 0, 0)
    return out


def tube_inertia(tb: dict) -> ca.SX:
    """A tube's 3x3 inertia about its COM in its link frame (any axis direction)."""
    if tb["axis_index"] is not None:
        return st.tube_inertia_about_com(tb["m"], tb["L"], tb["ro"], tb["ri"], tb["axis_index"])
    axial = tb["m"] * (tb["ro"] ** 2 + tb["ri"] ** 2) / 2
    transverse = tb["m"] * (3 * (tb["ro"] ** 2 + tb["ri"] ** 2) + tb["L"] ** 2) / 12
    e = ca.DM(list(tb["axis"]))
    ee = ca.mtimes(e, e.T)
    return transverse * (ca.DM.eye(3) - ee) + axial * ee


def dh_rows(tbs: list[dict], layout: Layout = DEFAULT_LAYOUT) -> list[tuple]:
    """``(a, alpha, d, theta_offset)`` per joint: slew about the turret axis (the base arm's row,
    its height the turret's length), then pitch joints along the tubes."""
    turret = (layout.turret_a_m, layout.turret_alpha_rad, tbs[0]["L"], layout.turret_theta_offset_rad)
    return [turret] + [(tbs[i]["L"], 0, 0, 0) for i in range(1, len(tbs))]


def gravity(K: dict, layout: Layout = DEFAULT_LAYOUT) -> ca.SX:
    """Gravity in the base frame: the layout's direction times the numeric magnitude."""
    return scaled(layout.gravity_direction, K["gravity_m_per_s2"])


def parameter_vector(K: dict, dh: list[tuple], inertials: list | None = None,
                     layout: Layout = DEFAULT_LAYOUT) -> ca.SX:
    """The dynamics parameter vector (:mod:`mixopt.spec.arm` layout): kinematic rows with unit
    placeholder inertias, or the given ``(mass, com, inertia)`` per link; no armature (the
    evaluation's drives are sized from torques, their rotors are not modelled)."""
    rows = [gravity(K, layout), ca.SX.zeros(3)]
    for i, (a, alpha, d, offset) in enumerate(dh):
        if inertials is None:
            rows.append(ca.vertcat(a, alpha, d, offset, 1, 0, 0, 0, 1, 1, 1, 0, 0, 0, 0))
        else:
            mass, com, inertia = inertials[i]
            rows.append(ca.vertcat(a, alpha, d, offset, mass, com, inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                   inertia[0, 1], inertia[0, 2], inertia[1, 2], 0))
    return ca.vertcat(*rows)


@dataclass
class CycleKinematics:
    """Everything about the mixing cycle at one boom angle that does not depend on masses or loads."""

    cycle: CycleSamples
    chains: list
    motion: list  # RNEA forward pass per sample
    jacobians: list  # 6 x n per sample
    tool_velocity: list  # (3,) per sample
    speed: list  # regularised |v| per sample
    dt: ca.SX
    p_kin: ca.SX

    @property
    def samples(self) -> int:
        return len(self.chains)


def cycle_kinematics(samples: int, n: int, joint_range, boom_angle, K: dict, p_kin) -> CycleKinematics:
    cyc = cycle_samples(samples, n, joint_range, boom_angle, K)
    chains = [symbolic.chain(cyc.q[k], p_kin, n) for k in range(samples)]
    motion = [symbolic.rnea_forward(chains[k], cyc.qd[k], cyc.qdd[k]) for k in range(samples)]
    jac = [symbolic.geometric_jacobian(ch) for ch in chains]
    v = [ca.mtimes(jac[k][:3, :], cyc.qd[k]) for k in range(samples)]
    eps_v = K["drag_regularisation_m_per_s"]
    speed = [ca.sqrt(ca.sumsqr(vk) + eps_v**2) for vk in v]
    return CycleKinematics(cyc, chains, motion, jac, v, speed, K["period_s"] / samples, p_kin)


def unit_drag(kin: CycleKinematics, K: dict) -> list:
    """Tool force per sample for a mean mixing resistance of 1 N: opposes the velocity, varies
    as ``1 + variation * shape``."""
    return [-(1 + K["mixing_resistance_variation"] * kin.cycle.load_shape[k]) * kin.tool_velocity[k] / kin.speed[k]
            for k in range(kin.samples)]


def weight_force(concrete_weight_n, layout: Layout = DEFAULT_LAYOUT) -> ca.SX:
    """The concrete's weight on the tool: along gravity."""
    return scaled(layout.gravity_direction, concrete_weight_n)


def actuator_mass(rated, K: dict):
    """Catalogue fit ``m = base + c * rated^exponent`` (kg, N m)."""
    return K["actuator_mass_base_kg"] + K["actuator_mass_coefficient"] * rated ** K["actuator_mass_exponent"]


def link_inertial(i: int, tbs: list[dict], act_mass_next, K: dict):
    """Link ``i``: its tube plus the actuator of joint ``i+1`` (a solid sphere at the joint) or,
    on the last link, the mixing head."""
    tb = tbs[i]
    parts = [(tb["m"], tb["com"], tube_inertia(tb))]
    if i + 1 < len(tbs):
        r_a = (3 * act_mass_next / (4 * math.pi * K["actuator_density_kg_per_m3"])) ** (1 / 3)
        parts.append((act_mass_next, ca.SX.zeros(3), ca.SX.eye(3) * 0.4 * act_mass_next * r_a**2))
    else:
        parts.append((K["head_mass_kg"], ca.SX.zeros(3), ca.SX.eye(3) * 0.4 * K["head_mass_kg"]
                      * K["head_radius_m"] ** 2))
    return st.lump(parts)


@dataclass
class InwardPass:
    """Torques and root wrenches per load column (``[column][joint][sample]``), and the drives."""

    tau: list
    root_f: list
    root_m: list
    rated: list  # rated torque per joint (N m)
    peak: list  # peak |torque| per joint over all columns and samples (sized pass only)
    act_mass: list
    inertials: list  # (mass, com, inertia) per link


def inward_pass(kin_list: list[CycleKinematics], tbs: list[dict], K: dict, ops: Ops,
                columns: list[tuple[list, bool]], rated=None) -> InwardPass:
    """Newton-Euler from the tool inward over one or more boom angles and load columns.

    ``columns[c] = (forces, full)``: ``forces[a][k]`` is the tool force (base frame) at angle
    ``a``, sample ``k``; ``full`` says whether the column carries the link dynamics. ``rated``:
    the drives as built (rated torque per joint); None sizes them on the way, each from its
    own peak torque over every angle, column and sample.
    """
    n = len(tbs)
    n_col = len(columns)
    S = [kin.samples for kin in kin_list]
    # state per (column, angle, sample): wrench exerted on the outer body, in frame i
    f_in = [[[-ca.mtimes(kin_list[a].chains[k].R[-1].T, columns[c][0][a][k]) for k in range(S[a])]
             for a in range(len(kin_list))] for c in range(n_col)]
    m_in = [[[ca.SX.zeros(3) for _ in range(S[a])] for a in range(len(kin_list))] for c in range(n_col)]
    tau: list[list[Any]] = [[None] * n for _ in range(n_col)]
    root_f: list[list[Any]] = [[None] * n for _ in range(n_col)]
    root_m: list[list[Any]] = [[None] * n for _ in range(n_col)]
    none_n: list[Any] = [None] * n  # SX entries, filled by the inward pass
    rated_out, peak, act_mass, inertials = list(none_n), list(none_n), list(none_n), list(none_n)
    zero3, zero33 = ca.SX.zeros(3), ca.SX.zeros(3, 3)
    for i in reversed(range(n)):
        mass, com, inertia = link_inertial(i, tbs, act_mass[i + 1] if i + 1 < n else None, K)
        inertials[i] = (mass, com, inertia)
        for c, (_, full) in enumerate(columns):
            tau[c][i], root_f[c][i], root_m[c][i] = [], [], []
            for a, kin in enumerate(kin_list):
                t_a, f_a, m_a = [], [], []
                for k in range(S[a]):
                    if i + 1 < n:
                        R_next = kin.chains[k].rel_R[i + 1]
                        f_next, m_next = ca.mtimes(R_next, f_in[c][a][k]), ca.mtimes(R_next, m_in[c][a][k])
                    else:
                        f_next, m_next = f_in[c][a][k], m_in[c][a][k]
                    if full:
                        step = symbolic.rnea_backward_step(kin.motion[k][i], mass, com, inertia, f_next, m_next)
                    else:
                        step = symbolic.rnea_backward_step(kin.motion[k][i], 0, zero3, zero33, f_next, m_next)
                    f_in[c][a][k], m_in[c][a][k], tq = step
                    t_a.append(tq)
                    f_a.append(f_in[c][a][k])
                    m_a.append(m_in[c][a][k])
                tau[c][i].append(t_a)
                root_f[c][i].append(f_a)
                root_m[c][i].append(m_a)
        if rated is None:
            peak[i] = ops.max([ops.abs(t, 100.0) for c in range(n_col) for t_a in tau[c][i] for t in t_a], 1000.0)
            rated_out[i] = K["sizing_margin"] * peak[i]
        else:
            rated_out[i] = rated[i]
        act_mass[i] = actuator_mass(rated_out[i], K)
    return InwardPass(tau, root_f, root_m, rated_out, peak, act_mass, inertials)


def tool_compliance(kin: CycleKinematics, k: int, tbs: list[dict], k_joint: list, K: dict,
                    layout: Layout = DEFAULT_LAYOUT) -> ca.SX:
    """3x3 tool-point compliance (m/N) at sample ``k``: tubes by the unit-load method plus the
    joint compliance ``J_v K^-1 J_v^T``. The turret runs from the base to its top, ``a`` short
    of ``o_1`` along ``x_1`` (the bracket is rigid)."""
    ch = kin.chains[k]
    tool = ch.o[-1]
    ends = list(ch.o)
    if layout.turret_a_m != 0.0:
        ends[1] = ch.o[1] - layout.turret_a_m * ch.R[1][:, 0]
    Cm = ca.SX.zeros(3, 3)
    for i, tb in enumerate(tbs):
        Cm += st.segment_compliance(ch.o[i], ends[i + 1], tool, tb["E"], tb["G"], tb["A"], tb["I"], tb["J"],
                                    K["shear_coefficient"])
    Jv = kin.jacobians[k][:3, :]
    for j in range(len(tbs)):
        Cm += ca.mtimes(Jv[:, j], Jv[:, j].T) / k_joint[j]
    return Cm


def nominal_tool_position(kin: CycleKinematics, K: dict, n: int) -> ca.SX:
    """Tool position at the cycle's nominal pose (slew centred, kneading terms removed)."""
    q0 = kin.cycle.q[0]
    q_nom = ca.vertcat(0, *[q0[j] - K[f"knead_amplitude_rad_{j}"] * ca.sin(K[f"knead_phase_rad_{j}"])
                            for j in range(1, n)])
    return symbolic.chain(q_nom, kin.p_kin, n).o[-1]


def drive_energy(tau_hist: list, qd_hist: list, rated: list, K: dict, dt, ops: Ops):
    """Electrical input over the cycle (J): joint friction, gear losses both ways, copper loss
    ~ tau^2, no regeneration. ``tau_hist[j][k]``, ``qd_hist[k][j]``. The drive supplies the
    joint friction ``b qd + tau_c sign(qd)`` on top of the link torque."""
    eta = K["gear_efficiency"]
    energy = 0
    for k in range(len(qd_hist)):
        for j in range(len(rated)):
            qd = qd_hist[k][j]
            tau = (tau_hist[j][k] + K[f"viscous_friction_nm_s_per_rad_{j}"] * qd
                   + K[f"coulomb_friction_nm_{j}"] * ops.sign(qd, 0.1))
            p_mech = tau * qd
            p_motor = ops.pos(p_mech, 100.0) / eta - ops.pos(-p_mech, 100.0) * eta
            p_cu = K["copper_loss_w_per_nm"] * tau ** 2 / rated[j]
            energy += ops.pos(p_motor + p_cu, 100.0) * dt
    return energy


def dunkerley_inverse_w2(kin: CycleKinematics, k: int, M, compliance) -> ca.SX:
    """``trace(C Lambda)`` at sample ``k``: Dunkerley's bound ``1/w1^2 <= trace(C Lambda)`` on
    the tool-point lumped model (``Lambda`` the tool-point inertia)."""
    Jv = kin.jacobians[k][:3, :]
    A = ca.mtimes(Jv, ca.solve(M, Jv.T))  # inverse of the tool-point inertia
    return ca.trace(ca.solve(A, compliance))


__all__ = ["DEFAULT_LAYOUT", "CycleKinematics", "InwardPass", "Layout", "Ops", "actuator_mass", "along",
           "cycle_kinematics", "dh_rows", "drive_energy", "dunkerley_inverse_w2", "gravity", "inward_pass",
           "link_inertial", "nominal_tool_position", "parameter_vector", "quadratic", "scaled", "tool_compliance",
           "tube_inertia", "tubes", "unit_drag", "weight_force"]
