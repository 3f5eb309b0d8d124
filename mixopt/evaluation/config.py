"""The evaluation model's constants (``data/model.toml``), as one frozen, validated record."""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, fields, replace
from functools import cache
from importlib import resources
from pathlib import Path

from ..spec._checks import SpecError, finite, positive, vector

_SECTIONS = ("cycle", "load", "drive", "constraints", "calibration")


@dataclass(frozen=True, slots=True)
class EvaluationConfig:
    """Working conditions, drive model, constraint limits and calibrated constants.

    Field names carry units; see ``mixopt/evaluation/data/model.toml`` for the reason
    behind every value.
    """

    # cycle
    period_s: float
    nominal_pose_deg: tuple[float, ...]
    knead_amplitude_deg: tuple[float, ...]
    knead_phase_deg: tuple[float, ...]
    samples: int
    # load
    mixing_resistance_mean_n: float
    mixing_resistance_variation: float
    concrete_mass_kg: float
    max_tool_load_n: float
    drag_regularisation_m_per_s: float
    # drive
    gear_efficiency: float
    copper_loss_w_per_nm: float
    sizing_margin: float
    max_rated_torque_nm: float
    actuator_mass_base_kg: float
    actuator_mass_exponent: float
    shear_coefficient: float
    # constraints
    min_safety_factor: float
    max_joint_speed_rad_per_s: float
    max_deflection_mm: float
    frequency_ratio: float
    material_cost_budget: float
    required_reach_m: float
    max_tip_height_m: float
    # calibration
    actuator_mass_coefficient: float
    joint_stiffness_per_rated_torque: float

    def __post_init__(self):
        n = len(self.nominal_pose_deg)
        for f in ("nominal_pose_deg", "knead_amplitude_deg", "knead_phase_deg"):
            object.__setattr__(self, f, vector(f"model.{f}", getattr(self, f), n))
        if int(self.samples) != self.samples or self.samples < 4:
            raise SpecError(f"model.samples must be an integer >= 4, got {self.samples!r}")
        object.__setattr__(self, "samples", int(self.samples))
        for f in ("period_s", "max_tool_load_n", "drag_regularisation_m_per_s", "copper_loss_w_per_nm",
                  "sizing_margin", "max_rated_torque_nm", "actuator_mass_exponent", "shear_coefficient",
                  "min_safety_factor", "max_joint_speed_rad_per_s", "max_deflection_mm", "frequency_ratio",
                  "material_cost_budget"):
            object.__setattr__(self, f, positive(f"model.{f}", getattr(self, f)))
        object.__setattr__(self, "max_tip_height_m", finite("model.max_tip_height_m", self.max_tip_height_m))
        object.__setattr__(self, "required_reach_m", positive("model.required_reach_m", self.required_reach_m))
        for f in ("mixing_resistance_mean_n", "concrete_mass_kg", "actuator_mass_base_kg",
                  "actuator_mass_coefficient", "joint_stiffness_per_rated_torque"):
            v = finite(f"model.{f}", getattr(self, f))
            if v < 0:
                raise SpecError(f"model.{f} must be >= 0, got {v!r}")
        if not 0 < self.gear_efficiency <= 1:
            raise SpecError(f"model.gear_efficiency must be in (0, 1], got {self.gear_efficiency!r}")
        if not 0 <= self.mixing_resistance_variation < 0.15:
            raise SpecError("model.mixing_resistance_variation must be in [0, 0.15) so that the load's "
                            f"peak-to-peak stays below 30 % of its mean, got {self.mixing_resistance_variation!r}")

    @property
    def omega_rad_per_s(self) -> float:
        return 2 * math.pi / self.period_s

    @property
    def highest_operating_frequency_hz(self) -> float:
        """Highest harmonic of the cycle: kneading at 2x, load variation at 3x the stroke."""
        return 3.0 / self.period_s

    @property
    def calibrated(self) -> bool:
        return self.actuator_mass_coefficient > 0 and self.joint_stiffness_per_rated_torque > 0

    def replace(self, **changes) -> "EvaluationConfig":
        return replace(self, **changes)


def load_config(path: str | Path) -> EvaluationConfig:
    with open(path, "rb") as fh:
        return _from_dict(tomllib.load(fh), str(path))


@cache
def default_config() -> EvaluationConfig:
    text = resources.files("mixopt.evaluation.data").joinpath("model.toml").read_text()
    return _from_dict(tomllib.loads(text), "model.toml")


def _from_dict(data: dict, source: str) -> EvaluationConfig:
    flat = {}
    for sec in _SECTIONS:
        if sec not in data:
            raise SpecError(f"{source}: missing section [{sec}]")
        flat.update(data[sec])
    unknown = set(data) - set(_SECTIONS)
    names = {f.name for f in fields(EvaluationConfig)}
    extra = set(flat) - names
    if unknown or extra:
        raise SpecError(f"{source}: unknown sections {sorted(unknown)!r} or fields {sorted(extra)!r}")
    missing = names - set(flat)
    if missing:
        raise SpecError(f"{source}: missing fields {sorted(missing)!r}")
    return EvaluationConfig(**flat)
