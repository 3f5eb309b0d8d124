"""A certified mass-stiffness front: the static sizing sub-problem as a geometric program.

With the segment lengths, the materials and the pose fixed, choosing the tube sections
(outer diameter ``D_s`` and wall ``t_s``) for minimum tube mass subject to a tool-stiffness
target, stress limits and the material-cost budget is a geometric program (GP) under the beam
assumptions below. A GP becomes convex in the logarithms of its variables, so cvxpy's
disciplined geometric programming (``prob.solve(gp=True)``, Boyd et al., "A tutorial on
geometric programming", Optim. Eng. 8, 2007; Agrawal, Diamond & Boyd, "Disciplined geometric
programming", Optim. Lett. 13, 2019) returns its *global* optimum. Swept over stiffness
targets, for each of the ``M^S`` material assignments (64 on the 3-segment reference arm), it
gives the exact mass-stiffness front of the sub-problem, against which the GA and NSGA-II, run
on the same sub-problem (:class:`SizingProblem`, numpy, the same formulas), are measured.

The sub-problem (every number from the evaluation model's configuration and the baseline):

* **Geometry.** The problem's ``S`` segments at the baseline's lengths (1300, 1150, 950 mm on
  the reference arm); turret, head and joints as in the evaluation model, gravity along ``-z``,
  a straight turret. Planar: slew angle 0, the arm in the x-z plane.
* **Pose.** One fixed pose: the sample of the baseline's mixing cycle with the largest
  vertical tool compliance (sample 1 of 64, joint angles 0 / 30.8 / -69.3 / -37.5 deg: the
  kneading swings the tool arm out to -76 deg from the horizontal, so the horizontal lever
  arms are near their largest, and all of them are positive). The full model takes the
  worst of 64 poses for every design; here the pose is frozen.
* **Sections.** Thin-walled tubes: ``A = pi D t``, ``I = pi D^3 t / 8`` (outer diameter ``D``;
  exact: ``A = pi (D - t) t``, ``I = pi (D - t) t ((D - t)^2 + t^2) / 8``), over-estimating
  ``A`` by ``t / (D - t)`` and ``I`` by about ``3 t / D``: 1.7-3.8 % and 5-12 % at 4 mm walls
  (the light designs of the front), up to 22 % and 74 % at 20 mm on 110 mm. The fixed turret
  keeps its exact section. Mass, weight and cost use the thin-wall area. (With the mean
  diameter as variable both would be exact posynomials, but a bound on the outer diameter
  would not be a GP constraint.)
* **Stiffness.** Vertical tool compliance by the unit-load method, as in the evaluation model
  (:func:`mixopt.evaluation.structure.segment_compliance`): for a tube from lever arm ``a``
  to ``b`` (horizontal distances to the tool) inclined at ``theta``,
  ``L (a^2 + a b + b^2) / (3 E I) + L sin^2(theta) / (E A) + L cos^2(theta) / (k G A)``
  (bending, axial, Timoshenko shear ``k = 0.5``; torsion is zero in the plane) - a
  posynomial in ``(D, t)`` with the pose's lever arms as constants; plus the turret's and the
  joints' compliance, **frozen**: joint stiffness = calibrated coefficient x the baseline's
  rated torques (the full model re-sizes the actuators, and with them the joint stiffness,
  for every design). Stiffness target: ``C(D, t) <= 1 / k_target``.
* **Stress.** One static load case at the pose: gravity on the tubes (design-dependent
  weights, a posynomial), on the actuators of the elbow and wrist frozen at the baseline's
  sized masses, on the head and the concrete, plus the 500 N maximum tool load, all vertical.
  At the root of segment ``s``: moment ``M_s = sum W_k x_k`` (every lever arm is >= 0 at this
  pose, so ``M_s`` is exactly a posynomial), axial force ``|sin theta_s| sum W``, shear
  ``|cos theta_s| sum W``; ``sigma = M D / (2 I) + N / A``, ``tau = 2 V / A`` (as the full
  model, without torsion), and ``sigma^2 + 3 tau^2 <= (yield / 1.5)^2`` (safety factor 1.5).
  The dynamic stresses of the mixing cycle (inertia, mixing drag) are left out. At this load
  the stress limit never binds inside the bounds (stress ratio at most 0.65, aluminium at the
  smallest sections; the full model's minimum safety factor is also far from its limit); it
  stays in the GP, and a test with a 60 kN tool load checks it where it binds.
* **Cost.** ``sum c_s rho_s A_s L_s <= 2 x baseline cost - turret cost`` (posynomial <= const),
  as the full model's material-cost constraint.
* **Bounds and materials.** The design space's (``D`` 110-245 mm, ``t`` 4-20 mm, 4 materials).
* **Left out** (not GP-compatible, or independent of the sections at a fixed pose): the
  joint range and segment lengths (fixed), actuator re-sizing, energy, natural frequency, the
  horizontal deflection limits, joint speed, reach, the AHP fitness. The objective is the
  segments' tube mass (actuators, head and turret add a constant here).

Measured departure (``full_model_check``, certified designs evaluated with the full model):
the full model's tube mass is 2-6 % below the sub-problem's (thin-wall area) and its
stiffness 7-14 % below (exact sections, worst pose of the design's own cycle, joints
re-sized with the lighter arm); designs at low stiffness targets fail the full model's
deflection limit (which takes the worst of the vertical, radial and tangential directions).

:class:`SizingProblem` is the same sub-problem in the problem protocol (genes in mm, numpy,
exactly these formulas), so the GA and NSGA-II meet the GP on it: bi-objective (tube mass,
stiffness) for NSGA-II, or mass with the stiffness target as a constraint for the GA.
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..problem import MixingArmProblem
from ..problem.design_space import CATEGORICAL, CONTINUOUS, repair_box
from ..problem.problem import Evaluation
from ..spec.constants import STANDARD_GRAVITY_M_PER_S2

G_ACC = STANDARD_GRAVITY_M_PER_S2


# -- the sub-problem's constants --------------------------------------------------------------
@dataclass(frozen=True)
class SizingSpec:
    """Every constant of the sizing sub-problem, SI units (see the module docstring)."""

    lengths_m: np.ndarray  # (S,) segments
    pose_rad: np.ndarray  # (S + 1,) slew, then the pitch joints
    points_xz: np.ndarray  # (S + 2, 2) joint origins o_0..o_{S+1} (the last: the tool) in the arm plane
    angles_rad: np.ndarray  # (S,) absolute inclination of each segment
    c_bend: np.ndarray  # (S,) m^3: L (a^2 + a b + b^2) / 3
    c_axial: np.ndarray  # (S,) m: L sin^2
    c_shear: np.ndarray  # (S,) m: L cos^2
    shear_coefficient: float
    fixed_compliance_m_per_n: float  # turret + joints
    turret_compliance_m_per_n: float
    joint_compliance_m_per_n: float
    # stress at the root of each segment: M_s = m0[s] + sum_k mw[s, k] W_k, and the sum of
    # downstream weights S_s = w0[s] + sum_k ww[s, k] W_k (W_k: weight of tube k, N)
    m0: np.ndarray  # (S,) N m
    mw: np.ndarray  # (S, S) m
    w0: np.ndarray  # (S,) N
    ww: np.ndarray  # (S, S) 0/1
    safety_factor: float
    cost_budget: float  # for the segments (relative cost units)
    materials: tuple  # catalogue keys
    density: np.ndarray  # (4,)
    youngs: np.ndarray
    shear: np.ndarray
    yield_pa: np.ndarray
    cost_per_kg: np.ndarray
    d_bounds_m: tuple = (0.110, 0.245)  # the design space's
    t_bounds_m: tuple = (0.004, 0.020)
    notes: dict = field(default_factory=dict)

    @property
    def n_seg(self) -> int:
        return len(self.lengths_m)

    @property
    def assignments(self) -> list[tuple[int, ...]]:
        return list(itertools.product(range(len(self.materials)), repeat=self.n_seg))

    def to_json(self) -> dict:
        out = {}
        for k, v in self.__dict__.items():
            out[k] = v.tolist() if isinstance(v, np.ndarray) else v
        return out


def planar_points(lengths, turret_height, pose):
    """Joint origins in the arm plane (slew 0) and the absolute segment angles."""
    pts = [np.zeros(2), np.array([0.0, turret_height])]
    angles, theta = [], 0.0
    for L, q in zip(lengths, pose[1:]):
        theta += q
        angles.append(theta)
        pts.append(pts[-1] + L * np.array([math.cos(theta), math.sin(theta)]))
    return np.array(pts), np.array(angles)


def cycle_poses(config, n_joints: int, samples: int | None = None) -> np.ndarray:
    """The pitch angles of the mixing cycle's samples (slew set to 0), as the model's cycle."""
    samples = samples or config.samples
    nominal = [0.0] + [math.radians(v) for v in config.nominal_pose_deg[1:n_joints - 1]]
    nominal.append(math.radians(config.tool_pitch_deg) - sum(nominal[1:]))  # the tool arm's pitch, as the cycle
    amp = np.radians(config.knead_amplitude_deg)
    ph = np.radians(config.knead_phase_deg)
    out = []
    for k in range(samples):
        phase = 2 * math.pi * k / samples
        out.append([0.0] + [nominal[j] + amp[j] * math.sin(2 * phase + ph[j]) for j in range(1, n_joints)])
    return np.array(out)


def _exact_section(D, t):
    ro, ri = D / 2, D / 2 - t
    return math.pi * (ro**2 - ri**2), math.pi * (ro**4 - ri**4) / 4


def build_spec(problem=None, *, pose: str | np.ndarray = "worst", max_tool_load_n: float | None = None) -> SizingSpec:
    """The sizing sub-problem of ``problem`` (default: the reference :class:`MixingArmProblem`).

    ``pose``: ``"worst"`` (the baseline cycle's sample of largest vertical compliance),
    ``"nominal"`` or one angle per joint (rad). Planar and vertical: the arm's gravity must be
    along ``-z`` and its turret straight."""
    problem = problem or MixingArmProblem()
    base, ev = problem.base, problem.evaluator
    cfg, SEG, lay = ev.config, len(base.segments), ev.layout
    if lay.gravity_direction != (0.0, 0.0, -1.0) or not lay.straight_turret:
        raise ValueError(f"the sizing sub-problem is planar and vertical: it needs gravity along -z and a straight "
                         f"turret (a = 0, alpha = 90 deg), got gravity {base.gravity_m_per_s2!r}, turret a = "
                         f"{base.turret_a_m!r} m, alpha = {math.degrees(base.turret_alpha_rad)!r} deg")
    L = np.array([s.length_m for s in base.segments])
    tur, kappa, cat, ix = base.turret, cfg.shear_coefficient, base.catalogue, problem.var_names.index
    # the design space's section box and material list, the same for every segment
    box = {tuple(v[ix(f"{k}_mm_{s}")] / 1e3 for v in (problem.xl, problem.xu) for k in ("outer_diameter", "wall_thickness"))
           for s in range(SEG)}
    if len(box) != 1 or len(set(problem.space.segment_materials)) != 1:
        raise ValueError(f"the sizing sub-problem needs one section box and material list for all segments, got "
                         f"{sorted(box)!r}, {problem.space.segment_materials!r}")
    (d_lo, t_lo, d_hi, t_hi), keys = box.pop(), problem.space.segment_materials[0]
    mats = [cat[k] for k in keys]
    density, youngs, shear, yld, cost = (np.array([getattr(m, f) for m in mats]) for f in (
        "density_kg_per_m3", "youngs_modulus_pa", "shear_modulus_pa", "yield_strength_pa", "relative_cost_per_kg"))
    metrics = dict(zip(ev.metric_names, problem.evaluate_metrics(problem.baseline_x[None, :])[0][0]))
    k_joint = np.array([cfg.joint_stiffness_per_rated_torque * metrics[f"rated_torque_nm_{j}"] for j in range(SEG + 1)])
    act = np.array([metrics[f"actuator_mass_kg_{j}"] for j in range(SEG + 1)])
    (At, It), Et = _exact_section(tur.section.outer_diameter_m, tur.section.wall_thickness_m), tur.material.youngs_modulus_pa

    def fixed_parts(points):
        lever_t = points[-1, 0] - points[1, 0]  # turret: vertical, lever constant = tool's x
        c_tur = tur.length_m * lever_t**2 / (Et * It) + tur.length_m / (Et * At)
        c_j = sum((points[-1, 0] - points[j, 0]) ** 2 / k_joint[j] for j in range(1, SEG + 1))
        return c_tur, c_j

    def coefficients(points, angles):
        a = points[-1, 0] - points[1:-1, 0]
        b = points[-1, 0] - points[2:, 0]
        return L * (a**2 + a * b + b**2) / 3, L * np.sin(angles) ** 2, L * np.cos(angles) ** 2

    if isinstance(pose, str):
        if pose == "worst":
            poses = cycle_poses(cfg, SEG + 1)
            D0 = np.array([s.section.outer_diameter_m for s in base.segments])
            t0 = np.array([s.section.wall_thickness_m for s in base.segments])
            E0 = np.array([s.material.youngs_modulus_pa for s in base.segments])
            G0 = np.array([s.material.shear_modulus_pa for s in base.segments])
            A0, I0 = np.array([_exact_section(d, t) for d, t in zip(D0, t0)]).T
            comp = []
            for q in poses:
                pts, ang = planar_points(L, tur.length_m, q)
                cb, cax, csh = coefficients(pts, ang)
                comp.append(sum(fixed_parts(pts)) + np.sum(cb / (E0 * I0) + cax / (E0 * A0) + csh / (kappa * G0 * A0)))
            q = poses[int(np.argmax(comp))]
            pose_name = f"worst of the baseline cycle (sample {int(np.argmax(comp))} of {len(poses)})"
        elif pose == "nominal":
            q = np.radians(cfg.nominal_pose_deg)
            pose_name = "nominal"
        else:
            raise ValueError(f"pose must be 'worst', 'nominal' or {SEG + 1} angles, got {pose!r}")
    else:
        q, pose_name = np.asarray(pose, float), "given"
    pts, ang = planar_points(L, tur.length_m, q)
    cb, cax, csh = coefficients(pts, ang)
    c_tur, c_j = fixed_parts(pts)

    # static load case: tube weights W_k at mid-length, the actuators of joints 2..S at their joints (on the
    # segment before them, as in the evaluation model), head + concrete + the maximum tool load at the tool
    tool_load = (base.head_mass_kg + cfg.concrete_mass_kg) * G_ACC + (
        cfg.max_tool_load_n if max_tool_load_n is None else max_tool_load_n)
    mid = (pts[1:-1, 0] + pts[2:, 0]) / 2
    m0, w0, mw, ww = np.zeros(SEG), np.zeros(SEG), np.zeros((SEG, SEG)), np.zeros((SEG, SEG))
    for s in range(SEG):
        root = pts[s + 1, 0]
        w0[s] = tool_load
        m0[s] = tool_load * (pts[-1, 0] - root)
        for j in range(s + 2, SEG + 1):  # actuators of joints beyond segment s's root joint
            w0[s] += act[j] * G_ACC
            m0[s] += act[j] * G_ACC * (pts[j, 0] - root)
        for k in range(s, SEG):
            ww[s, k] = 1.0
            mw[s, k] = mid[k] - root
    if np.any(mw < -1e-12) or np.any(m0 < 0):
        raise ValueError("the pose has a negative lever arm: the root moments are not posynomials there")
    mw = np.maximum(mw, 0.0)
    turret_cost = tur.material.density_kg_per_m3 * At * tur.length_m * tur.material.relative_cost_per_kg
    budget = cfg.material_cost_budget * ev.baseline_cost() - turret_cost
    notes = {"pose": pose_name, "pose_deg": np.degrees(q).round(4).tolist(),
             "tool_load_n": tool_load, "frozen_actuator_mass_kg": act.tolist(),
             "frozen_joint_stiffness_nm_per_rad": k_joint.tolist(), "cost_budget_segments": budget}
    return SizingSpec(L, q, pts, ang, cb, cax, csh, kappa, c_tur + c_j, c_tur, c_j, m0, mw, w0, ww,
                      cfg.min_safety_factor, budget, tuple(keys), density, youngs, shear, yld, cost, (d_lo, d_hi),
                      (t_lo, t_hi), notes=notes)


# -- numpy: the same formulas ----------------------------------------------------------------
def props(spec: SizingSpec, materials) -> dict:
    """Material property arrays ``(n, S)`` for material indices ``(n, S)`` (or ``(S,)``)."""
    m = np.asarray(materials, int)
    return {"rho": spec.density[m], "E": spec.youngs[m], "G": spec.shear[m], "yld": spec.yield_pa[m],
            "c": spec.cost_per_kg[m]}


def sizing_metrics(spec: SizingSpec, D, t, materials) -> dict:
    """Tube mass (kg), compliance (m/N), stiffness (N/mm), stress ratios and cost, vectorised.

    ``D``, ``t``: ``(n, S)`` in metres; ``materials``: ``(n, S)`` or ``(S,)`` indices.
    """
    D, t = np.atleast_2d(np.asarray(D, float)), np.atleast_2d(np.asarray(t, float))
    p = props(spec, materials)
    A = math.pi * D * t
    I = math.pi * D**3 * t / 8
    L = spec.lengths_m
    mass_seg = p["rho"] * A * L
    comp = spec.fixed_compliance_m_per_n + np.sum(
        spec.c_bend / (p["E"] * I) + spec.c_axial / (p["E"] * A) + spec.c_shear / (spec.shear_coefficient * p["G"] * A),
        axis=-1)
    W = mass_seg * G_ACC
    M = spec.m0 + W @ spec.mw.T
    S = spec.w0 + W @ spec.ww.T
    N = np.abs(np.sin(spec.angles_rad)) * S
    V = np.abs(np.cos(spec.angles_rad)) * S
    sigma = M * (D / 2) / I + N / A
    tau = 2 * V / A
    allow = p["yld"] / spec.safety_factor
    vm = np.sqrt(sigma**2 + 3 * tau**2)
    cost = np.sum(p["c"] * mass_seg, axis=-1)
    return {"tube_mass_kg": mass_seg.sum(-1), "compliance_m_per_n": comp, "stiffness_n_per_mm": 1e-3 / comp,
            "stress_pa": vm, "stress_ratio": vm / allow, "cost": cost}


# -- the geometric program ------------------------------------------------------------------------
class SizingGP:
    """The sizing GP in cvxpy with every material-dependent number a parameter (DPP: the
    problem is compiled once and re-solved in milliseconds for each assignment and target).

    ``mass(materials, k_target)`` minimises the tube mass at a stiffness target (N/mm; None:
    no stiffness constraint); ``max_stiffness(materials)`` maximises the stiffness. Both
    return a dict (status, tube mass, stiffness, D and t in mm) or None when infeasible.
    ``bounds`` (optional): ``((D_lo, D_hi), (t_lo, t_hi))`` per segment in metres, e.g. to fix
    segments (lo = hi) for the brute-force test.
    """

    def __init__(self, spec: SizingSpec, solver: str | None = "CLARABEL", bounds=None):
        import cvxpy as cp  # lazy: cvxpy takes seconds to import and only the GP solve needs it

        self.spec, self.cp, self.solver = spec, cp, solver
        S = spec.n_seg
        self.D = D = cp.Variable(S, pos=True, name="D")
        self.t = t = cp.Variable(S, pos=True, name="t")
        par = lambda name: cp.Parameter(S, pos=True, name=name)  # noqa: E731 - one line: the module is at its size cap
        self.p_mass, self.p_cost = par("mass_coef"), par("cost_coef")
        self.p_bend, self.p_area = par("bend_coef"), par("area_coef")
        self.p_weight = par("weight_coef")  # W_k = weight_coef_k D_k t_k
        self.p_allow2 = par("allow_sq_inv")  # 1 / allow^2
        self.p_cmax = cp.Parameter(pos=True, name="compliance_budget")
        self.p_dlo, self.p_dhi, self.p_tlo, self.p_thi = par("d_lo"), par("d_hi"), par("t_lo"), par("t_hi")
        self.set_bounds(bounds)
        mass = sum(self.p_mass[s] * D[s] * t[s] for s in range(S))
        comp = sum(self.p_bend[s] * D[s] ** -3 * t[s] ** -1 + self.p_area[s] * D[s] ** -1 * t[s] ** -1
                   for s in range(S))
        cost = sum(self.p_cost[s] * D[s] * t[s] for s in range(S))
        W = [self.p_weight[k] * D[k] * t[k] for k in range(S)]
        cons = [D >= self.p_dlo, D <= self.p_dhi, t >= self.p_tlo, t <= self.p_thi, cost <= spec.cost_budget]
        sn, cs = np.abs(np.sin(spec.angles_rad)), np.abs(np.cos(spec.angles_rad))
        for s in range(S):
            M = spec.m0[s] + sum(spec.mw[s, k] * W[k] for k in range(S) if spec.mw[s, k] > 0)
            Sw = spec.w0[s] + sum(W[k] for k in range(S) if spec.ww[s, k] > 0)
            # sigma = M D / (2 I) + N / A = 4 M / (pi D^2 t) + N / (pi D t); tau = 2 V / A
            sigma = 4 / math.pi * M * D[s] ** -2 * t[s] ** -1
            if sn[s] > 1e-12:
                sigma = sigma + sn[s] / math.pi * Sw * D[s] ** -1 * t[s] ** -1
            lhs = sigma**2
            if cs[s] > 1e-12:
                lhs = lhs + 3 * (2 * cs[s] / math.pi * Sw * D[s] ** -1 * t[s] ** -1) ** 2
            cons.append(lhs * self.p_allow2[s] <= 1)
        self.n_solves = self.n_inaccurate = self.n_unverified = 0
        self.cons_stiff = comp <= self.p_cmax
        self.prob_mass = cp.Problem(cp.Minimize(mass), cons + [self.cons_stiff])
        self.prob_stiff = cp.Problem(cp.Minimize(comp), cons)
        # is_dgp takes dpp=, behind cvxpy's caching decorator, which its annotations hide
        assert self.prob_mass.is_dgp(dpp=True) and self.prob_stiff.is_dgp(dpp=True)  # type: ignore[call-arg]

    def set_bounds(self, bounds=None):
        s = self.spec
        if bounds is None:
            bounds = [(s.d_bounds_m, s.t_bounds_m)] * s.n_seg
        b = np.array(bounds, float)  # (S, 2, 2)
        self.p_dlo.value, self.p_dhi.value = b[:, 0, 0], b[:, 0, 1]
        self.p_tlo.value, self.p_thi.value = b[:, 1, 0], b[:, 1, 1]

    def _set(self, materials):
        s, p = self.spec, props(self.spec, materials)
        self.p_mass.value = p["rho"] * math.pi * s.lengths_m
        self.p_cost.value = p["c"] * p["rho"] * math.pi * s.lengths_m
        self.p_weight.value = G_ACC * p["rho"] * math.pi * s.lengths_m
        self.p_bend.value = 8 * np.maximum(s.c_bend, 1e-300) / (math.pi * p["E"])
        self.p_area.value = (s.c_axial / p["E"] + s.c_shear / (s.shear_coefficient * p["G"])) / math.pi
        self.p_allow2.value = (s.safety_factor / p["yld"]) ** 2

    def _solve(self, prob):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "Solution may be inaccurate": counted and verified instead
            try:
                prob.solve(gp=True, solver=self.solver)
            except self.cp.error.SolverError:
                return False
        self.n_solves += 1
        if prob.status == "optimal_inaccurate":
            self.n_inaccurate += 1
        return prob.status in ("optimal", "optimal_inaccurate")

    def _result(self, prob, materials, k_target=None):
        D, t = np.array(self.D.value, float), np.array(self.t.value, float)
        m = sizing_metrics(self.spec, D[None], t[None], materials)
        s, tol = self.spec, 1e-6
        lo_d, hi_d, lo_t, hi_t = self.p_dlo.value, self.p_dhi.value, self.p_tlo.value, self.p_thi.value
        verified = bool(np.all(m["stress_ratio"][0] <= 1 + tol) and m["cost"][0] <= s.cost_budget * (1 + tol)
                        and np.all(D >= lo_d * (1 - tol)) and np.all(D <= hi_d * (1 + tol))
                        and np.all(t >= lo_t * (1 - tol)) and np.all(t <= hi_t * (1 + tol))
                        and (k_target is None or m["stiffness_n_per_mm"][0] >= k_target * (1 - tol)))
        if not verified:
            self.n_unverified += 1
        return {"status": prob.status, "verified": verified, "materials": [int(v) for v in materials],
                "tube_mass_kg": float(m["tube_mass_kg"][0]), "stiffness_n_per_mm": float(m["stiffness_n_per_mm"][0]),
                "gp_objective": float(prob.value), "D_mm": (D * 1e3).tolist(), "t_mm": (t * 1e3).tolist(),
                "max_stress_ratio": float(m["stress_ratio"][0].max()), "cost": float(m["cost"][0])}

    def mass(self, materials, k_target_n_per_mm: float | None):
        self._set(materials)
        cmax = 1e3 if k_target_n_per_mm is None else 1e-3 / k_target_n_per_mm - self.spec.fixed_compliance_m_per_n
        if cmax <= 0:
            return None  # stiffer than the frozen turret and joints allow
        self.p_cmax.value = cmax
        if not self._solve(self.prob_mass):
            return None
        return self._result(self.prob_mass, materials, k_target_n_per_mm)

    def max_stiffness(self, materials):
        self._set(materials)
        if not self._solve(self.prob_stiff):
            return None
        return self._result(self.prob_stiff, materials)


# -- the same sub-problem for the GA and NSGA-II ------------------------------------------------------
class SizingProblem:
    """The sizing sub-problem in the problem protocol of :mod:`mixopt.optimisers.base`.

    Genes (mm): ``D_0, t_0, ..., D_{S-1}, t_{S-1}`` and, with ``materials=None``, ``S`` material
    indices (categorical, as in the full problem). ``target_n_per_mm``: None for the
    bi-objective problem (NSGA-II: minimise tube mass, maximise stiffness), or a stiffness
    target, which becomes the constraint ``1 - k / target <= 0`` (the GA). Constraints:
    ``stress_ratio_s - 1`` (S), ``cost / budget - 1`` and the target. Fitness (maximised):
    the mass score ``(m_hi - m) / (m_hi - m_lo)`` (``m_lo``, ``m_hi``: the lightest and
    heaviest designs of the box for any material) when feasible, ``-1 - violation`` otherwise
    (feasible designs always rank above infeasible ones, as in the full problem).
    """

    objective_names = ("tube_mass_kg", "stiffness_n_per_mm")
    objective_senses = (-1, 1)

    def __init__(self, spec: SizingSpec, *, materials=None, target_n_per_mm: float | None = None, hv_reference=None):
        self.spec = spec
        self.materials = None if materials is None else tuple(int(m) for m in materials)
        self.target = None if target_n_per_mm is None else float(target_n_per_mm)
        (dl, dh), (tl, th) = spec.d_bounds_m, spec.t_bounds_m
        SEG = spec.n_seg
        geo_l = [dl * 1e3, tl * 1e3] * SEG
        geo_h = [dh * 1e3, th * 1e3] * SEG
        nm = len(spec.materials)
        if self.materials is None:
            self.xl = np.array(geo_l + [0.0] * SEG)
            self.xu = np.array(geo_h + [nm - 1.0] * SEG)
        else:
            self.xl, self.xu = np.array(geo_l), np.array(geo_h)
        self.integrality = np.arange(len(self.xl)) >= 2 * SEG
        self.var_names = tuple(f"{k}_{s}" for s in range(SEG) for k in ("D_mm", "t_mm")) + (
            () if self.materials is not None else tuple(f"material_{s}" for s in range(SEG)))
        self.constraint_names = tuple(f"stress_{s}" for s in range(SEG)) + ("material_cost",) + (
            () if self.target is None else ("stiffness_target",))
        m_all = [spec.density.min() * math.pi * dl * tl * spec.lengths_m.sum(),
                 spec.density.max() * math.pi * dh * th * spec.lengths_m.sum()]
        self.mass_range = tuple(float(v) for v in m_all)
        self.hv_reference = None if hv_reference is None else np.asarray(hv_reference, float)

    @property
    def n_var(self) -> int:
        return len(self.xl)

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(CATEGORICAL if i else CONTINUOUS for i in self.integrality)

    @property
    def choices(self) -> tuple:
        return tuple(tuple(self.spec.materials) if i else None for i in self.integrality)

    def repair(self, X) -> np.ndarray:
        return repair_box(X, self.xl, self.xu, self.integrality)

    @property
    def n_obj(self) -> int:
        return 2

    @property
    def n_constr(self) -> int:
        return len(self.constraint_names)

    def split(self, X):
        X, SEG = np.atleast_2d(np.asarray(X, float)), self.spec.n_seg
        D, t = X[:, 0:2 * SEG:2] / 1e3, X[:, 1:2 * SEG:2] / 1e3
        mats = np.broadcast_to(np.array(self.materials), (len(X), SEG)) if self.materials is not None else \
            np.rint(X[:, 2 * SEG:]).astype(int)
        return D, t, mats

    def evaluate(self, X) -> Evaluation:
        X = np.atleast_2d(np.asarray(X, float))
        if X.shape[1] != self.n_var:
            raise ValueError(f"X must have {self.n_var} columns {list(self.var_names)}, got shape {X.shape}")
        D, t, mats = self.split(X)
        m = sizing_metrics(self.spec, D, t, mats)
        parts = [m["stress_ratio"] - 1, (m["cost"] / self.spec.cost_budget - 1)[:, None]]
        if self.target is not None:
            parts.append((1 - m["stiffness_n_per_mm"] / self.target)[:, None])
        g = np.hstack(parts)
        lo, hi = self.mass_range
        raw = (hi - m["tube_mass_kg"]) / (hi - lo)
        obj = np.column_stack([m["tube_mass_kg"], m["stiffness_n_per_mm"]])
        return Evaluation.scored(X, obj, g, raw, -1.0)


__all__ = ["G_ACC", "SizingGP", "SizingProblem", "SizingSpec", "build_spec", "cycle_poses",
           "planar_points", "props", "sizing_metrics"]
