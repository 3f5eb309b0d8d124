"""Numeric front end of the evaluation graph: many designs per call, compiled once.

Designs are rows, ``(n_pop, n_design)`` in the layout of
:func:`mixopt.evaluation.model.design_names`; the batched C call sees them as columns.
"""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import numpy as np

from ..model import compiled as _compiled
from ..spec.config import reference_mixing_arm
from ..spec.mixing_arm import ACTUATOR_DENSITY_KG_PER_M3, MixingArmSpec
from . import cycle, model, structure
from .config import EvaluationConfig, default_config

_SOURCES = [Path(model.__file__), Path(cycle.__file__), Path(structure.__file__), Path(_compiled.__file__),
            Path(model.__file__).parents[1] / "model" / "symbolic.py"]


@cache
def _function(n_seg: int, samples: int, smooth: float | None, compiled: bool):
    build = lambda: {f.name(): f for f in [model.build_evaluation(n_seg, samples, smooth=smooth)]}  # noqa: E731
    name = f"evaluate_{n_seg}seg_{samples}s" + ("" if smooth is None else "_smooth")
    if compiled:
        lib = _compiled.load_or_build("mixopt_eval", (n_seg, samples, smooth), _SOURCES, build)
        return lib[name]
    return _compiled.InterpretedFunction(build()[name])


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
        self._fn = _function(self.n_seg, self.config.samples, smooth, self.compiled)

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
            "period_s": cfg.period_s, "mixing_resistance_variation": cfg.mixing_resistance_variation,
            "drag_regularisation_m_per_s": cfg.drag_regularisation_m_per_s, "max_tool_load_n": cfg.max_tool_load_n,
            "gear_efficiency": cfg.gear_efficiency, "copper_loss_w_per_nm": cfg.copper_loss_w_per_nm,
            "sizing_margin": cfg.sizing_margin, "max_rated_torque_nm": cfg.max_rated_torque_nm,
            "actuator_mass_base_kg": cfg.actuator_mass_base_kg,
            "actuator_mass_coefficient": cfg.actuator_mass_coefficient,
            "actuator_mass_exponent": cfg.actuator_mass_exponent,
            "joint_stiffness_per_rated_torque": cfg.joint_stiffness_per_rated_torque,
            "shear_coefficient": cfg.shear_coefficient, "actuator_density_kg_per_m3": ACTUATOR_DENSITY_KG_PER_M3,
            "min_safety_factor": cfg.min_safety_factor, "max_joint_speed_rad_per_s": cfg.max_joint_speed_rad_per_s,
            "max_deflection_mm": cfg.max_deflection_mm, "frequency_ratio": cfg.frequency_ratio,
            "material_cost_budget_abs": cfg.material_cost_budget * self.baseline_cost(),
            "required_reach_m": cfg.required_reach_m, "max_tip_height_m": cfg.max_tip_height_m,
        }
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
        """Design working condition: mean mixing resistance, concrete weight, nominal boom angle."""
        cfg = self.config
        return np.array([cfg.mixing_resistance_mean_n, cfg.concrete_mass_kg * 9.81,
                         math.radians(cfg.nominal_pose_deg[1])])

    def design_vector(self, arm: MixingArmSpec) -> np.ndarray:
        """The evaluation-layer design vector of a tube-level arm description."""
        geo = [v for t in arm.segments for v in (t.length_m, t.section.outer_diameter_m, t.section.wall_thickness_m)]
        mats = [v for t in arm.segments for v in material_row(t.material)]
        return np.array(geo + [arm.working_range_rad] + mats, dtype=float)

    # -- evaluation -----------------------------------------------------------------------
    def evaluate(self, designs, condition=None) -> tuple[np.ndarray, np.ndarray]:
        """``designs``: ``(n_pop, n_design)``; ``condition``: ``(3,)`` or ``(n_pop, 3)``.

        Returns ``metrics (n_pop, n_metrics)`` and ``constraints (n_pop, n_constraints)``,
        ``constraints <= 0`` feasible.
        """
        D = np.atleast_2d(np.asarray(designs, dtype=float))
        if D.ndim != 2 or D.shape[1] != len(self.design_names):
            raise ValueError(f"designs must have shape (n_pop, {len(self.design_names)}), got {np.shape(designs)}")
        cond = self.default_condition() if condition is None else np.asarray(condition, dtype=float)
        cond_arg = cond if cond.ndim == 1 else np.ascontiguousarray(cond.T)
        metrics, constraints = self._fn(D.T, cond_arg, self.constants, N=D.shape[0])
        return metrics.T, constraints.T

    def evaluate_arm(self, arm: MixingArmSpec | None = None, condition=None) -> dict[str, float]:
        """Metrics and constraints of one tube-level arm, by name."""
        m, g = self.evaluate(self.design_vector(arm or self.base)[None, :], condition)
        out = dict(zip(self.metric_names, m[0]))
        out.update({f"g_{k}": v for k, v in zip(self.constraint_names, g[0])})
        return out
