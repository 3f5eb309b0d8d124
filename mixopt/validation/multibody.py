"""Multibody cross-check in MuJoCo (C16, C8), time-step convergence (C17), closed-loop stability (C18).

Two kinds of MuJoCo run, both loaded from our URDF export (:func:`mixopt.interop.mujoco_engine.mujoco_model`):

* **ideal** - the same rigid model. ``mj_inverse`` along the cycle, with the tool load entered
  as MuJoCo's own ``J^T f`` at the massless tool body (``mj_applyFT``), must give our
  torques to :data:`IDEAL_RTOL`; any drift of our dynamics (a 1 % link mass) fails it.
* **high fidelity** - :class:`HighFidelityModel` adds what the design model leaves out: joint
  viscous damping and Coulomb friction (MuJoCo's ``frictionloss``, a dry-friction constraint,
  so constraints are enabled and joint limits switched off), rotor inertia reflected through
  the gear (``armature`` = ratio^2 x rotor inertia) and a drive-loss model unlike ours. A joint
  PD controller (:class:`JointPD`) tracks the cycle with OUR model's torques as feedforward,
  so the extra torque it needs and the tracking error measure the model mismatch. The tool
  load acts on the *simulated* tool velocity, not the reference one.

The paper's reference was ADAMS and a physical prototype; this is neither: it is an independent
simulation with more effects, and the report says so wherever its rows appear.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..interop.mujoco_engine import mujoco_model
from ..model.dynamics import symbolic_functions
from ..spec.arm import n_params
from .cases import (
    DEFAULT_CYCLES,
    CycleCase,
    CycleTrajectory,
    DesignCase,
    cycle_constants,
    design_model_energy,
    grid_samples,
    nominal_pose,
    reference_motion,
    resolve_cycle,
    tool_force,
    tool_velocity,
    useful_work,
)

#: The ideal MuJoCo model and ours are the same rigid-body model in double precision; they
#: agree to ~1e-13. 1e-6 leaves room for round-off and fails on any modelling drift.
IDEAL_RTOL = 1e-6


# -- (a) the ideal model ---------------------------------------------------------------------
def mujoco_inverse_torques(arm, q, qd, qdd, f_tool) -> np.ndarray:
    """Actuator torques from MuJoCo's ``mj_inverse`` (``(n, N)``) with the tool force ``f_tool``
    (``(3, N)``, base frame, on the tool). ``mj_inverse`` returns the total generalised force
    ``qfrc_inverse``; the actuators supply it less the load's ``J^T f`` (``mj_applyFT``)."""
    import mujoco  # lazy: optional (test extra) and slow to import; only the simulations need it

    m, d = mujoco_model(arm)
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    out = np.empty_like(np.asarray(q, float))
    jtf = np.zeros(m.nv)
    for k in range(out.shape[1]):
        d.qpos[:], d.qvel[:], d.qacc[:] = q[:, k], qd[:, k], qdd[:, k]
        mujoco.mj_inverse(m, d)
        jtf[:] = 0.0
        mujoco.mj_applyFT(m, d, np.ascontiguousarray(f_tool[:, k]), np.zeros(3), d.xpos[tool].copy(), tool, jtf)
        out[:, k] = d.qfrc_inverse - jtf
    return out


def ideal_torque_check(problem, design: DesignCase, cycle: CycleCase, *, samples: int | None = None,
                       dynamics=None, mujoco_arm=None) -> dict:
    """Our torques against ``mj_inverse`` along a cycle (the evaluation's time grid).

    ``dynamics`` (default: the design's) is the model under test, ``mujoco_arm`` (default: the
    design's arm) the one exported to MuJoCo: pass a perturbed one of either to see the check fail.
    """
    dyn = dynamics or design.dynamics
    cond = resolve_cycle(problem, design, cycle)
    q, qd, qdd, shape = grid_samples(problem, cond, samples or problem.evaluator.config.samples)
    f = tool_force(cond, tool_velocity(dyn, q, qd), shape)
    ours = dyn.inverse_dynamics(q, qd, qdd, f)
    theirs = mujoco_inverse_torques(mujoco_arm or design.arm, q, qd, qdd, f)
    err = float(np.linalg.norm(ours - theirs) / np.linalg.norm(theirs))
    return {"design": design.name, "cycle": cycle.name, "samples": int(q.shape[1]), "relative_error": err,
            "max_abs_error_nm": float(np.abs(ours - theirs).max()), "tolerance": IDEAL_RTOL,
            "passed": bool(err <= IDEAL_RTOL)}


def ideal_checks(problem, designs, cycles) -> dict:
    rows = [ideal_torque_check(problem, d, c) for d in designs for c in cycles]
    return {"runs": rows, "all_passed": all(r["passed"] for r in rows),
            "max_relative_error": max(r["relative_error"] for r in rows), "tolerance": IDEAL_RTOL}


# -- (b) the higher-fidelity model -------------------------------------------------------------
@dataclass(frozen=True)
class HighFidelityModel:
    """Effects the design model leaves out, scaled by each joint's rated torque ``tau_r`` (N m).

    Values are plausible order-of-magnitude figures, fixed before any run (never tuned):

    * gear ratio ``N = 150`` (heavy planetary / cycloidal reducers: 100-200);
    * rotor inertia ``J_r = tau_m / alpha`` with the motor's rated torque ``tau_m = tau_r / N``
      and a torque-to-inertia ratio ``alpha = 3000 rad/s^2`` (mid-size servo motors: about
      1000-10000 rad/s^2); MuJoCo ``armature = N^2 J_r = N tau_r / alpha``;
    * Coulomb friction ``0.02 tau_r`` (no-load running torque of large reducers and slewing
      bearings, 1-3 % of rating) as MuJoCo ``frictionloss`` (a dry-friction constraint), or,
      with ``friction="tanh"``, as the smooth torque ``-F_c tanh(qd / 0.01 rad/s)``;
    * viscous damping ``0.02 tau_r`` per rad/s (gear churning and seal drag) as MuJoCo
      ``damping`` (integrated implicitly by MuJoCo's Euler integrator);
    * drive losses, *unlike ours* (gear efficiency 90 % each way plus copper loss
      ``0.05 W/(N m) tau^2 / tau_r``): motors rated at ``P_r = tau_r x 1.5 rad/s`` with 92 %
      rated efficiency, the rated loss split 75 % copper (``~ tau^2``) and 25 % iron and
      friction (``~ |qd|``); gear friction is already in the joint friction above; the axes
      share a DC bus (one joint's braking power feeds another's motoring), whose net braking
      power is burnt in a resistor (no return to the grid); inverter efficiency 97 %.
    """

    gear_ratio: float = 150.0
    rotor_torque_to_inertia_rad_per_s2: float = 3000.0
    coulomb_fraction: float = 0.02
    viscous_fraction_s_per_rad: float = 0.02
    friction: str = "mujoco"
    tanh_velocity_rad_per_s: float = 0.01
    motor_rated_efficiency: float = 0.92
    copper_share: float = 0.75
    rated_speed_rad_per_s: float = 1.5
    inverter_efficiency: float = 0.97

    def __post_init__(self):
        if self.friction not in ("mujoco", "tanh"):
            raise ValueError(f"friction must be 'mujoco' or 'tanh', got {self.friction!r}")

    def armature(self, rated) -> np.ndarray:
        return self.gear_ratio * np.asarray(rated, float) / self.rotor_torque_to_inertia_rad_per_s2

    def damping(self, rated) -> np.ndarray:
        return self.viscous_fraction_s_per_rad * np.asarray(rated, float)

    def coulomb(self, rated) -> np.ndarray:
        return self.coulomb_fraction * np.asarray(rated, float)

    def with_friction_scaled(self, factor: float) -> HighFidelityModel:
        return replace(self, coulomb_fraction=self.coulomb_fraction * factor,
                       viscous_fraction_s_per_rad=self.viscous_fraction_s_per_rad * factor)

    def electrical_power(self, tau, qd, rated) -> np.ndarray:
        """Grid power (W) per sample from joint torques and speeds ``(n, N)``."""
        rated = np.asarray(rated, float)[:, None]
        p_loss_rated = rated * self.rated_speed_rad_per_s * (1 / self.motor_rated_efficiency - 1)
        p_cu = self.copper_share * p_loss_rated * (tau / rated) ** 2
        p_fe = (1 - self.copper_share) * p_loss_rated * np.abs(qd) / self.rated_speed_rad_per_s
        bus = (tau * qd + p_cu + p_fe).sum(0)
        return np.maximum(bus, 0) / self.inverter_efficiency

    def electrical_energy(self, tau, qd, dt, rated) -> float:
        return float(self.electrical_power(tau, qd, rated).sum() * dt)

    def as_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class JointPD:
    """Independent joint PD with feedforward: ``tau = tau_ff + Kp (q_ref - q) + Kd (qd_ref - qd)``.

    Gains place each joint, as a unit inertia ``M_jj`` of the design model at the cycle's mean
    pose, at a critically damped pair of bandwidth ``bandwidth_hz``: ``Kp = M_jj w^2``,
    ``Kd = 2 zeta M_jj w``. 2 Hz sits below the arm's first natural frequency (about 6 Hz for
    the baseline, >= 2.5 Hz required by the design rule), as a position loop of a flexible
    machine must; it is chosen, not tuned to any result.
    """

    bandwidth_hz: float = 2.0
    damping_ratio: float = 1.0

    def gains(self, inertia_diag) -> tuple[np.ndarray, np.ndarray]:
        w = 2 * math.pi * self.bandwidth_hz
        I = np.asarray(inertia_diag, float)
        return I * w**2, 2 * self.damping_ratio * I * w


def controller_gains(problem, design: DesignCase, controller: JointPD, cycle: CycleCase | None = None):
    """Gains of ``controller`` from the design model's mass matrix at the mean pose of the design cycle."""
    cond = resolve_cycle(problem, design, cycle or DEFAULT_CYCLES[0])
    q_mean = CycleTrajectory.from_cycle(problem, cond).q_hat[:, 0].real
    return controller.gains(np.diag(design.dynamics.M(q_mean)))


@dataclass
class SimResult:
    """One closed-loop MuJoCo run; arrays are ``(n, K)`` over the last simulated cycle."""

    design: str
    cycle: str
    effects: str
    timestep_s: float
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray  # applied actuator torque
    tau_model: np.ndarray  # our model's torque along the reference (the feedforward)
    p_tool: np.ndarray
    p_ref: np.ndarray
    q_ref: np.ndarray
    summary: dict


def simulate(problem, design: DesignCase, cycle: CycleCase, *, effects: HighFidelityModel | None = None,
             controller: JointPD = JointPD(), timestep: float = 0.001, sim_cycles: int = 2,
             effects_label: str | None = None) -> SimResult:
    """Track ``cycle`` in MuJoCo under ``controller`` (``effects=None``: the ideal model).

    The run starts on the reference state and lasts ``sim_cycles`` periods; everything is
    measured over the last one, after the start transient. Integrator: MuJoCo's semi-implicit
    Euler (joint damping implicit), the controller sampled once per step (zero-order hold).
    """
    import mujoco  # lazy: optional (test extra) and slow to import; only the simulations need it

    cond = resolve_cycle(problem, design, cycle)
    steps = int(round(cond.period_s / timestep))
    dt = cond.period_s / steps
    K = sim_cycles * steps
    t = np.arange(K) * dt
    ref = reference_motion(problem, design, cond, t)
    rated = design.rated_torque_nm
    kp, kd = controller_gains(problem, design, controller)
    if effects is None:
        m, d = mujoco_model(design.arm)
        coulomb_tanh = None
    else:
        use_constraint = effects.friction == "mujoco"
        m, d = mujoco_model(design.arm, armature=effects.armature(rated), damping=effects.damping(rated),
                            frictionloss=effects.coulomb(rated) if use_constraint else None)
        coulomb_tanh = None if use_constraint else effects.coulomb(rated)
    m.opt.timestep = dt
    m.opt.integrator = int(mujoco.mjtIntegrator.mjINT_EULER)
    tool = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tool")
    n = m.nv
    d.qpos[:], d.qvel[:] = ref["q"][:, 0], ref["qd"][:, 0]
    mujoco.mj_forward(m, d)
    Q, QD, TAU, P = np.empty((n, K)), np.empty((n, K)), np.empty((n, K)), np.empty((3, K))
    jacp = np.zeros((3, n))
    qr, qdr, ff, shape = ref["q"], ref["qd"], ref["tau"], ref["shape"]
    for k in range(K):
        mujoco.mj_step1(m, d)
        p = d.xpos[tool].copy()
        mujoco.mj_jac(m, d, jacp, None, p, tool)
        qpos, qvel = d.qpos.copy(), d.qvel.copy()
        f = tool_force(cond, jacp @ qvel, shape[k:k + 1])[:, 0]
        tau = ff[:, k] + kp * (qr[:, k] - qpos) + kd * (qdr[:, k] - qvel)
        gen = tau + jacp.T @ f
        if coulomb_tanh is not None and effects is not None:
            gen = gen - coulomb_tanh * np.tanh(qvel / effects.tanh_velocity_rad_per_s)
        d.qfrc_applied[:] = gen
        Q[:, k], QD[:, k], TAU[:, k], P[:, k] = qpos, qvel, tau, p
        mujoco.mj_step2(m, d)
    last = slice(K - steps, K)
    p_ref = design.dynamics.forward_kinematics(qr[:, last])[:, :3, 3].T
    res = SimResult(design.name, cycle.name, effects_label or ("ideal" if effects is None else "high_fidelity"), dt,
                    t[last], Q[:, last], QD[:, last], TAU[:, last], ff[:, last], P[:, last], p_ref, qr[:, last], {})
    res.summary = _summary(problem, design, cond, res, ref, last, effects, dt)
    return res


def _summary(problem, design, cond, res: SimResult, ref, last, effects, dt) -> dict:
    err = res.tau - res.tau_model
    rms_model = np.sqrt((res.tau_model**2).mean(1))
    per_joint = 100 * np.sqrt((err**2).mean(1)) / rms_model
    overall = 100 * np.sqrt((err**2).sum() / (res.tau_model**2).sum())
    pos_err = np.linalg.norm(res.p_tool - res.p_ref, axis=0) * 1e3
    constants = cycle_constants(problem)
    rated = design.rated_torque_nm
    e_model = design_model_energy(res.tau_model, ref["qd"][:, last], dt, rated, constants)
    w_model = useful_work(cond, ref["v_tool"][:, last], ref["shape"][last], dt)
    v_sim = tool_velocity(design.dynamics, res.q, res.qd)
    w_sim = useful_work(cond, v_sim, ref["shape"][last], dt)
    if effects is None:
        e_sim = design_model_energy(res.tau, res.qd, dt, rated, constants)
    else:
        e_sim = effects.electrical_energy(res.tau, res.qd, dt, rated)
    return {"design": design.name, "cycle": res.cycle, "effects": res.effects, "timestep_s": dt,
            "condition": cond.as_dict(),
            "torque_rmse_pct": {"per_joint": per_joint.tolist(), "overall": float(overall)},
            "torque_rms_model_nm": rms_model.tolist(),
            "peak_position_error_mm": float(pos_err.max()),
            "rms_position_error_mm": float(np.sqrt((pos_err**2).mean())),
            "peak_joint_error_deg": np.degrees(np.abs(res.q - res.q_ref).max(1)).tolist(),
            "energy_model_j": e_model, "energy_sim_j": e_sim, "energy_difference_pct": 100 * (e_sim / e_model - 1),
            "useful_work_model_j": w_model, "useful_work_sim_j": w_sim,
            "efficiency_model_pct": 100 * w_model / e_model, "efficiency_sim_pct": 100 * w_sim / e_sim}


def multibody_study(problem, designs, cycles, *, timestep: float, sim_cycles: int = 2,
                    effects: HighFidelityModel = HighFidelityModel(), controller: JointPD = JointPD(),
                    friction_sensitivity=(0.5, 2.0), tanh_check: bool = True, keep_series: bool = True) -> dict:
    """High-fidelity runs of every design on every cycle, an ideal run per design (integration
    error alone), a friction sensitivity on the baseline's design cycle, and the energy claim."""
    runs, series = [], {}
    for d in designs:
        r = simulate(problem, d, cycles[0], effects=None, controller=controller, timestep=timestep,
                     sim_cycles=sim_cycles)
        runs.append(r.summary)
        for c in cycles:
            r = simulate(problem, d, c, effects=effects, controller=controller, timestep=timestep,
                         sim_cycles=sim_cycles)
            runs.append(r.summary)
            if keep_series and c is cycles[0]:
                series[d.name] = r
    sens = []
    for factor in friction_sensitivity:
        r = simulate(problem, designs[0], cycles[0], effects=effects.with_friction_scaled(factor),
                     controller=controller, timestep=timestep, sim_cycles=sim_cycles,
                     effects_label=f"friction x{factor:g}")
        sens.append({"friction_factor": factor, **r.summary})
    tanh = None
    if tanh_check:  # the same Coulomb friction as a smooth torque instead of MuJoCo's constraint
        tanh = simulate(problem, designs[0], cycles[0], effects=replace(effects, friction="tanh"),
                        controller=controller, timestep=timestep, sim_cycles=sim_cycles,
                        effects_label="tanh friction").summary
    doc = {"effects": effects.as_dict(), "controller": asdict(controller), "timestep_s": timestep,
           "sim_cycles": sim_cycles, "runs": runs, "friction_sensitivity": sens, "tanh_friction": tanh,
           "energy_claim": energy_claim(designs, runs)}
    doc["_series"] = series
    return doc


def energy_claim(designs, runs) -> dict:
    """Optimised vs baseline energy per cycle, in our model and in the high-fidelity simulation."""
    by = {(r["design"], r["cycle"]): r for r in runs if r["effects"] == "high_fidelity"}
    out = {}
    base, opt = designs[0], designs[1]
    for cyc in ("design", "standard", "high_load", "wide_boom"):
        a, b = by.get((base.name, cyc)), by.get((opt.name, cyc))
        if a is None or b is None:
            continue
        out[cyc] = {"model_pct": 100 * (b["energy_model_j"] / a["energy_model_j"] - 1),
                    "high_fidelity_pct": 100 * (b["energy_sim_j"] / a["energy_sim_j"] - 1),
                    "baseline_j": {"model": a["energy_model_j"], "high_fidelity": a["energy_sim_j"]},
                    "optimised_j": {"model": b["energy_model_j"], "high_fidelity": b["energy_sim_j"]}}
    out["evaluation_metric"] = {"model_pct": 100 * (opt.condition_metrics["energy_j"]
                                                    / base.condition_metrics["energy_j"] - 1),
                                "efficiency_change_pct": 100 * (opt.condition_metrics["efficiency_pct"]
                                                                / base.condition_metrics["efficiency_pct"] - 1),
                                "note": "the evaluation's energy_j (64 samples, each design's own cycle)"}
    return out


# -- time-step convergence (C17) -------------------------------------------------------------------
def timestep_convergence(problem, design: DesignCase, cycle: CycleCase, timesteps, *, tol: float = 0.005,
                         sim_cycles: int = 2, effects: HighFidelityModel = HighFidelityModel()) -> dict:
    """Halve MuJoCo's time step until the tracked states change by less than ``tol``.

    Successive runs are compared on the coarser run's time grid (each step halves the last):
    tool trajectory ``max |p_a - p_b| / max |p_b - mean p_b|`` (relative to the stroke), joint
    torques ``max_j RMS(tau_a - tau_b) / RMS(tau_b)`` - the paper's "key states" - and, for the
    record, the validation metrics themselves (torque RMSE, peak position error, energy).
    The step used afterwards is the coarser of the first pair whose key states *and* metrics
    agree within ``tol`` (the metrics are differences of near-equal signals and converge later).
    """
    ts = sorted(timesteps, reverse=True)
    for a, b in zip(ts[:-1], ts[1:]):
        if abs(a / b - 2) > 1e-9:
            raise ValueError(f"time steps must halve successively, got {ts}")
    sims = [simulate(problem, design, cycle, effects=effects, timestep=dt, sim_cycles=sim_cycles) for dt in ts]
    steps: list[dict[str, Any]] = []
    for A, B in zip(sims[:-1], sims[1:]):
        pb, tb = B.p_tool[:, ::2], B.tau[:, ::2]
        traj = float(np.linalg.norm(A.p_tool - pb, axis=0).max()
                     / np.linalg.norm(pb - pb.mean(1, keepdims=True), axis=0).max())
        torque = float((np.sqrt(((A.tau - tb) ** 2).mean(1)) / np.sqrt((tb**2).mean(1))).max())
        sa, sb = A.summary, B.summary
        metrics = {k: abs(sa[k] - sb[k]) / abs(sb[k]) for k in ("peak_position_error_mm", "energy_sim_j")}
        metrics["torque_rmse_pct"] = abs(sa["torque_rmse_pct"]["overall"] - sb["torque_rmse_pct"]["overall"]) \
            / sb["torque_rmse_pct"]["overall"]
        steps.append({"from_s": A.timestep_s, "to_s": B.timestep_s, "trajectory_change": traj, "torque_change": torque,
                      "max_relative_change": max(traj, torque), "metric_changes": metrics})
    key = next((s["from_s"] for s in steps if s["max_relative_change"] < tol), None)
    strict = next((s["from_s"] for s in steps if max(s["max_relative_change"], *s["metric_changes"].values()) < tol),
                  None)
    return {"design": design.name, "cycle": cycle.name, "timesteps_s": ts, "tolerance": tol, "steps": steps,
            "key_state_converged_timestep_s": key, "metrics_converged_timestep_s": strict,
            "chosen_timestep_s": strict if strict is not None else ts[-1], "converged": strict is not None,
            "choice": "the coarsest step at which the key states and the validation metrics both change by less "
                      "than the tolerance when it is halved; the finest step tried if none does",
            "summaries": [s.summary for s in sims]}


def cycle_metric_convergence(doc: dict | None, source: str) -> dict:
    """The evaluation's time-sampling study (``benchmarks.sampling.convergence_study``), as passed in."""
    if not doc:
        return {"available": False, "source": source}
    return {"available": True, "source": source, **doc}


# -- closed-loop stability (C18) ---------------------------------------------------------------------
@cache
def closed_loop_jacobian_function(n: int) -> ca.Function:
    """``(x, p, kp, kd, q_set, armature, damping) -> A``: the state Jacobian of the arm under
    ``tau = G(q_set) + Kp (q_set - q) - Kd qd``.

    With zero armature and damping the closed loop is ``qdd = forward_dynamics(q, qd, tau, 0, p)``
    (our CasADi model); otherwise ``(M + diag(armature)) qdd = tau - damping qd - (C qd + G)``.
    """
    fns = symbolic_functions(n)
    x, p = ca.SX.sym("x", 2 * n), ca.SX.sym("p", n_params(n))
    kp, kd, qs, arm, damp = (ca.SX.sym(s, n) for s in ("kp", "kd", "q_set", "armature", "damping"))
    q, qd = x[:n], x[n:]
    tau = fns["gravity"](qs, p) + kp * (qs - q) - kd * qd
    rigid = fns["forward_dynamics"](q, qd, tau, ca.SX.zeros(6), p)
    M = fns["mass_matrix"](q, p) + ca.diag(arm)
    bias = fns["inverse_dynamics"](q, qd, ca.SX.zeros(n), ca.SX.zeros(6), p)
    rich = ca.solve(M, tau - damp * qd - bias)
    qdd = ca.if_else(ca.sumsqr(arm) + ca.sumsqr(damp) > 0, rich, rigid)
    A = ca.jacobian(ca.vertcat(qd, qdd), x)
    return ca.Function("closed_loop_A", [x, p, kp, kd, qs, arm, damp], [A],
                       ["x", "p", "kp", "kd", "q_set", "armature", "damping"], ["A"])


def closed_loop_eigenvalues(arm, q_set, kp, kd, armature=None, damping=None) -> np.ndarray:
    n = arm.n_joints
    z = np.zeros(n)
    A = np.array(closed_loop_jacobian_function(n)(np.concatenate([q_set, z]), arm.parameters(), kp, kd, q_set,
                                                   z if armature is None else armature,
                                                   z if damping is None else damping))
    return np.linalg.eigvals(A)


def stability_grid(problem, design: DesignCase, boom_deg, slew_deg, *, kp, kd, armature=None, damping=None) -> dict:
    """Eigenvalues of the linearised closed loop over a grid of boom and slew angles."""
    worst_re, worst_zeta, rows = -np.inf, np.inf, []
    least = None
    for b in boom_deg:
        for s in slew_deg:
            lam = closed_loop_eigenvalues(design.arm, nominal_pose(problem, math.radians(b), math.radians(s)), kp, kd,
                                          armature, damping)
            re = float(lam.real.max())
            zeta = -lam.real / np.maximum(np.abs(lam), 1e-300)
            i = int(np.argmin(zeta))
            rows.append({"boom_deg": float(b), "slew_deg": float(s), "max_real_part": re,
                         "min_damping_ratio": float(zeta[i]),
                         "eigenvalues": [[float(v.real), float(v.imag)] for v in lam]})
            worst_re = max(worst_re, re)
            if zeta[i] < worst_zeta:
                worst_zeta, least = float(zeta[i]), {"boom_deg": float(b), "slew_deg": float(s),
                                                      "eigenvalue": [float(lam[i].real), float(lam[i].imag)]}
    return {"design": design.name, "points": rows, "max_real_part": float(worst_re), "min_damping_ratio": worst_zeta,
            "least_damped": least, "all_left_half_plane": bool(worst_re < 0)}


def stability_study(problem, designs, boom_deg, slew_deg, *, controller: JointPD = JointPD(),
                    effects: HighFidelityModel = HighFidelityModel()) -> dict:
    """C18 for every design: the rigid model under the PD + gravity-compensation controller
    (default), the same with the high-fidelity armature and damping, and the open loop."""
    out: dict[str, Any] = {"controller": asdict(controller),
                           "law": "tau = G(q_set) + Kp (q_set - q) - Kd qd, gains of JointPD at "
                                  "the design cycle's mean pose, held constant over the grid",
                           "default": [], "with_armature_and_damping": [], "open_loop": []}
    for d in designs:
        kp, kd = controller_gains(problem, d, controller)
        out["default"].append(stability_grid(problem, d, boom_deg, slew_deg, kp=kp, kd=kd))
        rated = d.rated_torque_nm
        out["with_armature_and_damping"].append(stability_grid(problem, d, boom_deg, slew_deg, kp=kp, kd=kd,
                                                               armature=effects.armature(rated),
                                                               damping=effects.damping(rated)))
        z = np.zeros(d.n)
        ol = stability_grid(problem, d, boom_deg, slew_deg, kp=z, kd=z)
        out["open_loop"].append({k: ol[k] for k in ("design", "max_real_part", "all_left_half_plane")})
        out["default"][-1]["gains"] = {"kp": kp.tolist(), "kd": kd.tolist()}
    return out


__all__ = ["HighFidelityModel", "IDEAL_RTOL", "JointPD", "SimResult", "closed_loop_eigenvalues",
           "closed_loop_jacobian_function", "controller_gains", "energy_claim", "ideal_checks", "ideal_torque_check",
           "multibody_study", "mujoco_inverse_torques", "nominal_pose", "simulate", "stability_grid", "stability_study",
           "timestep_convergence"]
