"""Structural check: a 3-D frame finite-element model (PyNiteFEA) of the arm.

Finite elements
---------------
The arm in a pose becomes a PyNite ``FEModel3D``: each tube two Euler-Bernoulli beam members
(E, G, A, Iy = Iz = I, J; split at the link's centre of mass, where its inertial load goes), the
base node clamped, and each joint a *spring stub*: a member of length ``stub_length`` along
the joint axis whose torsion stiffness ``G J / L`` equals the joint stiffness and whose other
section properties are ``stub_factor`` times the adjoining tube's (rigid for practical purposes,
see :class:`FrameOptions`), followed by a rigid stub back to (1 um off) the joint origin, so the
geometry stays exact. Unit loads at the tool give the full 3x3 tool compliance; the cycle's d'Alembert loads
(``m g - m a`` and ``-(I wd + w x I w)`` at each link's COM, plus the tool load) give the root
wrenches, turned into von Mises stress by the evaluation's formula.

PyNite's beams are Euler-Bernoulli (no shear deformation); our analytic compliance adds a
Timoshenko shear term. The FE result is compared with the analytic one with shear switched off
(``shear_coefficient -> inf``), which should agree to round-off for this statically determinate
chain, and the shear term's share is reported separately.

Fatigue of the tube roots is in :mod:`.fatigue`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..evaluation import structure as st
from ..model import symbolic
from ..spec.arm import n_params
from .cases import DEFAULT_CYCLES, DesignCase, grid_samples, resolve_cycle, sized_design, tool_force, tool_velocity
from .loads import internal_wrenches, root_von_mises, tube_sections

NO_SHEAR = 1e30  # shear coefficient that switches the Timoshenko term off


# -- analytic compliance (the evaluation's formula, in numpy) ------------------------------------
@cache
def compliance_function(n: int) -> ca.Function:
    """``(q, p, props (5 x n: E, G, A, I, J per tube), k_joint (n), shear_coefficient) -> C (3x3, m/N)``:
    tube compliance by the unit-load method plus joint compliance ``J_v K^-1 J_v^T``, as in
    :mod:`mixopt.evaluation.model`."""
    q, p = ca.SX.sym("q", n), ca.SX.sym("p", n_params(n))
    props, kj, ks = ca.SX.sym("props", 5, n), ca.SX.sym("k_joint", n), ca.SX.sym("k_shear")
    ch = symbolic.chain(q, p, n)
    tool = ch.tool_point
    C = ca.SX.zeros(3, 3)
    for i in range(n):
        E, G, A, I, J = (props[r, i] for r in range(5))
        C += st.segment_compliance(ch.o[i], ch.o[i + 1], tool, E, G, A, I, J, ks)
    Jv = symbolic.geometric_jacobian(ch)[:3, :]
    for j in range(n):
        C += ca.mtimes(Jv[:, j], Jv[:, j].T) / kj[j]
    return ca.Function("tool_compliance", [q, p, props, kj, ks], [C], ["q", "p", "props", "k_joint", "k_shear"], ["C"])


def analytic_compliance(design: DesignCase, q, config, *, shear: bool = True) -> np.ndarray:
    """Tool compliance (m/N) at poses ``q`` ``(n, N)``: ``(N, 3, 3)``."""
    n = design.n
    q = np.asarray(q, float).reshape(n, -1)
    secs = tube_sections(design.mixing_arm)
    props = np.array([[s["E"], s["G"], s["A"], s["I"], s["J"]] for s in secs]).T
    k = design.joint_stiffness_nm_per_rad(config)
    C = compliance_function(n).map(q.shape[1])(q, design.arm.parameters(), props, k,
                                               config.shear_coefficient if shear else NO_SHEAR)
    return np.array(C).reshape(3, q.shape[1], 3).transpose(1, 0, 2)


def working_directions(slew_rad: float) -> dict:
    """Vertical, radial and tangential unit vectors (co-rotating with the slew), as the evaluation."""
    c, s = math.cos(slew_rad), math.sin(slew_rad)
    return {"vertical": np.array([0.0, 0.0, 1.0]), "radial": np.array([c, s, 0.0]),
            "tangential": np.array([-s, c, 0.0])}


def worst_poses(problem, design: DesignCase) -> dict:
    """The evaluation's worst poses of the design cycle: largest vertical compliance, and the
    largest compliance over the vertical, radial and tangential directions."""
    cfg = problem.evaluator.config
    cond = resolve_cycle(problem, design, DEFAULT_CYCLES[0])
    q, *_ = grid_samples(problem, cond, cfg.samples)
    C = analytic_compliance(design, q, cfg)
    vert = C[:, 2, 2]
    dirs = np.array([[u @ C[k] @ u for u in working_directions(q[0, k]).values()] for k in range(q.shape[1])])
    kv = int(np.argmax(vert))
    kw, jw = np.unravel_index(int(np.argmax(dirs)), dirs.shape)
    return {"q": q, "vertical_sample": kv, "worst_sample": int(kw), "worst_direction": list(working_directions(0))[jw],
            "stiffness_n_per_mm": 1e-3 / vert[kv], "worst_direction_stiffness_n_per_mm": 1e-3 / dirs[kw, jw]}


# -- the frame model ------------------------------------------------------------------------------
@dataclass(frozen=True)
class FrameOptions:
    """Spring-stub geometry: stubs of ``stub_length_m`` whose section properties (torsion of the
    spring stub aside) are ``stub_factor`` times the adjoining tube's. Their own compliance
    adds about ``(L_stub / L_tube) / factor`` to a joint's; the stiffness spread they add to
    the matrix costs about ``1e-16 factor (L_tube / L_stub)^3`` in round-off: 0.05 m and 1e5
    keep both below 1e-6. ``gap_m``: the tube after a joint starts this far from the joint
    origin (off the joint axis): PyNite splits a member at any node lying on it, and a node
    exactly on another's coordinates can be read as lying inside a member by round-off."""

    stub_length_m: float = 0.05
    stub_factor: float = 1e5
    gap_m: float = 1e-6


def _gap_direction(axis: np.ndarray, o: np.ndarray, j: int) -> np.ndarray:
    """A unit vector normal to the joint axis and off the lines of the tubes meeting at joint ``j``."""
    e_out = o[:, j + 1] - o[:, j]
    e_in = o[:, j] - o[:, j - 1] if j > 0 else np.zeros(3)
    for w in (e_out / np.linalg.norm(e_out) + (e_in / np.linalg.norm(e_in) if j > 0 else 0), np.array([1.0, 0, 0]),
              np.array([0, 1.0, 0])):
        n = np.cross(axis, w)
        if np.linalg.norm(n) > 1e-3:
            return n / np.linalg.norm(n)
    raise ValueError(f"no gap direction at joint {j}")


def frame_model(design: DesignCase, q, config, *, options: FrameOptions = FrameOptions()):
    """PyNite model of the arm at pose ``q`` (no loads yet) and the names of its key nodes/members."""
    from Pynite import FEModel3D  # lazy: an optional (test-extra) dependency, needed only here

    n = design.n
    q = np.asarray(q, float)
    w = internal_wrenches(design.arm, q, np.zeros(n), np.zeros(n), np.zeros(3))
    o, com = w["origins"][0], w["com"][0]  # (3, n+1), (3, n)
    axes = _joint_axes(design, q)
    secs = tube_sections(design.mixing_arm)
    k = design.joint_stiffness_nm_per_rad(config)
    fe = FEModel3D()
    Ls, big = options.stub_length_m, options.stub_factor
    E_stub, G_stub = max(s["E"] for s in secs), max(s["G"] for s in secs)
    fe.add_material("stub", E_stub, G_stub, 0.3, 1.0)
    names: dict[str, Any] = {"tool": f"J{n}", "root_member": []}
    fe.add_node("J0", *o[:, 0])
    fe.def_support("J0", True, True, True, True, True, True)
    for j in range(n):
        sec = secs[j]
        mat = f"mat{j}"
        fe.add_material(mat, sec["E"], sec["G"], 0.3, 1.0)
        fe.add_section(f"tube{j}", sec["A"], sec["I"], sec["I"], sec["J"])
        # joint j: spring stub (torsion = joint stiffness) out along -axis, rigid stub back
        J_spring = k[j] * Ls / G_stub
        fe.add_section(f"spring{j}", big * sec["A"], big * sec["I"], big * sec["I"], J_spring)
        fe.add_section(f"rigid{j}", big * sec["A"], big * sec["I"], big * sec["I"], big * sec["J"])
        fe.add_node(f"S{j}", *(o[:, j] - Ls * axes[:, j]))
        fe.add_node(f"C{j}", *(o[:, j] + options.gap_m * _gap_direction(axes[:, j], o, j)))
        fe.add_member(f"K{j}", f"J{j}", f"S{j}", "stub", f"spring{j}")
        fe.add_member(f"R{j}", f"S{j}", f"C{j}", "stub", f"rigid{j}")
        # tube j from C_j to J_{j+1}, split at the link's COM (on the tube's axis)
        fe.add_node(f"J{j + 1}", *o[:, j + 1])
        e = o[:, j + 1] - o[:, j]
        s = float(e @ (com[:, j] - o[:, j]) / (e @ e))
        off = np.linalg.norm(com[:, j] - o[:, j] - s * e)
        if not (1e-6 < s < 1 - 1e-6) or off > 1e-9 * np.linalg.norm(e):
            raise ValueError(f"link {j}'s centre of mass is not inside its tube (s = {s:.3g}, off-axis {off:.3g} m)")
        fe.add_node(f"M{j}", *com[:, j])
        fe.add_member(f"T{j}a", f"C{j}", f"M{j}", mat, f"tube{j}")
        fe.add_member(f"T{j}b", f"M{j}", f"J{j + 1}", mat, f"tube{j}")
        names["root_member"].append(f"T{j}a")
    return fe, names


def _joint_axes(design: DesignCase, q) -> np.ndarray:
    """Joint axes z_{i-1} in the base frame, (3, n) (the angular rows of the Jacobian)."""
    return design.dynamics.jacobian(np.asarray(q, float))[3:, :]


def _analyze(fe) -> None:
    fe.analyze_linear(check_stability=False)
    split = [k for k, m in fe.members.items() if len(m.sub_members) != 1]
    if split:
        raise RuntimeError(f"PyNite split members {split} at nodes lying on them: the frame is not the intended one")


def fe_compliance(design: DesignCase, q, config, *, options: FrameOptions = FrameOptions()) -> np.ndarray:
    """Tool compliance (m/N) of the FE frame at pose ``q``: unit loads along x, y, z."""
    fe, names = frame_model(design, q, config, options=options)
    for axis in "XYZ":
        fe.add_node_load(names["tool"], f"F{axis}", 1.0, case=axis)
        fe.add_load_combo(axis, {axis: 1.0})
    _analyze(fe)
    node = fe.nodes[names["tool"]]
    return np.array([[node.DX[c], node.DY[c], node.DZ[c]] for c in "XYZ"]).T


def fe_root_stress(design: DesignCase, q, qd, qdd, f_tool, config, *, options: FrameOptions = FrameOptions()):
    """Root von Mises stress (Pa) per tube from the FE frame under one sample's d'Alembert loads."""
    fe, names = frame_model(design, q, config, options=options)
    w = internal_wrenches(design.arm, q, qd, qdd, f_tool)
    for j in range(design.n):
        for axis, i in zip("XYZ", range(3)):
            fe.add_node_load(f"M{j}", f"F{axis}", -float(w["f_inertia"][0, i, j]), case="cycle")
            fe.add_node_load(f"M{j}", f"M{axis}", -float(w["m_inertia"][0, i, j]), case="cycle")
    for axis, i in zip("XYZ", range(3)):
        fe.add_node_load(names["tool"], f"F{axis}", float(np.ravel(f_tool)[i]), case="cycle")
    fe.add_load_combo("cycle", {"cycle": 1.0})
    _analyze(fe)
    out = []
    for j, sec in enumerate(tube_sections(design.mixing_arm)):
        f = fe.members[names["root_member"][j]].f("cycle")  # local end forces, i-end first
        axial, shear = abs(f[0, 0]), math.hypot(f[1, 0], f[2, 0])
        torsion, bending = abs(f[3, 0]), math.hypot(f[4, 0], f[5, 0])
        sigma = bending * sec["ro"] / sec["I"] + axial / sec["A"]
        tau = torsion * sec["ro"] / sec["J"] + 2 * shear / sec["A"]
        out.append(math.sqrt(sigma**2 + 3 * tau**2))
    return np.array(out)


def cantilever_check(length_m: float, outer_diameter_m: float, wall_m: float, E_pa: float, G_pa: float) -> dict:
    """A straight clamped tube with a transverse tip load in PyNite against beam theory."""
    from Pynite import FEModel3D  # lazy: an optional (test-extra) dependency, needed only here

    ro, ri = outer_diameter_m / 2, outer_diameter_m / 2 - wall_m
    A, I = math.pi * (ro**2 - ri**2), math.pi * (ro**4 - ri**4) / 4
    fe = FEModel3D()
    fe.add_node("a", 0, 0, 0)
    fe.add_node("b", length_m, 0, 0)
    fe.def_support("a", True, True, True, True, True, True)
    fe.add_material("m", E_pa, G_pa, 0.3, 1.0)
    fe.add_section("s", A, I, I, 2 * I)
    fe.add_member("t", "a", "b", "m", "s")
    fe.add_node_load("b", "FZ", 1.0)
    fe.add_node_load("b", "MX", 1.0)
    fe.analyze_linear(check_stability=False)
    k_fe = 1.0 / fe.nodes["b"].DZ["Combo 1"]
    k_eb = st.cantilever_tip_stiffness(length_m, E_pa, G_pa, I, A, NO_SHEAR)
    k_timo = st.cantilever_tip_stiffness(length_m, E_pa, G_pa, I, A, 0.5)
    kt_fe, kt = 1.0 / fe.nodes["b"].RX["Combo 1"], G_pa * 2 * I / length_m
    return {"stiffness_fe_n_per_m": k_fe, "stiffness_euler_bernoulli_n_per_m": k_eb,
            "stiffness_timoshenko_n_per_m": k_timo, "relative_error": abs(k_fe / k_eb - 1),
            "shear_share": 1 - k_timo / k_eb, "torsion_relative_error": abs(kt_fe / kt - 1)}


def fe_design_check(problem, design: DesignCase, *, options: FrameOptions = FrameOptions()) -> dict:
    """FE against analytic at the design's worst poses (stiffness) and peak-stress samples (stress)."""
    cfg = problem.evaluator.config
    wp = worst_poses(problem, design)
    q = wp["q"]
    out: dict[str, Any] = {"design": design.name}
    for key, k in (("vertical", wp["vertical_sample"]), ("worst", wp["worst_sample"])):
        C_fe = fe_compliance(design, q[:, k], cfg, options=options)
        C_eb = analytic_compliance(design, q[:, k], cfg, shear=False)[0]
        C_ti = analytic_compliance(design, q[:, k], cfg, shear=True)[0]
        u = working_directions(q[0, k])["vertical" if key == "vertical" else wp["worst_direction"]]
        out[key] = {"sample": k, "direction": "vertical" if key == "vertical" else wp["worst_direction"],
                    "stiffness_fe_n_per_mm": 1e-3 / (u @ C_fe @ u), "stiffness_analytic_no_shear_n_per_mm":
                        1e-3 / (u @ C_eb @ u), "stiffness_analytic_n_per_mm": 1e-3 / (u @ C_ti @ u),
                    "matrix_relative_error": float(np.linalg.norm(C_fe - C_eb) / np.linalg.norm(C_eb))}
        r = out[key]
        r["relative_error_no_shear"] = r["stiffness_fe_n_per_mm"] / r["stiffness_analytic_no_shear_n_per_mm"] - 1
        r["relative_error_vs_evaluation"] = r["stiffness_fe_n_per_mm"] / r["stiffness_analytic_n_per_mm"] - 1
    out["evaluation_stiffness_n_per_mm"] = design.condition_metrics["stiffness_n_per_mm"]
    out["evaluation_worst_direction_stiffness_n_per_mm"] = design.condition_metrics["worst_direction_stiffness_n_per_mm"]
    out["reproduces_evaluation"] = bool(
        np.isclose(wp["stiffness_n_per_mm"], design.condition_metrics["stiffness_n_per_mm"], rtol=1e-9)
        and np.isclose(wp["worst_direction_stiffness_n_per_mm"], design.condition_metrics["worst_direction_stiffness_n_per_mm"],
                       rtol=1e-9))
    # stress: each tube at the sample of its peak root stress over the cycle
    cond = resolve_cycle(problem, design, DEFAULT_CYCLES[0])
    q, qd, qdd, shape = grid_samples(problem, cond, cfg.samples)
    f = tool_force(cond, tool_velocity(design.dynamics, q, qd), shape)
    vm = root_von_mises(design.mixing_arm, internal_wrenches(design.arm, q, qd, qdd, f))
    peak_fe, peak_an = [], []
    for i in range(vm.shape[0]):
        k = int(np.argmax(vm[i]))
        peak_fe.append(fe_root_stress(design, q[:, k], qd[:, k], qdd[:, k], f[:, k], cfg, options=options)[i] / 1e6)
        peak_an.append(vm[i, k] / 1e6)
    out["stress"] = {"peak_fe_mpa": peak_fe, "peak_analytic_mpa": peak_an,
                     "evaluation_peak_mpa": [design.condition_metrics[f"peak_stress_mpa_{i}"] for i in range(vm.shape[0])],
                     "relative_error": [a / b - 1 for a, b in zip(peak_fe, peak_an)]}
    return out


def fe_study(problem, designs, n_sample: int, *, seed: int = 2024) -> dict:
    """FE check of the baseline, the optimised design and a Latin hypercube sample of designs."""
    cfg = problem.evaluator.config
    shipped = problem.evaluator.config.samples
    X = problem.space.latin_hypercube(n_sample, seed + 1)
    cases = list(designs) + [sized_design(problem, x, f"lhs_{i}") for i, x in enumerate(X)]
    rows = [fe_design_check(problem, d) for d in cases]
    sec = designs[0].mixing_arm.segments[0]
    tube = cantilever_check(sec.length_m, sec.section.outer_diameter_m, sec.section.wall_thickness_m,
                            sec.material.youngs_modulus_pa, sec.material.shear_modulus_pa)

    def dist(v):
        v = np.abs(np.asarray(v, float))
        return {"max": float(v.max()), "median": float(np.median(v)), "mean": float(v.mean())}

    errs = {"vertical_no_shear": [r["vertical"]["relative_error_no_shear"] for r in rows],
            "worst_no_shear": [r["worst"]["relative_error_no_shear"] for r in rows],
            "matrix_no_shear": [r["vertical"]["matrix_relative_error"] for r in rows],
            "vertical_vs_evaluation": [r["vertical"]["relative_error_vs_evaluation"] for r in rows],
            "worst_vs_evaluation": [r["worst"]["relative_error_vs_evaluation"] for r in rows],
            "root_stress": [e for r in rows for e in r["stress"]["relative_error"]]}
    return {"designs": len(rows), "samples_per_cycle": shipped, "options": asdict(FrameOptions()),
            "shear_coefficient": cfg.shear_coefficient, "cantilever": tube, "rows": rows,
            "errors": errs, "distribution": {k: dist(v) for k, v in errs.items()},
            "all_reproduce_evaluation": all(r["reproduces_evaluation"] for r in rows)}


__all__ = ["FrameOptions", "NO_SHEAR", "analytic_compliance", "cantilever_check", "compliance_function",
           "fe_compliance", "fe_design_check", "fe_root_stress", "fe_study", "frame_model", "worst_poses"]
