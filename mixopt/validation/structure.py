"""Structural checks: a 3-D frame finite-element model (PyNiteFEA) and the fatigue of the tube roots.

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

Fatigue
-------
Normal stress at 16 points round each tube root (axial + bending, from the rigid-body root
wrenches over the cycle), rainflow counted (ASTM E1049, ``rainflow`` package; the periodic
history is closed at its peak so all cycles are full), S-N curves per material and detail
(:data:`SN_CURVES`), Palmgren-Miner damage per year of the stated duty.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import cache

import casadi as ca
import numpy as np

from ..evaluation import structure as st
from ..model import symbolic
from ..spec.arm import n_params
from .cases import (DEFAULT_CYCLES, CycleTrajectory, DesignCase, grid_samples, internal_wrenches, resolve_cycle,
                         root_von_mises, sized_design, tool_force, tool_velocity, tube_sections)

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
    from Pynite import FEModel3D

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
    names = {"tool": f"J{n}", "root_member": []}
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
    from Pynite import FEModel3D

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
    out = {"design": design.name}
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
    out["evaluation_stiffness_n_per_mm"] = design.metrics["stiffness_n_per_mm"]
    out["evaluation_worst_direction_stiffness_n_per_mm"] = design.metrics["worst_direction_stiffness_n_per_mm"]
    out["reproduces_evaluation"] = bool(
        np.isclose(wp["stiffness_n_per_mm"], design.metrics["stiffness_n_per_mm"], rtol=1e-9)
        and np.isclose(wp["worst_direction_stiffness_n_per_mm"], design.metrics["worst_direction_stiffness_n_per_mm"],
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
                     "evaluation_peak_mpa": [design.metrics[f"peak_stress_mpa_{i}"] for i in range(vm.shape[0])],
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


# -- fatigue ------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SNCurve:
    """Stress-range S-N curve: ``N = N_ref (S_ref / S)^m1`` down to ``knee_cycles``, slope ``m2``
    beyond it, and no damage below the range at ``cutoff_cycles`` (``None``: no limit).

    ``mean_stress``: ``"none"`` (welded details: residual stresses at yield make the mean
    irrelevant, EN 1993-1-9) or ``"goodman"`` (parent material, R = -1 data: the range is raised
    by ``1 / (1 - mean / UTS)`` for tensile means).
    """

    name: str
    source: str
    reference_range_mpa: float
    reference_cycles: float
    m1: float
    knee_cycles: float | None = None
    m2: float | None = None
    cutoff_cycles: float | None = None
    mean_stress: str = "none"
    uts_mpa: float | None = None
    gamma_mf: float = 1.0

    def range_at(self, N: float) -> float:
        """Design range (MPa) at ``N`` cycles (partial factor included)."""
        S = self.reference_range_mpa * (self.reference_cycles / N) ** (1 / self.m1)
        if self.knee_cycles is not None and N > self.knee_cycles and self.m2 is not None:
            S = self.range_at(self.knee_cycles) * self.gamma_mf * (self.knee_cycles / N) ** (1 / self.m2)
        return S / self.gamma_mf

    @property
    def endurance_range_mpa(self) -> float | None:
        """The constant-amplitude limit: the range at the knee (or at the cutoff if no knee)."""
        N = self.knee_cycles or self.cutoff_cycles
        return None if N is None else self.range_at(N)

    def cycles_to_failure(self, range_mpa, mean_mpa=0.0) -> np.ndarray:
        S = np.asarray(range_mpa, float) * self.gamma_mf
        if self.mean_stress == "goodman":
            S = S / (1 - np.clip(np.asarray(mean_mpa, float), 0, None) / self.uts_mpa)
        ref = self.reference_range_mpa
        N = self.reference_cycles * (ref / np.maximum(S, 1e-300)) ** self.m1
        if self.knee_cycles is not None and self.m2 is not None:
            S_knee = ref * (self.reference_cycles / self.knee_cycles) ** (1 / self.m1)
            N = np.where(S < S_knee, self.knee_cycles * (S_knee / np.maximum(S, 1e-300)) ** self.m2, N)
        if self.cutoff_cycles is not None:
            S_cut = self.range_at(self.cutoff_cycles) * self.gamma_mf
            N = np.where(S < S_cut, np.inf, N)
        return N

    def damage(self, cycles) -> float:
        """Miner damage of rainflow ``cycles`` (range MPa, mean MPa, count)."""
        if not cycles:
            return 0.0
        r, m, c = (np.array(v, float) for v in zip(*cycles))
        return float(np.sum(c / self.cycles_to_failure(r, m)))


def _ec3(category_mpa: float, note: str, gamma_mf: float = 1.15) -> SNCurve:
    return SNCurve(f"EN 1993-1-9 detail {category_mpa:g}", "EN 1993-1-9:2005 fig. 7.1, " + note, category_mpa, 2e6, 3.0,
                   5e6, 5.0, 1e8, "none", None, gamma_mf)


def _basquin_parent(name, uts, endurance_amp, endurance_cycles, cutoff, source) -> SNCurve:
    """Basquin line through (1e3 cycles, 0.9 UTS) and (N_e, S_e), amplitudes of R = -1 tests, as ranges."""
    m = math.log10(endurance_cycles / 1e3) / math.log10(0.9 * uts / endurance_amp)
    return SNCurve(name, source, 2 * endurance_amp, endurance_cycles, m, None, None, cutoff, "goodman", uts, 1.0)


#: S-N curves per material key: the weld (or joint) detail at the tube root and the parent material.
SN_CURVES = {
    "Q345": {"detail": _ec3(71.0, "circular hollow section butt-welded to the joint flange (Table 8.6)"),
             "parent": _basquin_parent("Q345 parent (UTS 470 MPa)", 470.0, 0.5 * 470.0, 1e6, 1e6,
                                       "endurance 0.5 UTS at 1e6 cycles (Shigley); UTS 470 MPa, the GB/T 1591 "
                                       "minimum")},
    "40Cr": {"detail": _ec3(71.0, "as Q345: EN 1993-1-9 detail categories do not depend on the steel grade"),
             "parent": _basquin_parent("40Cr parent (UTS 980 MPa)", 980.0, 0.5 * 980.0, 1e6, 1e6,
                                       "endurance 0.5 UTS at 1e6 cycles (Shigley); UTS 980 MPa quenched and "
                                       "tempered, GB/T 3077")},
    "Al6061": {"detail": SNCurve("EN 1999-1-3 detail 25-3.4", "EN 1999-1-3 structure (m1 = 3.4, m2 = m1 + 2 beyond "
                                 "5e6, cut-off at 1e8); 25 MPa: a representative butt-welded detail in 6061-T6 (the "
                                 "exact category depends on the weld, which the design model does not define)",
                                 25.0, 2e6, 3.4, 5e6, 5.4, 1e8, "none", None, 1.15),
               "parent": _basquin_parent("6061-T6 parent (UTS 310 MPa)", 310.0, 96.5, 5e8, None,
                                         "96.5 MPa at 5e8 cycles (R. R. Moore, ASM handbook); no true endurance "
                                         "limit: the Basquin line continues")},
    "CFRP": {"detail": SNCurve("CFRP bonded root joint", "carbon/epoxy: Basquin slope m = 14 (about 7 % of strength "
                               "per decade, Harris, Fatigue in Composites, 2003), no endurance limit; strength 811 MPa "
                               "(Table 1) knocked down to 50 % for the bonded metal end fitting: a 811 MPa range at "
                               "one cycle", 811.0, 1.0, 14.0),
             "parent": SNCurve("CFRP laminate", "as the joint, without the knock-down (a 2 x 811 MPa range at one "
                               "cycle)", 2 * 811.0, 1.0, 14.0)},
}


@dataclass(frozen=True)
class Duty:
    """Operating duty for damage per year: hours per day, days per year, at the cycle period."""

    hours_per_day: float = 8.0
    days_per_year: float = 250.0
    design_life_years: float = 20.0

    def cycles_per_year(self, period_s: float) -> float:
        return self.hours_per_day * 3600 * self.days_per_year / period_s


def rainflow_periodic(series) -> list[tuple[float, float, float]]:
    """Rainflow cycles ``(range, mean, count)`` of one period of a periodic history (ASTM E1049).

    The history is rotated to start at its largest value and closed by repeating it, so that
    the residue is empty and every cycle (half cycles pair up) belongs to the period."""
    import rainflow

    x = np.asarray(series, float)
    i = int(np.argmax(x))
    closed = np.concatenate([x[i:], x[:i], x[i:i + 1]])
    return [(r, m, c) for r, m, c, *_ in rainflow.extract_cycles(closed)]


def fibre_stresses(f_root: np.ndarray, m_root: np.ndarray, axis: np.ndarray, sec: dict, points: int = 16) -> np.ndarray:
    """Normal stress (Pa) at ``points`` outer-fibre points round a tube root, ``(points, N)``.

    For the wrench ``(f, m)`` the inboard part exerts on the tube at the root (base frame) and
    the tube axis ``e``: ``sigma = -f.e / A - (e x m) . rho / I`` at ``rho = r_o u``, u round
    the section (tension positive)."""
    e = axis / np.linalg.norm(axis, axis=0, keepdims=True)  # (3, N)
    a = np.cross(e.T, [0.0, 0.0, 1.0]).T
    alt = np.cross(e.T, [1.0, 0.0, 0.0]).T
    a = np.where(np.linalg.norm(a, axis=0) > 1e-6, a, alt)
    a /= np.linalg.norm(a, axis=0, keepdims=True)
    b = np.cross(e.T, a.T).T
    axial = -(f_root * e).sum(0) / sec["A"]
    exm = np.cross(e.T, m_root.T).T
    th = np.linspace(0, 2 * np.pi, points, endpoint=False)
    out = np.empty((points, e.shape[1]))
    for k, t in enumerate(th):
        rho = sec["ro"] * (math.cos(t) * a + math.sin(t) * b)
        out[k] = axial - (exm * rho).sum(0) / sec["I"]
    return out


def root_stress_histories(problem, design: DesignCase, cycle, samples: int) -> dict:
    """Normal stress at the root fibres of every tube over one period ``(n_tubes, points, samples)``,
    and the von Mises history ``(n_tubes, samples)``."""
    cond = resolve_cycle(problem, design, cycle)
    t = np.arange(samples) * cond.period_s / samples
    q, qd, qdd, shape = CycleTrajectory.from_cycle(problem, cond).at(t)
    f = tool_force(cond, tool_velocity(design.dynamics, q, qd), shape)
    w = internal_wrenches(design.arm, q, qd, qdd, f)
    secs = tube_sections(design.mixing_arm)
    o = w["origins"]
    fibres = np.array([fibre_stresses(w["f_root"][:, :, i].T, w["m_root"][:, :, i].T,
                                      (o[:, :, i + 1] - o[:, :, i]).T, sec) for i, sec in enumerate(secs)])
    return {"t": t, "fibres": fibres, "von_mises": root_von_mises(design.mixing_arm, w), "period_s": cond.period_s}


def fatigue_assessment(problem, design: DesignCase, cycle, *, samples: int = 256, duty: Duty = Duty()) -> dict:
    h = root_stress_histories(problem, design, cycle, samples)
    n_year = duty.cycles_per_year(h["period_s"])
    tubes = []
    for i, t in enumerate(design.mixing_arm.tubes):
        curves = SN_CURVES[t.material.key]
        best = {"damage_per_cycle": -1.0}
        for p, sig in enumerate(h["fibres"][i] / 1e6):
            cyc = rainflow_periodic(sig)
            dmg = {k: c.damage(cyc) for k, c in curves.items()}
            gov = max(dmg.values())
            rng = max((c[0] for c in cyc), default=0.0)
            if gov > best["damage_per_cycle"] or (gov == best["damage_per_cycle"]
                                                  and rng > best.get("max_range_mpa", -1)):
                best = {"damage_per_cycle": gov, "fibre": p, "max_range_mpa": rng,
                        "cycles_per_period": sum(c[2] for c in cyc),
                        "damage_per_cycle_by_curve": dmg, "rainflow": [list(map(float, c)) for c in cyc],
                        "no_cutoff": replace(curves["detail"], cutoff_cycles=None).damage(cyc),
                        "history_mpa": sig.tolist()}
        det = curves["detail"]
        endurance = det.endurance_range_mpa
        d_year = best["damage_per_cycle"] * n_year
        below = endurance is not None and best["max_range_mpa"] < endurance
        tubes.append({"tube": t.label, "material": t.material.key, "detail_curve": det.name,
                      "endurance_range_mpa": endurance, "max_range_mpa": best["max_range_mpa"],
                      "peak_von_mises_mpa": float(h["von_mises"][i].max() / 1e6),
                      "below_endurance_limit": bool(below), "damage_per_year": d_year,
                      "endurance_utilisation": best["max_range_mpa"] / endurance if endurance else None,
                      "life_years": None if d_year == 0 else 1 / d_year,  # None: infinite
                      "damage_per_year_without_cutoff": best["no_cutoff"] * n_year,
                      "history_mpa": best["history_mpa"],
                      "passes": bool(d_year * duty.design_life_years < 1),
                      "critical_fibre": best["fibre"], "damage_per_cycle_by_curve": best["damage_per_cycle_by_curve"],
                      "rainflow": best["rainflow"]})
    ok = all(r["passes"] for r in tubes)
    limited = [r for r in tubes if r["endurance_range_mpa"] is not None]
    below = all(r["below_endurance_limit"] for r in limited)
    unlimited = [r for r in tubes if r["endurance_range_mpa"] is None]
    words = ["stress ranges below the endurance limits" + (" of the tubes that have one" if unlimited else "")
             if below else "some stress ranges above the endurance limit"]
    if unlimited:
        words.append(", ".join(f"{r['tube']} ({r['material']}, no endurance limit): life "
                               + ("infinite" if r["life_years"] is None else f"{r['life_years']:.2g} years")
                               for r in unlimited))
    words.append(f"every tube lasts >= {duty.design_life_years:g} years" if ok else
                 f"fatigue life below {duty.design_life_years:g} years")
    return {"design": design.name, "cycle": cycle.name, "cycles_per_year": n_year, "tubes": tubes,
            "verdict": "; ".join(words), "passes": ok, "below_endurance_limits": below}


def fatigue_study(problem, designs, cycles, *, samples: int = 256, duty: Duty = Duty()) -> dict:
    use = [c for c in cycles if c.name in ("design", "high_load")] or list(cycles[:1])
    rows = [fatigue_assessment(problem, d, c, samples=samples, duty=duty) for d in designs for c in use]
    return {"duty": asdict(duty), "samples_per_cycle": samples,
            "curves": {k: {kk: asdict(c) | {"endurance_range_mpa": c.endurance_range_mpa} for kk, c in v.items()}
                       for k, v in SN_CURVES.items()},
            "assessments": rows,
            "note": "each row assumes the whole duty at that cycle; the high-load row is an upper bound"}


__all__ = ["Duty", "FrameOptions", "NO_SHEAR", "SNCurve", "SN_CURVES", "analytic_compliance", "cantilever_check",
           "compliance_function", "fatigue_assessment", "fatigue_study", "fe_compliance", "fe_design_check",
           "fe_root_stress", "fe_study", "fibre_stresses", "frame_model", "rainflow_periodic", "root_stress_histories",
           "worst_poses"]
