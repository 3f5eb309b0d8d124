"""The design-evaluation graph: one design in, every metric and constraint out.

For one candidate (segment geometry and materials, the joint-angle range) and one working
condition, the graph

1. builds the arm's D-H rows from the segment lengths (turret and head fixed);
2. samples the mixing cycle (:mod:`mixopt.evaluation.cycle`) at ``N`` instants;
3. runs Newton-Euler over all samples, *from the tool inward*: the torque history of joint
   ``j`` depends only on the links beyond it, so actuator ``j`` is sized from its own peak
   torque (rated = margin x peak, mass from the catalogue fit) before it is placed on link
   ``j-1`` and the recursion moves in; no fixed-point iteration is needed;
4. reads each tube's root wrench from the same recursion and turns it into von Mises stress;
5. assembles the tool-point compliance (tubes by the unit-load method plus gear compliance
   ``J_v K^-1 J_v^T``) at every sample and takes the stiffness along the load direction;
6. integrates electrical input power (gear losses both ways, copper loss, no regeneration)
   and the useful work done on the concrete;
7. estimates the first natural frequency (Dunkerley's lower bound on the tool-point
   lumped model, ``1/w1^2 <= trace(C Lambda)``) at four poses of the cycle.

Peaks over the cycle are exact maxima by default; ``smooth=rho`` replaces every max by a
Kreisselmeier-Steinhauser aggregate and every ``|x|`` / ``max(0, x)`` by a smooth version,
for the gradient-based solver (issue: SQP needs C^1 functions).

Input vectors (layouts given by the ``*_NAMES`` tuples below): ``design`` (geometry and
material properties per segment, joint range), ``condition`` (working condition) and
``constants`` (model constants from :class:`~mixopt.evaluation.config.EvaluationConfig` and
the fixed parts of the arm). Everything numeric is an input, so one compiled library serves
every configuration of the same topology (segments, samples).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca

from ..model import symbolic
from ..model.dynamics import symbolic_functions
from ..spec.arm import n_params
from . import structure as st
from .cycle import cycle_samples

SEGMENT_GEOMETRY = ("length_m", "outer_diameter_m", "wall_thickness_m")
SEGMENT_MATERIAL = ("density_kg_per_m3", "youngs_modulus_pa", "shear_modulus_pa", "yield_strength_pa",
                    "relative_cost_per_kg")
CONDITION_NAMES = ("mixing_resistance_mean_n", "concrete_weight_n", "boom_angle_rad")
FIXED_NAMES = ("turret_height_m", "turret_outer_diameter_m", "turret_wall_thickness_m", "turret_density_kg_per_m3",
               "turret_youngs_modulus_pa", "turret_shear_modulus_pa", "turret_yield_strength_pa",
               "turret_relative_cost_per_kg", "head_mass_kg", "head_radius_m")
MODEL_NAMES = ("period_s", "mixing_resistance_variation", "drag_regularisation_m_per_s",
               "max_tool_load_n", "gear_efficiency", "copper_loss_w_per_nm", "sizing_margin",
               "max_rated_torque_nm", "actuator_mass_base_kg", "actuator_mass_coefficient",
               "actuator_mass_exponent", "joint_stiffness_per_rated_torque", "shear_coefficient",
               "actuator_density_kg_per_m3", "min_safety_factor", "max_joint_speed_rad_per_s", "max_deflection_mm",
               "frequency_ratio", "material_cost_budget_abs", "required_reach_m", "max_tip_height_m")


def design_names(n_seg: int) -> tuple[str, ...]:
    geo = tuple(f"{k}_{s}" for s in range(n_seg) for k in SEGMENT_GEOMETRY)
    mat = tuple(f"{k}_{s}" for s in range(n_seg) for k in SEGMENT_MATERIAL)
    return geo + ("joint_range_rad",) + mat


def cycle_names(n_joints: int) -> tuple[str, ...]:
    """Per-joint cycle constants: nominal angles of the middle pitch joints, kneading amplitudes and phases."""
    return (tuple(f"nominal_rad_{j}" for j in range(2, n_joints - 1))
            + tuple(f"knead_amplitude_rad_{j}" for j in range(n_joints))
            + tuple(f"knead_phase_rad_{j}" for j in range(n_joints)))


def constant_names(n_seg: int) -> tuple[str, ...]:
    return FIXED_NAMES + MODEL_NAMES + cycle_names(n_seg + 1)


def metric_names(n_seg: int) -> tuple[str, ...]:
    n = n_seg + 1
    return (("mass_kg", "tube_mass_kg", "actuator_mass_kg", "stiffness_n_per_mm", "min_safety_factor",
             "strength_margin_mpa", "energy_j", "useful_work_j", "efficiency_pct", "f1_hz", "deflection_mm",
             "material_cost", "max_joint_speed_rad_per_s", "worst_direction_stiffness_n_per_mm", "reach_m", "tip_height_m")
            + tuple(f"peak_torque_nm_{j}" for j in range(n))
            + tuple(f"rated_torque_nm_{j}" for j in range(n))
            + tuple(f"actuator_mass_kg_{j}" for j in range(n))
            + tuple(f"peak_stress_mpa_{t}" for t in range(n_seg + 1)))


def constraint_names(n_seg: int) -> tuple[str, ...]:
    return (tuple(f"torque_limit_{j}" for j in range(n_seg + 1))
            + ("joint_speed", "safety_factor", "deflection", "natural_frequency", "material_cost", "reach",
               "tip_height"))


@dataclass(frozen=True)
class Ops:
    """Peak, absolute value and positive part: exact, or smooth (``rho`` > 0) for gradients.

    Smooth peaks are Kreisselmeier-Steinhauser aggregates on a fixed reference ``scale`` of
    the quantity, ``KS = s + scale / rho * log(sum exp(rho (x_i - s) / scale))``; the shift
    ``s`` (the exact max) cancels analytically and only prevents overflow. KS exceeds the true
    max by at most ``scale * log(N) / rho``, and by much less when one sample dominates.
    """

    rho: float | None = None

    def max(self, xs, scale=1.0):
        xs = list(xs)
        shift = xs[0]
        for x in xs[1:]:
            shift = ca.fmax(shift, x)
        if self.rho is None:
            return shift
        return shift + scale / self.rho * ca.log(sum(ca.exp(self.rho * (x - shift) / scale) for x in xs))

    def min(self, xs, scale=1.0):
        return -self.max([-x for x in xs], scale)

    def abs(self, x, scale=1.0):
        return ca.fabs(x) if self.rho is None else ca.sqrt(x**2 + (1e-3 * scale) ** 2)

    def pos(self, x, scale=1.0):
        """max(0, x); smooth: softplus with a width of 1e-3 * scale."""
        if self.rho is None:
            return ca.fmax(x, 0)
        s = 1e-3 * scale
        return s * ca.log1p(ca.exp(-ca.fabs(x) / s)) + ca.fmax(x, 0)


def build_evaluation(n_seg: int, samples: int, *, smooth: float | None = None,
                     dynamics_only: bool = False) -> ca.Function:
    """The evaluation ``casadi.Function`` ``(design, condition, constants) -> (metrics, constraints)``.

    ``dynamics_only`` stops after the sized Newton-Euler pass and returns the peak torques
    (for the cost split of ``benchmarks/perf_eval``).
    """
    ops = Ops(smooth)
    n = n_seg + 1
    x = ca.SX.sym("design", len(design_names(n_seg)))
    cond = ca.SX.sym("condition", len(CONDITION_NAMES))
    c = ca.SX.sym("constants", len(constant_names(n_seg)))
    X = dict(zip(design_names(n_seg), ca.vertsplit(x)))
    W = dict(zip(CONDITION_NAMES, ca.vertsplit(cond)))
    K = dict(zip(constant_names(n_seg), ca.vertsplit(c)))

    # -- tubes: turret (index 0) + segments ---------------------------------------------
    tubes = [dict(L=K["turret_height_m"], D=K["turret_outer_diameter_m"], t=K["turret_wall_thickness_m"],
                  rho=K["turret_density_kg_per_m3"], E=K["turret_youngs_modulus_pa"], G=K["turret_shear_modulus_pa"],
                  yld=K["turret_yield_strength_pa"], cost=K["turret_relative_cost_per_kg"])]
    for s in range(n_seg):
        tubes.append(dict(L=X[f"length_m_{s}"], D=X[f"outer_diameter_m_{s}"], t=X[f"wall_thickness_m_{s}"],
                          rho=X[f"density_kg_per_m3_{s}"], E=X[f"youngs_modulus_pa_{s}"],
                          G=X[f"shear_modulus_pa_{s}"], yld=X[f"yield_strength_pa_{s}"],
                          cost=X[f"relative_cost_per_kg_{s}"]))
    for tb in tubes:
        tb["A"], tb["I"], tb["J"], tb["ro"], tb["ri"] = st.section(tb["D"], tb["t"])
        tb["m"] = tb["rho"] * tb["A"] * tb["L"]
        # link i: turret along y_1 (spans [-d, 0]); segments along x_i (span [-a, 0])
    tubes[0]["axis"], tubes[0]["com"] = 1, ca.vertcat(0, -tubes[0]["L"] / 2, 0)
    for tb in tubes[1:]:
        tb["axis"], tb["com"] = 0, ca.vertcat(-tb["L"] / 2, 0, 0)

    # -- kinematic parameter vector (D-H rows; inertias are filled during sizing) --------
    gravity = ca.vertcat(0, 0, -9.81)
    p_rows = [gravity, ca.SX.zeros(3)]
    dh = [(0, math.pi / 2, tubes[0]["L"])] + [(tubes[i]["L"], 0, 0) for i in range(1, n)]
    for a, alpha, d in dh:
        p_rows.append(ca.vertcat(a, alpha, d, 0, 1, 0, 0, 0, 1, 1, 1, 0, 0, 0))
    p_kin = ca.vertcat(*p_rows)

    # -- mixing cycle --------------------------------------------------------------------
    cyc = cycle_samples(samples, n, X["joint_range_rad"], W["boom_angle_rad"], K)
    dt = K["period_s"] / samples
    chains = [symbolic.chain(cyc.q[k], p_kin, n) for k in range(samples)]
    motion = [symbolic.rnea_forward(chains[k], cyc.qd[k], cyc.qdd[k]) for k in range(samples)]

    # tool velocity and external force (drag opposing the velocity, concrete weight)
    f_ext, v_tool = [], []
    eps_v = K["drag_regularisation_m_per_s"]
    for k, ch in enumerate(chains):
        J = symbolic.geometric_jacobian(ch)
        v = ca.mtimes(J[:3, :], cyc.qd[k])
        speed = ca.sqrt(ca.sumsqr(v) + eps_v**2)
        drag = W["mixing_resistance_mean_n"] * (1 + K["mixing_resistance_variation"] * cyc.load_shape[k])
        f_ext.append(-drag * v / speed + ca.vertcat(0, 0, -W["concrete_weight_n"]))
        v_tool.append((v, speed, drag, J))

    # -- Newton-Euler from the tool inward, sizing each actuator on the way ----------------
    tau = [[None] * samples for _ in range(n)]
    root_f = [[None] * samples for _ in range(n)]
    root_m = [[None] * samples for _ in range(n)]
    f_in = [-ca.mtimes(chains[k].R[-1].T, f_ext[k]) for k in range(samples)]  # on the environment, frame n
    m_in = [ca.SX.zeros(3) for _ in range(samples)]
    peak, rated, act_mass = [None] * n, [None] * n, [None] * n
    link_inertial = [None] * n
    act_rho = K["actuator_density_kg_per_m3"]

    def size_actuator(j):
        peak[j] = ops.max([ops.abs(tau[j][k], 100.0) for k in range(samples)], 1000.0)
        rated[j] = K["sizing_margin"] * peak[j]
        act_mass[j] = K["actuator_mass_base_kg"] + K["actuator_mass_coefficient"] * rated[j] ** K[
            "actuator_mass_exponent"]

    for i in reversed(range(n)):
        tb = tubes[i]
        parts = [(tb["m"], tb["com"], st.tube_inertia_about_com(tb["m"], tb["L"], tb["ro"], tb["ri"], tb["axis"]))]
        if i + 1 < n:
            m_a = act_mass[i + 1]
            r_a = (3 * m_a / (4 * math.pi * act_rho)) ** (1 / 3)
            parts.append((m_a, ca.SX.zeros(3), ca.SX.eye(3) * 0.4 * m_a * r_a**2))
        else:
            parts.append((K["head_mass_kg"], ca.SX.zeros(3), ca.SX.eye(3) * 0.4 * K["head_mass_kg"]
                          * K["head_radius_m"] ** 2))
        mass, com, inertia = st.lump(parts)
        link_inertial[i] = (mass, com, inertia)
        for k in range(samples):
            if i + 1 < n:
                R_next = chains[k].rel_R[i + 1]
                f_next, m_next = ca.mtimes(R_next, f_in[k]), ca.mtimes(R_next, m_in[k])
            else:
                f_next, m_next = f_in[k], m_in[k]
            f_in[k], m_in[k], tau[i][k] = symbolic.rnea_backward_step(motion[k][i], mass, com, inertia,
                                                                      f_next, m_next)
            root_f[i][k], root_m[i][k] = f_in[k], m_in[k]
        size_actuator(i)
    if dynamics_only:
        return ca.Function(f"dynamics_{n_seg}seg_{samples}s", [x, cond, c], [ca.vertcat(*peak)],
                           ["design", "condition", "constants"], ["peak_torque"], {"cse": True})

    # -- strength --------------------------------------------------------------------------
    peak_stress, margins, sfs = [], [], []
    for i, tb in enumerate(tubes):
        axis = ca.vertcat(0, 1, 0) if tb["axis"] == 1 else ca.vertcat(1, 0, 0)
        s_max = ops.max([st.von_mises_root(root_f[i][k], root_m[i][k], axis, tb["A"], tb["I"], tb["J"], tb["ro"])
                         for k in range(samples)], 1e7)
        peak_stress.append(s_max)
        margins.append((tb["yld"] - s_max) / 1e6)
        sfs.append(tb["yld"] / s_max)
    # the strength objective covers the designed segments; the fixed turret (always Q345)
    # is checked by the safety-factor constraint with the rest
    strength_margin = ops.min(margins[1:], 100.0)
    min_sf = ops.min(sfs, 1.0)

    # -- stiffness ----------------------------------------------------------------------------
    # Static stiffness along the static load (gravity: the concrete's weight, and the vertical
    # test load of a static load test), worst pose of the cycle. The deflection limit takes
    # the maximum tool load along the worst of the arm's three working directions - vertical,
    # radial and tangential (slew) - which co-rotate with the slew, so that their compliances
    # are smooth in time; the mixing load's own direction swings quickly where the slew
    # reverses, and its worst case would need hundreds of samples to resolve.
    k_joint = [K["joint_stiffness_per_rated_torque"] * rated[j] for j in range(n)]
    compliances, comp_vertical, comp_dirs = [], [], []
    for k, ch in enumerate(chains):
        tool = ch.o[-1]
        Cm = ca.SX.zeros(3, 3)
        for i, tb in enumerate(tubes):
            Cm += st.segment_compliance(ch.o[i], ch.o[i + 1], tool, tb["E"], tb["G"], tb["A"], tb["I"], tb["J"],
                                        K["shear_coefficient"])
        Jv = v_tool[k][3][:3, :]
        for j in range(n):
            Cm += ca.mtimes(Jv[:, j], Jv[:, j].T) / k_joint[j]
        compliances.append(Cm)
        comp_vertical.append(Cm[2, 2])
        radial = ca.vertcat(ca.cos(cyc.q[k][0]), ca.sin(cyc.q[k][0]), 0)
        tangential = ca.vertcat(-ca.sin(cyc.q[k][0]), ca.cos(cyc.q[k][0]), 0)
        comp_dirs += [Cm[2, 2], ca.mtimes([radial.T, Cm, radial]), ca.mtimes([tangential.T, Cm, tangential])]
    stiffness = 1e-3 / ops.max(comp_vertical, 1e-6)  # N/mm
    worst_compliance = ops.max(comp_dirs, 1e-6)  # m/N
    worst_direction_stiffness = 1e-3 / worst_compliance
    deflection_mm = K["max_tool_load_n"] * worst_compliance * 1e3

    # -- workspace: the tool must reach the pan at the nominal pose -----------------------------
    q_nom = ca.vertcat(0, *[cyc.q[0][j] - K[f"knead_amplitude_rad_{j}"] * ca.sin(K[f"knead_phase_rad_{j}"])
                            for j in range(1, n)])
    tool_nom = symbolic.chain(q_nom, p_kin, n).o[-1]
    reach = ca.sqrt(tool_nom[0] ** 2 + tool_nom[1] ** 2)
    tip_height = tool_nom[2]

    # -- energy -------------------------------------------------------------------------------
    eta = K["gear_efficiency"]
    energy, useful = 0, 0
    for k in range(samples):
        for j in range(n):
            p_mech = tau[j][k] * cyc.qd[k][j]
            p_motor = ops.pos(p_mech, 100.0) / eta - ops.pos(-p_mech, 100.0) * eta
            p_cu = K["copper_loss_w_per_nm"] * tau[j][k] ** 2 / rated[j]
            energy += ops.pos(p_motor + p_cu, 100.0) * dt
        v, speed, drag, _ = v_tool[k]
        useful += drag * ca.sumsqr(v) / speed * dt
    efficiency = 100 * useful / (energy + 1e-9)

    # -- first natural frequency (Dunkerley, tool-point lumped model) -------------------------
    p_full = [gravity, ca.SX.zeros(3)]
    for i, (a, alpha, d) in enumerate(dh):
        mass, com, inertia = link_inertial[i]
        p_full.append(ca.vertcat(a, alpha, d, 0, mass, com, inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                 inertia[0, 1], inertia[0, 2], inertia[1, 2]))
    p_full = ca.vertcat(*p_full)
    assert p_full.numel() == n_params(n)
    fM = symbolic_functions(n)["mass_matrix"]
    inv_w2 = []
    for k in range(0, samples, max(1, samples // 4)):
        M = fM(cyc.q[k], p_full)
        Jv = v_tool[k][3][:3, :]
        A = ca.mtimes(Jv, ca.solve(M, Jv.T))  # inverse of the tool-point inertia
        inv_w2.append(ca.trace(ca.solve(A, compliances[k])))
    f1 = 1 / (2 * math.pi * ca.sqrt(ops.max(inv_w2, 1e-3)))

    # -- totals and constraints -------------------------------------------------------------
    tube_mass = sum(tb["m"] for tb in tubes)
    actuator_mass = sum(act_mass)
    mass = tube_mass + actuator_mass + K["head_mass_kg"]
    cost = sum(tb["m"] * tb["cost"] for tb in tubes)
    speeds = [ops.abs(cyc.qd[k][j], 0.1) for k in range(samples) for j in range(n)]
    max_speed = ops.max(speeds, 1.0)
    f_op = 3 / K["period_s"]
    metrics = [mass, tube_mass, actuator_mass, stiffness, min_sf, strength_margin, energy, useful, efficiency, f1,
               deflection_mm, cost, max_speed, worst_direction_stiffness, reach, tip_height, *peak, *rated, *act_mass,
               *[s / 1e6 for s in peak_stress]]
    constraints = [*[r / K["max_rated_torque_nm"] - 1 for r in rated],
                   max_speed / K["max_joint_speed_rad_per_s"] - 1,
                   1 - min_sf / K["min_safety_factor"],
                   deflection_mm / K["max_deflection_mm"] - 1,
                   1 - f1 / (K["frequency_ratio"] * f_op),
                   cost / K["material_cost_budget_abs"] - 1,
                   1 - reach / K["required_reach_m"],
                   tip_height - K["max_tip_height_m"]]
    assert len(metrics) == len(metric_names(n_seg)) and len(constraints) == len(constraint_names(n_seg))
    name = f"evaluate_{n_seg}seg_{samples}s" + ("" if smooth is None else "_smooth")
    return ca.Function(name, [x, cond, c], [ca.vertcat(*metrics), ca.vertcat(*constraints)],
                       ["design", "condition", "constants"], ["metrics", "constraints"], {"cse": True})
