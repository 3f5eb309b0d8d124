"""Numeric front end of the evaluation graphs: many designs, many conditions, one compiled call each.

Designs are rows, ``(n_pop, n_design)`` in the layout of
:func:`mixopt.evaluation.model.design_names`; the batched C calls see them as columns. A
design is evaluated over the working envelope (:mod:`mixopt.evaluation.envelope`) in two
calls: the drives are sized over the whole envelope, then every ``(design, boom angle)``
pair is a column of the per-condition graph, which returns every metric and constraint at
each of its loads. The envelope's metrics aggregate over the grid; its constraints are the
worst case over the grid.

The same per-condition graph evaluates a design *as built* at any other condition
(:meth:`Evaluator.evaluate_conditions`, :meth:`Evaluator.evaluate_grid`): its drives are the
ones sized over the envelope (or given), so a lighter load does not make the same machine
lighter.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

from ..model import compiled as _compiled
from ..spec.config import reference_mixing_arm
from ..spec.mixing_arm import MixingArmSpec
from ..spec.provenance import source_files
from . import model
from .config import EvaluationConfig, default_config
from .envelope import Envelope, condition_columns, grid_columns, worst
from .mechanics import DEFAULT_LAYOUT, Layout

#: the graphs' sources, found by following the imports of the graph module and the compiler
#: the files the compiled library's code comes from: the graph builders and the batch loop, with
#: what they import (not the packages' __init__, through which everything else would come in:
#: editing the problem or the fitness, which run on the library's outputs, rebuilds nothing)
GRAPH_SOURCES = source_files(["mixopt.evaluation.model", "mixopt.model.compiled"], with_inits=False)


def _topology(shape: tuple, layout: Layout) -> tuple:
    # the default layout keeps the key it always had: its graph is the same
    return shape if layout == DEFAULT_LAYOUT else (*shape, layout.key())


def layout_of(base: MixingArmSpec) -> Layout:
    """The structure the evaluation graph takes from ``base``: gravity's unit direction (its
    magnitude is a numeric input) and the turret joint's D-H row but its height.

    Raises
    ------
    ValueError
        if ``base.gravity_m_per_s2`` is not a finite, non-zero vector (the evaluation measures
        stiffness, weight and tip height along it).
    """
    g = tuple(float(v) for v in base.gravity_m_per_s2)
    norm = math.hypot(*g) if len(g) == 3 and all(map(math.isfinite, g)) else 0.0
    if not norm > 0:
        raise ValueError(f"{base.name}: gravity_m_per_s2 must be a finite, non-zero 3-vector (the evaluation "
                         f"measures stiffness, weight and tip height along it), got {base.gravity_m_per_s2!r}")
    # + 0.0: a signed zero would key another library for the same graph
    direction = (g[0] / norm + 0.0, g[1] / norm + 0.0, g[2] / norm + 0.0)
    return Layout(direction, base.turret_a_m, base.turret_alpha_rad, base.joints[0].theta_offset_rad)


def _load(name: str, topology: tuple, build, compiled: bool, portable: bool | None, what: str,
          flags: tuple[str, ...] | None = None, lanes: bool = True):
    if compiled:
        flags = _compiled.compiler_flags(portable=portable) if flags is None else flags
        return _compiled.load_or_build("mixopt_eval", topology, GRAPH_SOURCES, lambda: {name: build()},
                                       flags=flags, what=what, lanes=lanes)[name]
    return _compiled.InterpretedFunction(build())


@cache
def sizing_function(n_seg: int, samples: int, n_angles: int, smooth: float | None, compiled: bool,
                    portable: bool | None = None, layout: Layout = DEFAULT_LAYOUT):
    """The compiled drive-sizing graph (``portable``: the portable build; default: the
    environment's; ``layout``: the base arm's structure, part of the library's key)."""
    name = model.sizing_function_name(n_seg, samples, n_angles, smooth)
    return _load(name, _topology(("size", n_seg, samples, n_angles, smooth), layout),
                 lambda: model.build_sizing(n_seg, samples, n_angles, smooth=smooth, layout=layout), compiled, portable,
                 f"the drive-sizing graph over {n_angles} boom angles, a minute or two")


@cache
def condition_function(n_seg: int, samples: int, n_loads: int, smooth: float | None, compiled: bool,
                       portable: bool | None = None, layout: Layout = DEFAULT_LAYOUT,
                       flags: tuple[str, ...] | None = None, lanes: bool = True):
    """The compiled per-condition graph (``portable``: the portable build; default: the
    environment's; ``layout``: the base arm's structure, part of the library's key; ``flags``:
    other compiler flags than either build's, and ``lanes=False``: the scalar batch loop, for a
    benchmark)."""
    name = model.condition_function_name(n_seg, samples, n_loads, smooth)
    return _load(name, _topology(("condition", n_seg, samples, n_loads, smooth), layout),
                 lambda: model.build_condition(n_seg, samples, n_loads, smooth=smooth, layout=layout), compiled,
                 portable, f"the per-condition evaluation graph ({n_loads} loads), a minute or two", flags, lanes)


def material_row(material) -> list[float]:
    return [material.density_kg_per_m3, material.youngs_modulus_pa, material.shear_modulus_pa,
            material.yield_strength_pa, material.relative_cost_per_kg]


class Evaluator:
    """Evaluate designs of a mixing arm whose turret and head are those of ``base``.

    Parameters
    ----------
    config : EvaluationConfig, optional (default: the shipped ``model.toml``)
    base : MixingArmSpec, optional (default: the reference arm) - fixed parts and baseline
    compiled : bool, optional - compile to C (default: if a C compiler is present)
    smooth : float, optional - KS aggregation parameter for a C^1 model (gradient solvers)
    """

    def __init__(self, config: EvaluationConfig | None = None, base: MixingArmSpec | None = None, *,
                 compiled: bool | None = None, smooth: float | None = None):
        self.config = config or default_config()
        self.base = base or reference_mixing_arm()
        self.n_seg = len(self.base.segments)
        #: the base arm's structure the graphs bake in (gravity's direction, the turret's row)
        self.layout = layout_of(self.base)
        if len(self.config.nominal_pose_deg) != self.n_seg + 1:
            raise ValueError(f"model.nominal_pose_deg has {len(self.config.nominal_pose_deg)} entries, the arm has "
                             f"{self.n_seg + 1} joints")
        if compiled is None:
            compiled = _compiled.c_compiler() is not None
        self.compiled, self.smooth = bool(compiled), smooth
        self.design_names = model.design_names(self.n_seg)
        self.metric_names = model.metric_names(self.n_seg)
        self.constraint_names = model.constraint_names(self.n_seg)
        self.constants = self.constant_vector()
        self.envelope = self.config.envelope()
        #: resistances per column of the per-condition graph (the envelope's load count)
        self.n_loads = len(self.envelope.loads_n)

    # -- vectors ------------------------------------------------------------------------
    def baseline_cost(self) -> float:
        return sum(t.mass_kg * t.material.relative_cost_per_kg for t in self.base.tubes)

    def constant_vector(self) -> np.ndarray:
        cfg, base, tur = self.config, self.base, self.base.turret
        vals = {
            "turret_height_m": tur.length_m, "turret_outer_diameter_m": tur.section.outer_diameter_m,
            "turret_wall_thickness_m": tur.section.wall_thickness_m,
            **{f"turret_{k}": v for k, v in zip(model.SEGMENT_MATERIAL, material_row(tur.material))},
            "head_mass_kg": base.head_mass_kg, "head_radius_m": base.head_radius_m,
            "gravity_m_per_s2": math.hypot(*base.gravity_m_per_s2),
            "period_s": cfg.period_s, "mixing_resistance_variation": cfg.mixing_resistance_variation,
            "drag_regularisation_m_per_s": cfg.drag_regularisation_m_per_s, "max_tool_load_n": cfg.max_tool_load_n,
            "gear_efficiency": cfg.gear_efficiency, "copper_loss_w_per_nm": cfg.copper_loss_w_per_nm,
            "sizing_margin": cfg.sizing_margin, "max_rated_torque_nm": cfg.max_rated_torque_nm,
            "actuator_mass_base_kg": cfg.actuator_mass_base_kg,
            "actuator_mass_coefficient": cfg.actuator_mass_coefficient,
            "actuator_mass_exponent": cfg.actuator_mass_exponent,
            "joint_stiffness_per_rated_torque": cfg.joint_stiffness_per_rated_torque,
            "shear_coefficient": cfg.shear_coefficient, "actuator_density_kg_per_m3": base.actuator_density_kg_per_m3,
            "min_safety_factor": cfg.min_safety_factor, "max_joint_speed_rad_per_s": cfg.max_joint_speed_rad_per_s,
            "max_deflection_mm": cfg.max_deflection_mm, "frequency_ratio": cfg.frequency_ratio,
            "material_cost_budget_abs": cfg.material_cost_budget * self.baseline_cost(),
            "required_reach_m": cfg.required_reach_m, "max_tip_height_m": cfg.max_tip_height_m,
        }
        vals["tool_pitch_rad"] = math.radians(cfg.tool_pitch_deg)
        for s, seg in enumerate(base.segments):
            vals[f"line_mass_kg_per_m_{s}"] = seg.line_mass_kg_per_m
        for j, joint in enumerate(base.joints):
            for k in model.FRICTION_NAMES:
                vals[f"{k}_{j}"] = getattr(joint, k)
        n = self.n_seg + 1
        for j in range(2, n - 1):
            vals[f"nominal_rad_{j}"] = math.radians(cfg.nominal_pose_deg[j])
        for j in range(n):
            vals[f"knead_amplitude_rad_{j}"] = math.radians(cfg.knead_amplitude_deg[j])
            vals[f"knead_phase_rad_{j}"] = math.radians(cfg.knead_phase_deg[j])
        names = model.constant_names(self.n_seg)
        if set(vals) != set(names):
            raise AssertionError(f"constant vector mismatch: {sorted(set(vals) ^ set(names))}")
        return np.array([vals[k] for k in names], dtype=float)

    def default_condition(self) -> np.ndarray:
        """Design working condition of the paper: mean mixing resistance, concrete weight, nominal boom angle."""
        cfg = self.config
        return np.array([cfg.mixing_resistance_mean_n, cfg.concrete_weight_n, math.radians(cfg.nominal_pose_deg[1])])

    def design_vector(self, arm: MixingArmSpec) -> np.ndarray:
        """The evaluation-layer design vector of a tube-level arm description."""
        geo = [v for t in arm.segments for v in (t.length_m, t.section.outer_diameter_m, t.section.wall_thickness_m)]
        mats = [v for t in arm.segments for v in material_row(t.material)]
        return np.array(geo + [arm.working_range_rad] + mats, dtype=float)

    # -- checks ---------------------------------------------------------------------------
    def _designs(self, designs) -> np.ndarray:
        D = np.asarray(designs, dtype=float)
        if D.ndim == 1:
            D = D[None, :]
        if D.ndim != 2 or D.shape[1] != len(self.design_names):
            raise ValueError(f"designs must have shape (n_pop, {len(self.design_names)}), got {np.shape(designs)}")
        return D

    def _rated(self, D: np.ndarray, rated, envelope: Envelope | None) -> np.ndarray:
        if rated is None:
            return self.size_drives(D, envelope)
        R = np.asarray(rated, float)
        R = np.broadcast_to(R, (len(D), self.n_seg + 1)) if R.ndim == 1 else R
        if R.shape != (len(D), self.n_seg + 1) or not np.all(np.isfinite(R)) or np.any(R <= 0):
            raise ValueError(f"rated torques must be positive and finite, shape ({len(D)}, {self.n_seg + 1}), "
                             f"got {np.shape(rated)}")
        return R

    # -- evaluation -----------------------------------------------------------------------
    def size_drives(self, designs, envelope: Envelope | None = None) -> np.ndarray:
        """Rated torque per joint ``(n_pop, n_joints)``, sized over every condition of ``envelope``."""
        D = self._designs(designs)
        env = envelope or self.envelope
        fn = sizing_function(self.n_seg, self.config.samples, len(env.angles_rad), self.smooth, self.compiled,
                             layout=self.layout)
        lo, hi = env.load_range_n
        sizing = np.array([*env.angles_rad, env.concrete_weight_n, lo, hi])
        if len(D) == 0:
            return np.empty((0, self.n_seg + 1))
        (rated,) = fn(D.T, sizing, self.constants, N=len(D))
        return rated.T

    def evaluate_grid(self, designs, loads_n, angles_rad, *, rated=None, concrete_weight_n: float | None = None,
                      envelope: Envelope | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Every design as built at every condition of the grid ``angles_rad x loads_n``.

        Returns ``metrics (n_pop, n_angles, n_loads, n_metrics)`` and ``constraints (n_pop,
        n_angles, n_loads, n_constr)``. ``rated``: the drives (``(n_joints,)`` or ``(n_pop,
        n_joints)``); default: sized over ``envelope`` (default: the problem's).
        """
        D = self._designs(designs)
        R = self._rated(D, rated, envelope)
        loads = np.asarray(loads_n, float).ravel()
        angles = np.asarray(angles_rad, float).ravel()
        for name, v in (("loads_n", loads), ("angles_rad", angles)):
            if v.size == 0 or not np.all(np.isfinite(v)):
                raise ValueError(f"{name} must be a non-empty array of finite numbers, got {v!r}")
        weight = self.config.concrete_weight_n if concrete_weight_n is None else float(concrete_weight_n)
        n_m, n_c, L = len(self.metric_names), len(self.constraint_names), self.n_loads
        if len(D) == 0:
            return np.empty((0, len(angles), len(loads), n_m)), np.empty((0, len(angles), len(loads), n_c))
        n_groups = -(-len(loads) // L)
        P, A = len(D), len(angles)
        # columns: design-major, then angle, then load group (one design's block, repeated)
        idx_d = np.repeat(np.arange(P), A * n_groups)
        cond = np.tile(grid_columns(tuple(loads), tuple(angles), weight, L), (P, 1))
        fn = condition_function(self.n_seg, self.config.samples, L, self.smooth, self.compiled, layout=self.layout)
        metrics, constraints = fn(np.ascontiguousarray(D[idx_d].T), np.ascontiguousarray(R[idx_d].T),
                                  np.ascontiguousarray(cond.T), self.constants, N=len(idx_d))
        m = metrics.T.reshape(P, A, n_groups * L, n_m)[:, :, :len(loads)]
        g = constraints.T.reshape(P, A, n_groups * L, n_c)[:, :, :len(loads)]
        return m, g

    def evaluate_conditions(self, designs, conditions, *, rated=None) -> tuple[np.ndarray, np.ndarray]:
        """Each design as built at one condition ``(resistance, concrete weight, boom angle)``:
        ``conditions`` is ``(3,)`` (the same for all) or ``(n_pop, 3)``."""
        D = self._designs(designs)
        C = np.asarray(conditions, float)
        C = np.broadcast_to(C, (len(D), 3)) if C.ndim == 1 else C
        if C.shape != (len(D), 3):
            raise ValueError(f"condition must have shape (3,) or ({len(D)}, 3) (resistance N, concrete weight N, "
                             f"boom angle rad), got {np.shape(conditions)}")
        bad = ~np.isfinite(C)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise ValueError(f"condition {model.CONDITION_NAMES[c]!r} of design {r} must be finite, got {C[r, c]!r}")
        R = self._rated(D, rated, None)
        n_m, n_c, L = len(self.metric_names), len(self.constraint_names), self.n_loads
        if len(D) == 0:
            return np.empty((0, n_m)), np.empty((0, n_c))
        cond = condition_columns(C, L)
        fn = condition_function(self.n_seg, self.config.samples, L, self.smooth, self.compiled, layout=self.layout)
        metrics, constraints = fn(np.ascontiguousarray(D.T), np.ascontiguousarray(R.T), np.ascontiguousarray(cond.T),
                                  self.constants, N=len(D))
        return metrics.T[:, :n_m], constraints.T[:, :n_c]

    def evaluate(self, designs, condition=None, *, envelope: Envelope | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``designs``: ``(n_pop, n_design)``. Without ``condition``: over the working envelope
        (metrics aggregated, constraints the worst case); with a ``condition`` ``(3,)`` or
        ``(n_pop, 3)``: as built at that condition (drives sized over the envelope).

        Returns ``metrics (n_pop, n_metrics)`` and ``constraints (n_pop, n_constraints)``,
        ``constraints <= 0`` feasible.
        """
        if condition is not None:
            return self.evaluate_conditions(designs, condition)
        env = envelope or self.envelope
        m, g = self.evaluate_grid(designs, env.loads_n, env.angles_rad, concrete_weight_n=env.concrete_weight_n,
                                  envelope=env)
        return env.aggregate_metrics(m, self.metric_names), worst(g)

    def evaluate_arm(self, arm: MixingArmSpec | None = None, condition=None) -> dict[str, float]:
        """Metrics and constraints of one tube-level arm, by name."""
        m, g = self.evaluate(self.design_vector(arm or self.base)[None, :], condition)
        out = dict(zip(self.metric_names, m[0]))
        out.update({f"g_{k}": v for k, v in zip(self.constraint_names, g[0])})
        return out
