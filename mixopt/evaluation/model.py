"""The design-evaluation graphs: drive sizing over the working envelope, and one working condition.

A design (segment geometry and materials, the joint-angle range) is evaluated in two compiled
graphs built from the pieces in :mod:`mixopt.evaluation.mechanics`:

1. :func:`build_sizing` - ``(design, sizing, constants) -> rated``: the sized Newton-Euler
   pass over the mixing cycle at every boom angle of the envelope and at both ends of its
   load range; each actuator is sized from its own peak torque (rated = margin x peak). The
   peak of ``|tau_0 + L tau_1|`` over ``L`` in ``[L_lo, L_hi]`` is at an end (a convex
   function of ``L``), so the drives carry the whole load range, exactly.
2. :func:`build_condition` - ``(design, rated, condition, constants) -> (metrics,
   constraints)``: the arm *as built* (drives given) at one boom angle and ``n_loads`` mixing
   resistances. The torques and root wrenches are exactly affine in the resistance (see
   :mod:`~mixopt.evaluation.mechanics`), so one Newton-Euler pass with a full and a static
   column serves every load; per load, the graph returns every metric (stress, energy,
   efficiency...) and every constraint. Conditions (designs x boom angles) are the batch
   dimension of the compiled call.

Per condition the graph

* samples the mixing cycle (:mod:`mixopt.evaluation.cycle`) at ``N`` instants;
* turns each tube's root wrench into von Mises stress;
* assembles the tool-point compliance (tubes by the unit-load method plus gear compliance
  ``J_v K^-1 J_v^T``) at every sample and takes the stiffness along gravity (the base arm's
  gravity direction, structure of the graph: :class:`~mixopt.evaluation.mechanics.Layout`);
* integrates electrical input power (joint friction, gear losses both ways, copper loss, no
  regeneration) and the useful work done on the concrete;
* estimates the first natural frequency (Dunkerley's lower bound on the tool-point lumped
  model, ``1/w1^2 <= trace(C Lambda)``) at four poses of the cycle;
* checks that the tool is in the pan at the nominal pose (reach from the slew axis, tip
  height along -gravity).

Peaks over the cycle are exact maxima by default; ``smooth=rho`` replaces every max by a
Kreisselmeier-Steinhauser aggregate and every ``|x|`` / ``max(0, x)`` by a smooth version,
for the gradient-based solvers. A scalar ``casadi.SX`` symbol as ``smooth`` makes rho the
graph's last input, ``smooth`` (names end ``_ks``): one compiled library for every rho.

Everything numeric is an input (layouts in the ``*_names`` functions below), so one compiled
library serves every configuration of the same topology (segments, samples, angles, loads) and
layout (gravity's direction, the turret's D-H row but its height).
"""

from __future__ import annotations

import math

import casadi as ca

from ..model.dynamics import symbolic_functions
from ..spec.arm import n_params
from . import mechanics as mech
from . import structure as st

SEGMENT_GEOMETRY = ("length_m", "outer_diameter_m", "wall_thickness_m")
SEGMENT_MATERIAL = ("density_kg_per_m3", "youngs_modulus_pa", "shear_modulus_pa", "yield_strength_pa",
                    "relative_cost_per_kg")
#: one working condition, as users give it: (mean mixing resistance, concrete weight, boom angle)
CONDITION_NAMES = ("mixing_resistance_mean_n", "concrete_weight_n", "boom_angle_rad")
FIXED_NAMES = ("turret_height_m", "turret_outer_diameter_m", "turret_wall_thickness_m", "turret_density_kg_per_m3",
               "turret_youngs_modulus_pa", "turret_shear_modulus_pa", "turret_yield_strength_pa",
               "turret_relative_cost_per_kg", "head_mass_kg", "head_radius_m", "gravity_m_per_s2")
MODEL_NAMES = ("period_s", "mixing_resistance_variation", "drag_regularisation_m_per_s",
               "max_tool_load_n", "gear_efficiency", "copper_loss_w_per_nm", "sizing_margin",
               "max_rated_torque_nm", "actuator_mass_base_kg", "actuator_mass_coefficient",
               "actuator_mass_exponent", "joint_stiffness_per_rated_torque", "shear_coefficient",
               "actuator_density_kg_per_m3", "min_safety_factor", "max_joint_speed_rad_per_s", "max_deflection_mm",
               "frequency_ratio", "material_cost_budget_abs", "required_reach_m", "max_tip_height_m")


#: per joint: joint-side friction of the drive (from the arm's joints)
FRICTION_NAMES = ("viscous_friction_nm_s_per_rad", "coulomb_friction_nm")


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
    # the tool pitch at the nominal pose, the non-structural mass each segment carries, the
    # joint friction of each drive
    return (FIXED_NAMES + MODEL_NAMES + cycle_names(n_seg + 1) + ("tool_pitch_rad",)
            + tuple(f"line_mass_kg_per_m_{s}" for s in range(n_seg))
            + tuple(f"{k}_{j}" for j in range(n_seg + 1) for k in FRICTION_NAMES))


def sizing_names(n_angles: int) -> tuple[str, ...]:
    """The sizing graph's envelope input: boom angles, concrete weight and the load range."""
    return tuple(f"boom_angle_rad_{a}" for a in range(n_angles)) + ("concrete_weight_n", "load_lo_n", "load_hi_n")


def condition_input_names(n_loads: int) -> tuple[str, ...]:
    """The per-condition graph's input: one boom angle, the concrete weight and ``n_loads`` resistances."""
    return ("boom_angle_rad", "concrete_weight_n") + tuple(f"mixing_resistance_mean_n_{l}" for l in range(n_loads))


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
    n = n_seg + 1
    return (tuple(f"torque_limit_{j}" for j in range(n)) + tuple(f"overload_{j}" for j in range(n))
            + ("joint_speed", "safety_factor", "deflection", "natural_frequency", "material_cost", "reach",
               "tip_height"))


def _symbols(n_seg: int, layout: mech.Layout):
    x = ca.SX.sym("design", len(design_names(n_seg)))
    c = ca.SX.sym("constants", len(constant_names(n_seg)))
    X = dict(zip(design_names(n_seg), ca.vertsplit(x)))
    K = dict(zip(constant_names(n_seg), ca.vertsplit(c)))
    tbs = mech.tubes(X, K, n_seg, layout)
    dh = mech.dh_rows(tbs, layout)
    return x, c, X, K, tbs, dh


def _suffix(smooth) -> str:
    if isinstance(smooth, ca.SX):
        return "_ks"
    return "" if smooth is None else "_smooth"


def _smooth_input(smooth) -> tuple[list, list[str]]:
    """A symbolic ``smooth`` is the graph's last input, ``smooth``: one library for every rho."""
    return ([smooth], ["smooth"]) if isinstance(smooth, ca.SX) else ([], [])


def sizing_function_name(n_seg: int, samples: int, n_angles: int, smooth: float | ca.SX | None = None) -> str:
    return f"size_{n_seg}seg_{samples}s_{n_angles}a" + _suffix(smooth)


def condition_function_name(n_seg: int, samples: int, n_loads: int, smooth: float | ca.SX | None = None) -> str:
    return f"condition_{n_seg}seg_{samples}s_{n_loads}l" + _suffix(smooth)


def build_sizing(n_seg: int, samples: int, n_angles: int, *, smooth: float | ca.SX | None = None,
                 layout: mech.Layout = mech.DEFAULT_LAYOUT) -> ca.Function:
    """``(design, sizing, constants) -> rated``: drives sized over every boom angle and both
    ends of the load range (layout of ``sizing``: :func:`sizing_names`; ``layout``: the base
    arm's structure, :class:`~mixopt.evaluation.mechanics.Layout`)."""
    ops = mech.Ops(smooth)
    n = n_seg + 1
    x, c, X, K, tbs, dh = _symbols(n_seg, layout)
    s = ca.SX.sym("sizing", len(sizing_names(n_angles)))
    Z = dict(zip(sizing_names(n_angles), ca.vertsplit(s)))
    p_kin = mech.parameter_vector(K, dh, layout=layout)
    kins = [mech.cycle_kinematics(samples, n, X["joint_range_rad"], Z[f"boom_angle_rad_{a}"], K, p_kin)
            for a in range(n_angles)]
    w = mech.weight_force(Z["concrete_weight_n"], layout)
    drags = [mech.unit_drag(kin, K) for kin in kins]
    columns = [([[w + Z[key] * d for d in drag] for drag in drags], True) for key in ("load_lo_n", "load_hi_n")]
    res = mech.inward_pass(kins, tbs, K, ops, columns)
    extra, extra_names = _smooth_input(smooth)
    return ca.Function(sizing_function_name(n_seg, samples, n_angles, smooth), [x, s, c, *extra],
                       [ca.vertcat(*res.rated)], ["design", "sizing", "constants", *extra_names], ["rated_torque"],
                       {"cse": True})


def build_condition(n_seg: int, samples: int, n_loads: int, *, smooth: float | ca.SX | None = None,
                    layout: mech.Layout = mech.DEFAULT_LAYOUT) -> ca.Function:
    """``(design, rated, condition, constants) -> (metrics, constraints)`` of the arm as built
    at one boom angle and ``n_loads`` mixing resistances (layout of ``condition``:
    :func:`condition_input_names`; ``layout``: the base arm's structure,
    :class:`~mixopt.evaluation.mechanics.Layout`). Outputs stack one column per load:
    ``metrics`` is ``(n_metrics * n_loads,)`` in column-major order, likewise ``constraints``.
    """
    ops = mech.Ops(smooth)
    n = n_seg + 1
    x, c, X, K, tbs, dh = _symbols(n_seg, layout)
    r = ca.SX.sym("rated", n)
    w_in = ca.SX.sym("condition", len(condition_input_names(n_loads)))
    W = dict(zip(condition_input_names(n_loads), ca.vertsplit(w_in)))
    rated = ca.vertsplit(r)
    loads = [W[f"mixing_resistance_mean_n_{l}"] for l in range(n_loads)]

    p_kin = mech.parameter_vector(K, dh, layout=layout)
    kin = mech.cycle_kinematics(samples, n, X["joint_range_rad"], W["boom_angle_rad"], K, p_kin)
    S = kin.samples
    w = mech.weight_force(W["concrete_weight_n"], layout)
    drag = mech.unit_drag(kin, K)
    res = mech.inward_pass([kin], tbs, K, ops, [([[w] * S], True), ([drag], False)], rated=rated)
    tau0, tau1 = res.tau[0], res.tau[1]

    # -- load-independent: mass, cost, speed, stiffness, deflection, workspace, f1 -------------
    tube_mass = sum(tb["m"] for tb in tbs)
    actuator_mass = sum(res.act_mass)
    mass = tube_mass + actuator_mass + K["head_mass_kg"]
    cost = sum(tb["m_material"] * tb["cost"] for tb in tbs)
    max_speed = ops.max([ops.abs(kin.cycle.qd[k][j], 0.1) for k in range(S) for j in range(n)], 1.0)

    # Static stiffness along the static load (gravity: the concrete's weight, and the vertical
    # test load of a static load test), worst pose of the cycle. The deflection limit takes
    # the maximum tool load along the worst of the arm's three working directions - vertical
    # (along gravity), radial and tangential (slew; in the machine's slew plane, from its slew
    # angle) - which co-rotate with the slew, so that their compliances
    # are smooth in time; the mixing load's own direction swings quickly where the slew
    # reverses, and its worst case would need hundreds of samples to resolve.
    k_joint = [K["joint_stiffness_per_rated_torque"] * rated[j] for j in range(n)]
    compliances, comp_vertical, comp_dirs = [], [], []
    for k in range(S):
        Cm = mech.tool_compliance(kin, k, tbs, k_joint, K, layout)
        compliances.append(Cm)
        comp_vertical.append(mech.quadratic(Cm, layout.gravity_direction))
        q_slew = kin.cycle.q[k][0]
        if layout.turret_theta_offset_rad:  # x_1's azimuth
            q_slew = q_slew + layout.turret_theta_offset_rad
        radial = ca.vertcat(ca.cos(q_slew), ca.sin(q_slew), 0)
        tangential = ca.vertcat(-ca.sin(q_slew), ca.cos(q_slew), 0)
        comp_dirs += [comp_vertical[-1], ca.mtimes([radial.T, Cm, radial]), ca.mtimes([tangential.T, Cm, tangential])]
    stiffness = 1e-3 / ops.max(comp_vertical, 1e-6)  # N/mm
    worst_compliance = ops.max(comp_dirs, 1e-6)  # m/N
    worst_direction_stiffness = 1e-3 / worst_compliance
    deflection_mm = K["max_tool_load_n"] * worst_compliance * 1e3

    tool_nom = mech.nominal_tool_position(kin, K, n)
    # reach: from the slew axis (the machine's own frame); tip height: along -gravity
    reach = ca.sqrt(tool_nom[0] ** 2 + tool_nom[1] ** 2)
    tip_height = mech.along(tool_nom, layout.up)

    p_full = mech.parameter_vector(K, dh, res.inertials, layout)
    assert p_full.numel() == n_params(n)
    fM = symbolic_functions(n)["mass_matrix"]
    inv_w2 = [mech.dunkerley_inverse_w2(kin, k, fM(kin.cycle.q[k], p_full), compliances[k])
              for k in range(0, S, max(1, S // 4))]
    f1 = 1 / (2 * math.pi * ca.sqrt(ops.max(inv_w2, 1e-3)))
    f_op = 3 / K["period_s"]
    # useful work per newton of mean resistance: drag x distance is linear in the resistance
    useful_unit = sum((1 + K["mixing_resistance_variation"] * kin.cycle.load_shape[k]) * ca.sumsqr(kin.tool_velocity[k])
                      / kin.speed[k] * kin.dt for k in range(S))

    # -- per load: torques, stress, energy ---------------------------------------------------------
    metrics, constraints = [], []
    for L in loads:
        tau = [[tau0[j][0][k] + L * tau1[j][0][k] for k in range(S)] for j in range(n)]
        peak = [ops.max([ops.abs(t, 100.0) for t in tau[j]], 1000.0) for j in range(n)]
        peak_stress, margins, sfs = [], [], []
        for i, tb in enumerate(tbs):
            axis = ca.vertcat(*tb["axis"])
            f0, f1_, m0, m1 = res.root_f[0][i][0], res.root_f[1][i][0], res.root_m[0][i][0], res.root_m[1][i][0]
            s_max = ops.max([st.von_mises_root(f0[k] + L * f1_[k], m0[k] + L * m1[k], axis, tb["A"], tb["I"], tb["J"],
                                               tb["ro"]) for k in range(S)], 1e7)
            peak_stress.append(s_max)
            margins.append((tb["yld"] - s_max) / 1e6)
            sfs.append(tb["yld"] / s_max)
        # the strength objective covers the designed segments; the fixed turret (always Q345)
        # is checked by the safety-factor constraint with the rest
        strength_margin = ops.min(margins[1:], 100.0)
        min_sf = ops.min(sfs, 1.0)
        energy = mech.drive_energy(tau, kin.cycle.qd, rated, K, kin.dt, ops)
        useful = L * useful_unit
        efficiency = 100 * useful / (energy + 1e-9)
        metrics += [mass, tube_mass, actuator_mass, stiffness, min_sf, strength_margin, energy, useful, efficiency, f1,
                    deflection_mm, cost, max_speed, worst_direction_stiffness, reach, tip_height, *peak, *rated,
                    *res.act_mass, *[s_ / 1e6 for s_ in peak_stress]]
        constraints += [*[rt / K["max_rated_torque_nm"] - 1 for rt in rated],
                        *[peak[j] / rated[j] - 1 for j in range(n)],
                        max_speed / K["max_joint_speed_rad_per_s"] - 1,
                        1 - min_sf / K["min_safety_factor"],
                        deflection_mm / K["max_deflection_mm"] - 1,
                        1 - f1 / (K["frequency_ratio"] * f_op),
                        cost / K["material_cost_budget_abs"] - 1,
                        1 - reach / K["required_reach_m"],
                        tip_height - K["max_tip_height_m"]]
    assert len(metrics) == n_loads * len(metric_names(n_seg))
    assert len(constraints) == n_loads * len(constraint_names(n_seg))
    extra, extra_names = _smooth_input(smooth)
    return ca.Function(condition_function_name(n_seg, samples, n_loads, smooth), [x, r, w_in, c, *extra],
                       [ca.vertcat(*metrics), ca.vertcat(*constraints)],
                       ["design", "rated", "condition", "constants", *extra_names], ["metrics", "constraints"],
                       {"cse": True})


__all__ = ["CONDITION_NAMES", "build_condition", "build_sizing", "condition_input_names", "constant_names",
           "constraint_names", "design_names", "metric_names", "sizing_names"]
