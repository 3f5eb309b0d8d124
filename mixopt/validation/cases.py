"""Model-validation study: the design model checked against independent models.

The paper (section 2.2.4, 3.1.4) validates its dynamic model against ADAMS and a physical
prototype. Neither exists here. The stand-ins are independent, higher-fidelity simulations:

* **multibody** (:mod:`.validation_multibody`): MuJoCo, loaded from our URDF export, first as
  the same ideal rigid model (torques must agree to 1e-6), then with the effects the design
  model leaves out (joint friction, rotor inertia, a different drive-loss model) under a
  tracking controller whose feedforward is our model's torques: claims C8 and C16. The same
  module holds the time-step convergence study (C17) and the closed-loop linearisation (C18);
* **structure** (:mod:`.validation_structure`): a 3-D frame finite-element model (PyNiteFEA)
  of the arm in its worst pose against our unit-load stiffness and root stresses, and the
  fatigue assessment of the tube roots (rainflow counting, S-N curves, Miner's rule);
* **calibration** (:mod:`.validation_calibration`): D-H parameter identification from
  synthetic pose measurements.

This module holds what they share - the sized arm of a design, the mixing cycles as
continuous-time trajectories, the tool load, our drive-energy model in numpy and the
internal (root) wrenches of the rigid arm - and :func:`run_validation`, which runs it all.

"Prototype" rows are an independent simulation, never a physical test.
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, replace
from functools import cache, cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..evaluation import model as evmodel
from ..evaluation.cycle import cycle_samples
from ..model import symbolic
from ..spec.arm import ArmSpec
from ..spec.mixing_arm import MixingArmSpec

#: Samples per period at which the cycle's finite Fourier series is read (it holds harmonics
#: up to 3, so 16 samples determine it exactly; see :class:`CycleTrajectory`).
_FOURIER_SAMPLES = 16


# -- designs ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignCase:
    """One design as hardware: genes, the tube-level arm with the actuators the evaluation sized
    for it, and its evaluation metrics (by name)."""

    name: str
    x: np.ndarray
    mixing_arm: MixingArmSpec
    metrics: dict
    source: str = ""

    @cached_property
    def arm(self) -> ArmSpec:
        """The rigid-body arm (D-H rows, lumped link inertias) of the sized design."""
        return self.mixing_arm.to_arm()

    @cached_property
    def dynamics(self):
        return self.arm.dynamics()

    @property
    def n(self) -> int:
        return self.arm.n_joints

    @property
    def rated_torque_nm(self) -> np.ndarray:
        return np.array([self.metrics[f"rated_torque_nm_{j}"] for j in range(self.n)])

    def joint_stiffness_nm_per_rad(self, config) -> np.ndarray:
        """Joint stiffness of the evaluation: coefficient x rated torque."""
        return config.joint_stiffness_per_rated_torque * self.rated_torque_nm


def sized_design(problem, x, name: str = "design", source: str = "") -> DesignCase:
    """The design ``x`` with the actuator masses its evaluation sized (exact: the evaluation's
    inward Newton-Euler places each sized actuator before moving in, see
    :mod:`mixopt.evaluation.model`)."""
    x = np.asarray(x, dtype=float)
    e = problem.evaluate(x[None])
    arm = problem.decode(x)
    joints = tuple(replace(j, actuator_mass_kg=float(e.metric(f"actuator_mass_kg_{i}")[0]))
                   for i, j in enumerate(arm.joints))
    return DesignCase(name, x, replace(arm, joints=joints), e.row(0), source)


def optimised_x(problem, source: str = "auto", *, compare_path: str | Path | None = None,
                lhs_samples: int = 2000, seed: int = 11) -> tuple[np.ndarray, str]:
    """The "optimised" design and where it came from.

    ``source``: ``"compare"`` - the best GA run's ``x`` in ``compare_path``
    (``results/compare.json``); ``"lhs"`` - the fittest feasible design of a Latin hypercube
    sample of ``lhs_samples`` designs (``seed``); ``"auto"`` - compare if the file exists, else
    lhs; or a gene vector itself.
    """
    if not isinstance(source, str):
        x = np.asarray(source, float)
        problem.space.check(x[None])
        return x, "given gene vector"
    if source not in ("auto", "compare", "lhs"):
        raise ValueError(f"source must be 'auto', 'compare', 'lhs' or a gene vector, got {source!r}")
    path = Path(compare_path) if compare_path is not None else None
    if source in ("auto", "compare") and path is not None and path.exists():
        doc = json.loads(path.read_text())
        ga = [r for r in doc.get("runs", []) if r.get("method") == "ga" and "x" in r and r.get("feasible", True)]
        if ga:
            best = max(ga, key=lambda r: r["fitness"])
            return np.asarray(best["x"], float), (f"best GA run of {path.name} (run {best.get('task', {}).get('run')}, "
                                                  f"fitness {best['fitness']:.4f})")
        if source == "compare":
            raise ValueError(f"{path} holds no feasible GA run with an 'x'")
    elif source == "compare":
        raise FileNotFoundError(f"no compare results at {path} (run python -m benchmarks.compare first)")
    X = problem.space.latin_hypercube(lhs_samples, seed)
    ev = problem.evaluate(X)
    if not ev.feasible.any():
        raise RuntimeError(f"no feasible design in a {lhs_samples}-design Latin hypercube sample (seed {seed})")
    i = int(np.argmax(np.where(ev.feasible, ev.fitness, -np.inf)))
    return X[i], (f"fittest feasible design of a {lhs_samples}-design Latin hypercube sample (seed {seed}, "
                  f"fitness {ev.fitness[i]:.4f}); no GA result was available")


# -- mixing cycles -----------------------------------------------------------------------------
@dataclass(frozen=True)
class CycleCase:
    """A working cycle. ``joint_range_deg``: a number, ``"own"`` (the design's working-range gene)
    or ``"baseline"`` (the baseline's); ``None`` fields take the evaluation config's values."""

    name: str
    description: str
    joint_range_deg: float | str = "own"
    boom_angle_deg: float | None = None
    mixing_resistance_mean_n: float | None = None
    concrete_mass_kg: float | None = None


DEFAULT_CYCLES = (
    CycleCase("design", "the design's own cycle: its joint range, 300 N mean drag, 15 kg concrete, boom 30 deg"),
    CycleCase("standard", "the baseline's design cycle (100 deg sweep) run by every arm: a like-for-like energy "
              "comparison", joint_range_deg="baseline"),
    CycleCase("high_load", "high load: 450 N mean drag (peak 504 N, the top of the paper's 0-500 N range), "
              "own joint range", mixing_resistance_mean_n=450.0),
    CycleCase("wide_boom", "wide sweep at a raised boom: 150 deg joint range, boom 50 deg", joint_range_deg=150.0,
              boom_angle_deg=50.0),
)


@dataclass(frozen=True)
class CycleCondition:
    """A cycle resolved for one design: the numbers the trajectory and the load need."""

    name: str
    joint_range_rad: float
    boom_angle_rad: float
    mixing_resistance_mean_n: float
    concrete_weight_n: float
    period_s: float
    variation: float
    drag_regularisation_m_per_s: float

    def as_dict(self) -> dict:
        return {"joint_range_deg": math.degrees(self.joint_range_rad),
                "boom_angle_deg": math.degrees(self.boom_angle_rad),
                "mixing_resistance_mean_n": self.mixing_resistance_mean_n, "concrete_weight_n": self.concrete_weight_n,
                "period_s": self.period_s}


def resolve_cycle(problem, design: DesignCase, cycle: CycleCase) -> CycleCondition:
    cfg = problem.evaluator.config
    base = problem.evaluator.default_condition()
    if cycle.joint_range_deg == "own":
        rng = design.mixing_arm.working_range_rad
    elif cycle.joint_range_deg == "baseline":
        rng = problem.base.working_range_rad
    else:
        rng = math.radians(float(cycle.joint_range_deg))
    boom = base[2] if cycle.boom_angle_deg is None else math.radians(cycle.boom_angle_deg)
    drag = base[0] if cycle.mixing_resistance_mean_n is None else cycle.mixing_resistance_mean_n
    weight = base[1] if cycle.concrete_mass_kg is None else cycle.concrete_mass_kg * 9.81
    return CycleCondition(cycle.name, float(rng), float(boom), float(drag), float(weight), cfg.period_s,
                          cfg.mixing_resistance_variation, cfg.drag_regularisation_m_per_s)


def cycle_constants(problem) -> dict:
    ev = problem.evaluator
    return dict(zip(evmodel.constant_names(ev.n_seg), ev.constants))


@dataclass(frozen=True)
class CycleTrajectory:
    """The mixing cycle of :mod:`mixopt.evaluation.cycle` at any time, not only on its grid.

    The cycle is a finite Fourier series (slew at the fundamental, kneading at harmonic 2,
    load shape at harmonic 3), so its samples on a uniform grid of 16 points per period
    determine it exactly; :meth:`at` evaluates that trigonometric interpolant and its exact
    time derivatives. The series comes from ``cycle_samples`` itself, so the formulas are
    written once.
    """

    period_s: float
    q_hat: np.ndarray  # (n, H) complex one-sided Fourier coefficients
    shape_hat: np.ndarray  # (H,)

    @classmethod
    def from_cycle(cls, problem, cond: CycleCondition) -> "CycleTrajectory":
        n = problem.evaluator.n_seg + 1
        cyc = cycle_samples(_FOURIER_SAMPLES, n, cond.joint_range_rad, cond.boom_angle_rad, cycle_constants(problem))
        q = np.hstack([np.array(ca.evalf(v)) for v in cyc.q])
        return cls(cond.period_s, _one_sided(q), _one_sided(np.array(cyc.load_shape, float)[None])[0])

    def at(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``q, qd, qdd`` (each ``(n, N)``) and the load shape ``(N,)`` at times ``t`` (s)."""
        t = np.atleast_1d(np.asarray(t, float))
        w = 2 * math.pi / self.period_s
        h = np.arange(self.q_hat.shape[1])
        e = np.exp(1j * w * np.outer(h, t))  # (H, N)
        q = (self.q_hat @ e).real
        qd = ((self.q_hat * (1j * w * h)) @ e).real
        qdd = ((self.q_hat * (-(w * h) ** 2)) @ e).real
        return q, qd, qdd, (self.shape_hat @ e).real


def _one_sided(x: np.ndarray) -> np.ndarray:
    """Coefficients c_h with x(t) = Re sum_h c_h exp(i h w t), from N uniform samples per period."""
    N = x.shape[-1]
    X = np.fft.rfft(x, axis=-1) / N
    X[..., 1:] *= 2
    if N % 2 == 0:
        X[..., -1] /= 2  # the Nyquist term is not doubled
    return X


def grid_samples(problem, cond: CycleCondition, samples: int):
    """``q, qd, qdd, load_shape`` on the evaluation's grid ``t_k = k T / samples`` (from cycle.py)."""
    n = problem.evaluator.n_seg + 1
    cyc = cycle_samples(samples, n, cond.joint_range_rad, cond.boom_angle_rad, cycle_constants(problem))
    q, qd, qdd = (np.hstack([np.array(ca.evalf(v)) for v in s]) for s in (cyc.q, cyc.qd, cyc.qdd))
    return q, qd, qdd, np.array(cyc.load_shape, float)


# -- the tool load --------------------------------------------------------------------------------
def tool_force(cond: CycleCondition, v_tool: np.ndarray, load_shape: np.ndarray) -> np.ndarray:
    """Force on the tool (N, base frame, ``(3, N)``): mixing drag opposing the tool velocity
    ``v_tool`` (regularised as in the evaluation) plus the concrete's weight."""
    v = np.asarray(v_tool, float).reshape(3, -1)
    speed = np.sqrt((v**2).sum(0) + cond.drag_regularisation_m_per_s**2)
    drag = cond.mixing_resistance_mean_n * (1 + cond.variation * np.asarray(load_shape, float).ravel())
    return -drag * v / speed + np.array([[0.0], [0.0], [-cond.concrete_weight_n]])


def tool_velocity(dyn, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
    J = dyn.jacobian(q)
    J = J[None] if J.ndim == 2 else J
    return np.einsum("kij,jk->ik", J[:, :3, :], qd.reshape(J.shape[2], -1))


def reference_motion(problem, design: DesignCase, cond: CycleCondition, t) -> dict:
    """Reference joint motion, tool load and OUR model's torques at times ``t``."""
    traj = CycleTrajectory.from_cycle(problem, cond)
    q, qd, qdd, shape = traj.at(t)
    v = tool_velocity(design.dynamics, q, qd)
    f = tool_force(cond, v, shape)
    tau = design.dynamics.inverse_dynamics(q, qd, qdd, f)
    return {"t": np.atleast_1d(t), "q": q, "qd": qd, "qdd": qdd, "shape": shape, "v_tool": v, "f_tool": f,
            "tau": tau}


# -- our drive-energy model, in numpy -----------------------------------------------------------------
def design_model_energy(tau: np.ndarray, qd: np.ndarray, dt: float, rated: np.ndarray, config) -> float:
    """Electrical energy (J) by the evaluation's drive model: gear efficiency both ways, copper
    loss ``c tau^2 / rated``, no regeneration (per joint); rectangle rule at step ``dt``."""
    p_mech = tau * qd
    eta = config.gear_efficiency
    p_motor = np.maximum(p_mech, 0) / eta - np.maximum(-p_mech, 0) * eta
    p_cu = config.copper_loss_w_per_nm * tau**2 / np.asarray(rated, float)[:, None]
    return float(np.maximum(p_motor + p_cu, 0).sum() * dt)


def useful_work(cond: CycleCondition, v_tool: np.ndarray, load_shape: np.ndarray, dt: float) -> float:
    """Work done on the concrete (J): drag x distance."""
    speed2 = (v_tool**2).sum(0)
    drag = cond.mixing_resistance_mean_n * (1 + cond.variation * load_shape)
    return float((drag * speed2 / np.sqrt(speed2 + cond.drag_regularisation_m_per_s**2)).sum() * dt)


# -- internal wrenches of the rigid arm ------------------------------------------------------------------
@cache
def internal_wrench_function(n: int) -> ca.Function:
    """``(q, qd, qdd, w, p) -> (tau, f_root, m_root, f_inertia, m_inertia, com, origins)``.

    The inward Newton-Euler pass of :mod:`mixopt.model.symbolic` with the tool wrench ``w``
    (force; moment, base frame, exerted *on* the tool at the tool point) entering the recursion
    at the tip, as in the evaluation. ``f_root, m_root`` (3 x n, base frame): the wrench link
    ``i-1`` exerts on link ``i`` at its joint origin (the tube root); ``f_inertia, m_inertia``:
    ``m (a_c - g)`` and ``I wd + w x I w`` of each link (base frame; the structure feels their
    negatives at the COM); ``com`` (3 x n) and the joint origins (3 x (n+1)), base frame.
    """
    s = symbolic.symbols(n)
    ch = symbolic.chain(s.q, s.p, n)
    motion = symbolic.rnea_forward(ch, s.qd, s.qdd)
    Rn = ch.R[-1]
    f = -ca.mtimes(Rn.T, s.w[:3])
    m = -ca.mtimes(Rn.T, s.w[3:]) + ca.cross(ch.tool, f)
    tau, fr, mr, fi, mi, com = [None] * n, [None] * n, [None] * n, [None] * n, [None] * n, [None] * n
    for i in reversed(range(n)):
        if i + 1 < n:
            R_next = ch.rel_R[i + 1]
            f, m = ca.mtimes(R_next, f), ca.mtimes(R_next, m)
        L, mo = ch.links[i], motion[i]
        f, m, tau[i] = symbolic.rnea_backward_step(mo, L.mass, L.com, L.inertia, f, m)
        R = ch.R[i + 1]
        fr[i], mr[i] = ca.mtimes(R, f), ca.mtimes(R, m)
        vcd = ca.cross(mo.wd, L.com) + ca.cross(mo.w, ca.cross(mo.w, L.com)) + mo.vd
        fi[i] = ca.mtimes(R, L.mass * vcd)
        mi[i] = ca.mtimes(R, ca.mtimes(L.inertia, mo.wd) + ca.cross(mo.w, ca.mtimes(L.inertia, mo.w)))
        com[i] = ch.o[i + 1] + ca.mtimes(R, L.com)
    outs = [ca.vertcat(*tau), ca.horzcat(*fr), ca.horzcat(*mr), ca.horzcat(*fi), ca.horzcat(*mi), ca.horzcat(*com),
            ca.horzcat(*ch.o)]
    return ca.Function("internal_wrenches", [s.q, s.qd, s.qdd, s.w, s.p], outs,
                       ["q", "qd", "qdd", "w", "p"], ["tau", "f_root", "m_root", "f_inertia", "m_inertia", "com",
                                                      "origins"], {"cse": True})


def internal_wrenches(arm: ArmSpec, q, qd, qdd, f_tool) -> dict:
    """:func:`internal_wrench_function` over ``N`` samples: arrays ``(N, 3, n)`` (``tau``: ``(n, N)``)."""
    n = arm.n_joints
    q = np.asarray(q, float).reshape(n, -1)
    N = q.shape[1]
    w = np.vstack([np.asarray(f_tool, float).reshape(3, N), np.zeros((3, N))])
    fn = internal_wrench_function(n).map(N)
    out = fn(q, np.asarray(qd, float).reshape(n, N), np.asarray(qdd, float).reshape(n, N), w, arm.parameters())
    tau = np.array(out[0])
    res = {"tau": tau}
    for name, val, cols in zip(("f_root", "m_root", "f_inertia", "m_inertia", "com", "origins"), out[1:],
                               (n, n, n, n, n, n + 1)):
        res[name] = np.array(val).reshape(3, N, cols).transpose(1, 0, 2)
    return res


def tube_sections(mixing_arm: MixingArmSpec) -> list[dict]:
    """Per tube (turret first): E, G (Pa), A (m^2), I, J (m^4), outer radius (m), yield (Pa), material."""
    out = []
    for t in mixing_arm.tubes:
        s = t.section
        out.append({"E": t.material.youngs_modulus_pa, "G": t.material.shear_modulus_pa, "A": s.area_m2,
                    "I": s.second_moment_m4, "J": s.polar_moment_m4, "ro": s.outer_radius_m,
                    "yield": t.material.yield_strength_pa, "material": t.material.key, "label": t.label,
                    "length": t.length_m})
    return out


def root_von_mises(mixing_arm: MixingArmSpec, wrenches: dict) -> np.ndarray:
    """Von Mises stress (Pa) at every tube root, ``(n_tubes, N)``, by the evaluation's formula
    (:func:`mixopt.evaluation.structure.von_mises_root`)."""
    from ..evaluation import structure as st

    secs = tube_sections(mixing_arm)
    f, m, o = wrenches["f_root"], wrenches["m_root"], wrenches["origins"]
    N = f.shape[0]
    out = np.empty((len(secs), N))
    fs, ms, es = ca.SX.sym("f", 3), ca.SX.sym("m", 3), ca.SX.sym("e", 3)
    props = ca.SX.sym("props", 4)
    vm = ca.Function("vm", [fs, ms, es, props], [st.von_mises_root(fs, ms, es, props[0], props[1], 2 * props[1],
                                                                    props[2])])
    for i, sec in enumerate(secs):
        e = o[:, :, i + 1] - o[:, :, i]
        e = e / np.linalg.norm(e, axis=1, keepdims=True)
        out[i] = np.array(vm.map(N)(f[:, :, i].T, m[:, :, i].T, e.T, [sec["A"], sec["I"], sec["ro"], 0.0])).ravel()
    return out


# -- orchestration ------------------------------------------------------------------------------------------
QUICK_CYCLES = DEFAULT_CYCLES[:2]


@dataclass
class ValidationSettings:
    """What :func:`run_validation` does; :meth:`quick_settings` is the smoke-test size.

    ``cycle_convergence``: the evaluation's time-sampling study
    (``benchmarks.sampling.convergence_study``'s result), passed in by the caller with
    ``cycle_convergence_source`` saying where it came from (``None``: not available).
    """

    optimised: object = "auto"
    compare_path: str | None = None
    lhs_samples: int = 2000
    cycles: tuple = DEFAULT_CYCLES
    sim_cycles: int = 2
    timesteps_s: tuple = (0.004, 0.002, 0.001, 0.0005, 0.00025)
    convergence_tol: float = 0.005
    fe_designs: int = 20
    stability_boom_deg: tuple = tuple(float(b) for b in range(0, 181, 15))
    stability_slew_deg: tuple = (-90.0, 0.0, 45.0, 90.0, 180.0)
    calibration_poses: int = 40
    fatigue_samples: int = 256
    friction_sensitivity: tuple = (0.5, 2.0)
    tanh_check: bool = True
    cycle_convergence: dict | None = None
    cycle_convergence_source: str = "not run"
    seed: int = 2024
    quick: bool = False

    @classmethod
    def quick_settings(cls, **kw) -> "ValidationSettings":
        base = dict(lhs_samples=300, cycles=QUICK_CYCLES, timesteps_s=(0.004, 0.002), fe_designs=2,
                    stability_boom_deg=(0.0, 90.0, 180.0), stability_slew_deg=(0.0,), calibration_poses=20,
                    fatigue_samples=128, friction_sensitivity=(), tanh_check=False, quick=True)
        base.update(kw)
        return cls(**base)


def run_validation(settings: ValidationSettings | None = None, *, progress=print) -> dict:
    """Run every part of the study and return one document (JSON-serialisable once the
    ``multibody["_series"]`` time series, kept for the figures, are dropped)."""
    from ..problem import MixingArmProblem
    from . import calibration as vcal
    from . import multibody as vmb
    from . import structure as vst

    s = settings or ValidationSettings()
    say = progress or (lambda *a, **k: None)
    t_start = time.perf_counter()
    timings = {}
    problem = MixingArmProblem()
    x_opt, src = optimised_x(problem, s.optimised, compare_path=s.compare_path, lhs_samples=s.lhs_samples,
                             seed=s.seed)
    designs = [sized_design(problem, problem.baseline_x, "baseline", "the shipped reference arm"),
               sized_design(problem, x_opt, "optimised", src)]
    doc = {"settings": _settings_doc(s), "designs": {d.name: _design_doc(problem, d) for d in designs}}

    def part(name, fn):
        t0 = time.perf_counter()
        say(f"validation: {name} ...")
        doc[name] = fn()
        timings[name] = time.perf_counter() - t0
        say(f"validation: {name} done in {timings[name]:.1f} s")

    part("timestep_convergence", lambda: vmb.timestep_convergence(problem, designs[0], s.cycles[0], s.timesteps_s,
                                                                   tol=s.convergence_tol, sim_cycles=s.sim_cycles))
    dt = doc["timestep_convergence"]["chosen_timestep_s"]
    doc["cycle_convergence"] = vmb.cycle_metric_convergence(s.cycle_convergence, s.cycle_convergence_source)
    part("ideal_check", lambda: vmb.ideal_checks(problem, designs, s.cycles))
    part("multibody", lambda: vmb.multibody_study(problem, designs, s.cycles, timestep=dt, sim_cycles=s.sim_cycles,
                                                  friction_sensitivity=s.friction_sensitivity,
                                                  tanh_check=s.tanh_check))
    part("stability", lambda: vmb.stability_study(problem, designs, s.stability_boom_deg, s.stability_slew_deg))
    part("fe", lambda: vst.fe_study(problem, designs, s.fe_designs, seed=s.seed))
    part("calibration", lambda: vcal.calibration_study(designs[0].arm, s.calibration_poses, seed=s.seed))
    part("fatigue", lambda: vst.fatigue_study(problem, designs, s.cycles, samples=s.fatigue_samples))
    doc["claims"] = claims(doc)
    doc["timings_s"] = {**timings, "total": time.perf_counter() - t_start}
    return doc


def _settings_doc(s: ValidationSettings) -> dict:
    d = {k: getattr(s, k) for k in ("lhs_samples", "sim_cycles", "timesteps_s", "convergence_tol", "fe_designs",
                                    "stability_boom_deg", "stability_slew_deg", "calibration_poses", "fatigue_samples",
                                    "friction_sensitivity", "tanh_check", "cycle_convergence_source", "seed", "quick")}
    d["optimised"] = s.optimised if isinstance(s.optimised, str) else list(map(float, s.optimised))
    d["cycles"] = [dict(c.__dict__) for c in s.cycles]
    return d


def _design_doc(problem, d: DesignCase) -> dict:
    keys = ("mass_kg", "stiffness_n_per_mm", "worst_direction_stiffness_n_per_mm", "strength_margin_mpa",
            "efficiency_pct", "energy_j", "f1_hz", "min_safety_factor", "fitness", "feasible")
    return {"source": d.source, "x": dict(zip(problem.var_names, map(float, d.x))),
            "metrics": {k: d.metrics[k] for k in keys},
            "deflection_mm": d.metrics["deflection_mm"],
            "actuator_mass_kg": [j.actuator_mass_kg for j in d.mixing_arm.joints],
            "rated_torque_nm": d.rated_torque_nm.tolist(),
            "materials": [t.material.key for t in d.mixing_arm.tubes]}


# -- claims -------------------------------------------------------------------------------------------------
PAPER_C8_PCT = -9.8
C8_BAND_PCT = 2.0
SIMULATION_NOTE = ("the paper's reference (ADAMS) and prototype are replaced by an independent, higher-fidelity "
                   "simulation: MuJoCo with joint friction, rotor inertia and a different drive-loss model. It is not "
                   "a physical test.")


def claims(doc: dict) -> dict:
    """Verdicts on C8, C16, C17, C18, with the criterion each was judged by (fixed before the runs)."""
    out = {}
    hf = [r for r in doc["multibody"]["runs"] if r["effects"] == "high_fidelity"]
    overall = max(r["torque_rmse_pct"]["overall"] for r in hf)
    joint = max(max(r["torque_rmse_pct"]["per_joint"]) for r in hf)
    pos = max(r["peak_position_error_mm"] for r in hf)
    parts = {"overall_torque_rmse_below_8pct": overall < 8.0, "every_joint_torque_rmse_below_8pct": joint < 8.0,
             "peak_position_error_below_5mm": pos < 5.0}
    out["C16"] = {"claim": "model vs high-fidelity multibody reference: joint torque RMSE < 8 %, peak position error "
                           "< 5 mm (paper 2.2.4)",
                  "ours": {"worst_overall_torque_rmse_pct": overall, "worst_single_joint_torque_rmse_pct": joint,
                           "worst_peak_position_error_mm": pos, "cycles": sorted({r["cycle"] for r in hf})},
                  "parts": parts, "verdict": _verdict(list(parts.values())),
                  "criterion": "every high-fidelity run (both designs, every cycle); the torque RMSE read both over "
                               "all joints together and joint by joint; reproduced only if all three hold",
                  "note": SIMULATION_NOTE}
    e = doc["multibody"]["energy_claim"]
    primary = "standard" if "standard" in e else "design"
    v = e[primary]["high_fidelity_pct"]
    out["C8"] = {"claim": "energy per mixing cycle -9.8 % vs baseline (prototype, 3.1.4)",
                 "ours": {k: {kk: vv for kk, vv in val.items() if kk.endswith("pct")} for k, val in e.items()},
                 "primary_cycle": primary,
                 "verdict": ("reproduced" if abs(v - PAPER_C8_PCT) <= C8_BAND_PCT else
                             "partly reproduced" if v < 0 else "not reproduced"),
                 "criterion": f"high-fidelity energy change on the {primary} cycle (the same stroke for both arms): "
                              f"reproduced within {C8_BAND_PCT:g} points of -9.8 %, partly if it is any reduction",
                 "note": SIMULATION_NOTE}
    tc = doc["timestep_convergence"]
    cc = doc.get("cycle_convergence") or {}
    ok_sim = tc["key_state_converged_timestep_s"] is not None
    ok_cyc = cc.get("smallest_converged_samples") is not None if cc.get("available") else None
    out["C17"] = {"claim": "time-step convergence: relative change < 0.5 % between successive step sizes (2.2.4)",
                  "ours": {"simulation_key_states_converged_at_s": tc["key_state_converged_timestep_s"],
                           "simulation_metrics_converged_at_s": tc["metrics_converged_timestep_s"],
                           "simulation_timestep_used_s": tc["chosen_timestep_s"],
                           "cycle_samples_converged": cc.get("smallest_converged_samples"),
                           "cycle_samples_used": cc.get("model_samples")},
                  "verdict": _verdict([ok_sim] + ([ok_cyc] if ok_cyc is not None else [])),
                  "criterion": "the paper's key states (tool trajectory, joint torques) change < 0.5 % when the MuJoCo "
                               "step is halved, and the evaluation's metrics change < 0.5 % when its samples per cycle "
                               "are doubled (if that study is available)"}
    st = doc["stability"]
    ok = all(r["all_left_half_plane"] for r in st["default"])
    out["C18"] = {"claim": "linearised closed-loop poles in the left half plane around equilibria (2.2.4)",
                  "ours": {d["design"]: {"max_real_part": d["max_real_part"],
                                         "min_damping_ratio": d["min_damping_ratio"],
                                         "least_damped": d["least_damped"]} for d in st["default"]},
                  "verdict": "reproduced" if ok else "not reproduced",
                  "criterion": "every grid point, both designs, the documented PD + gravity-compensation controller",
                  "note": "the open-loop arm is not asymptotically stable (max real part "
                          + ", ".join(f"{o['max_real_part']:.3g}" for o in st["open_loop"])
                          + " 1/s): the claim holds for the closed loop"}
    return out


def _verdict(oks: list[bool]) -> str:
    if all(oks):
        return "reproduced"
    return "partly reproduced" if any(oks) else "not reproduced"


__all__ = ["CycleCase", "CycleCondition", "CycleTrajectory", "DEFAULT_CYCLES", "DesignCase", "ValidationSettings",
           "claims", "design_model_energy", "grid_samples", "internal_wrench_function", "internal_wrenches",
           "optimised_x", "reference_motion", "resolve_cycle", "root_von_mises", "run_validation", "sized_design",
           "tool_force", "tool_velocity", "tube_sections", "useful_work"]
