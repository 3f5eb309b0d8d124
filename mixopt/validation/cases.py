"""What the validation parts share: the sized arm of a design, the mixing cycles as
continuous-time trajectories, the tool load and our drive-energy model in numpy.

The paper (section 2.2.4, 3.1.4) validates its dynamic model against ADAMS and a physical
prototype. Neither exists here. The stand-ins are independent, higher-fidelity simulations:

* **multibody** (:mod:`.multibody`): MuJoCo, loaded from our URDF export, first as the same
  ideal rigid model (torques must agree to 1e-6), then with the effects the design model
  leaves out (joint friction, rotor inertia, a different drive-loss model) under a tracking
  controller whose feedforward is our model's torques: claims C8 and C16. The same module
  holds the time-step convergence study (C17) and the closed-loop linearisation (C18);
* **structure** (:mod:`.structure`): a 3-D frame finite-element model (PyNiteFEA) of the arm
  in its worst pose against our unit-load stiffness and root stresses; **fatigue**
  (:mod:`.fatigue`): the tube roots' rainflow counts, S-N curves and Miner's rule;
* **calibration** (:mod:`.calibration`): D-H parameter identification from synthetic pose
  measurements.

:mod:`.loads` holds the internal (root) wrenches of the rigid arm; :mod:`.suite` runs it all
(:func:`~mixopt.validation.suite.run_validation`) and judges the claims; :mod:`.report`
writes the report.

"Prototype" rows are an independent simulation, never a physical test.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path

import casadi as ca
import numpy as np

from ..evaluation import mechanics as mech
from ..evaluation import model as evmodel
from ..evaluation.cycle import cycle_samples
from ..spec.arm import ArmSpec
from ..spec.constants import STANDARD_GRAVITY_M_PER_S2
from ..spec.mixing_arm import MixingArmSpec

SIMULATION_NOTE = ("the paper's reference (ADAMS) and prototype are replaced by an independent, higher-fidelity "
                   "simulation: MuJoCo with joint friction, rotor inertia and a different drive-loss model. It is not "
                   "a physical test.")

#: Samples per period at which the cycle's finite Fourier series is read (it holds harmonics
#: up to 3, so 16 samples determine it exactly; see :class:`CycleTrajectory`).
_FOURIER_SAMPLES = 16


# -- designs ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class DesignCase:
    """One design as hardware: genes, the tube-level arm with the actuators the evaluation sized
    for it over the working envelope, its evaluation metrics (by name: the envelope's) and its
    metrics as built at the paper's design condition (the cycle the validation simulates)."""

    name: str
    x: np.ndarray
    mixing_arm: MixingArmSpec
    metrics: dict
    source: str = ""
    condition_metrics: dict = field(default_factory=dict)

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
    """The design ``x`` with the actuator masses its evaluation sized over the envelope (exact:
    the inward Newton-Euler places each sized actuator before moving in, see
    :mod:`mixopt.evaluation.mechanics`)."""
    x = np.asarray(x, dtype=float)
    e = problem.evaluate(x[None])
    at = problem.evaluate(x[None], condition=problem.evaluator.default_condition())
    arm = problem.decode(x)
    joints = tuple(replace(j, actuator_mass_kg=float(e.metric(f"actuator_mass_kg_{i}")[0]))
                   for i, j in enumerate(arm.joints))
    return DesignCase(name, x, replace(arm, joints=joints), e.row(0), source, at.row(0))


def optimised_x(problem, source: object = "auto", *, compare_path: str | Path | None = None,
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
        raise FileNotFoundError(f"no compare results at {path} (run python3 tasks.py run compare first)")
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
    weight = base[1] if cycle.concrete_mass_kg is None else cycle.concrete_mass_kg * STANDARD_GRAVITY_M_PER_S2
    return CycleCondition(cycle.name, float(rng), float(boom), float(drag), float(weight), cfg.period_s,
                          cfg.mixing_resistance_variation, cfg.drag_regularisation_m_per_s)


def cycle_constants(problem) -> dict:
    ev = problem.evaluator
    return dict(zip(evmodel.constant_names(ev.n_seg), ev.constants))


def nominal_pose(problem, boom_rad: float, slew_rad: float = 0.0) -> np.ndarray:
    """The cycle's nominal pose at a boom angle: middle pitch joints at their nominal angles,
    the tool arm hanging vertical (as :mod:`mixopt.evaluation.cycle`)."""
    K = cycle_constants(problem)
    n = problem.evaluator.n_seg + 1
    q = [slew_rad, boom_rad] + [K[f"nominal_rad_{j}"] for j in range(2, n - 1)]
    q.append(-math.pi / 2 - sum(q[1:]))
    return np.array(q)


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
    def from_cycle(cls, problem, cond: CycleCondition) -> CycleTrajectory:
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


# -- our drive-energy model, on numpy arrays ---------------------------------------------------------
def design_model_energy(tau: np.ndarray, qd: np.ndarray, dt: float, rated: np.ndarray, constants: dict) -> float:
    """Electrical energy (J) by the evaluation's own drive model,
    :func:`mixopt.evaluation.mechanics.drive_energy` (joint friction, gear efficiency both
    ways, copper loss ``c tau^2 / rated``, no regeneration, per joint), run on numpy:
    ``tau`` and ``qd`` are ``(n_joint, n_t)`` histories at step ``dt`` (rectangle rule), and
    ``constants`` the evaluation's named constants (:func:`cycle_constants`)."""
    tau, qd = np.asarray(tau, float), np.asarray(qd, float)
    # one "sample" whose entries are whole histories: the formula runs elementwise over time
    per_step = mech.drive_energy([[t] for t in tau], [list(qd)], list(np.asarray(rated, float)), constants, dt,
                                 mech.Ops(lib=np))
    return float(np.sum(per_step))


def useful_work(cond: CycleCondition, v_tool: np.ndarray, load_shape: np.ndarray, dt: float) -> float:
    """Work done on the concrete (J): drag x distance."""
    speed2 = (v_tool**2).sum(0)
    drag = cond.mixing_resistance_mean_n * (1 + cond.variation * load_shape)
    return float((drag * speed2 / np.sqrt(speed2 + cond.drag_regularisation_m_per_s**2)).sum() * dt)


__all__ = ["CycleCase", "CycleCondition", "CycleTrajectory", "DEFAULT_CYCLES", "DesignCase", "SIMULATION_NOTE",
           "cycle_constants", "design_model_energy", "grid_samples", "nominal_pose", "optimised_x", "reference_motion",
           "resolve_cycle", "sized_design", "tool_force", "tool_velocity", "useful_work"]
