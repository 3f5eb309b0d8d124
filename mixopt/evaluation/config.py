"""The evaluation model's constants (``data/model.toml``), as one frozen, validated record."""

from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, fields, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from ..spec.checks import SpecError, finite, positive, vector
from ..spec.constants import STANDARD_GRAVITY_M_PER_S2
from .envelope import Envelope

_SECTIONS = ("cycle", "load", "envelope", "drive", "constraints", "calibration")
#: sections whose keys carry the section name as a prefix in the record
_PREFIXED = ("envelope",)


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
    # envelope (the working conditions every design must serve)
    envelope_mixing_resistance_n: tuple[float, float]
    envelope_boom_angle_deg: tuple[float, float]
    envelope_load_points: int
    envelope_angle_points: int
    envelope_aggregate: str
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
    # cycle, optional: the tool arm's pitch from the horizontal at the nominal pose (a mixing
    # arm's hangs vertical)
    tool_pitch_deg: float = -90.0

    def __post_init__(self):
        n = len(self.nominal_pose_deg)
        for f in ("nominal_pose_deg", "knead_amplitude_deg", "knead_phase_deg"):
            object.__setattr__(self, f, vector(f"model.{f}", getattr(self, f), n))
        if int(self.samples) != self.samples or self.samples < 4:
            raise SpecError(f"model.samples must be an integer >= 4, got {self.samples!r}")
        object.__setattr__(self, "samples", int(self.samples))
        for f in ("envelope_mixing_resistance_n", "envelope_boom_angle_deg"):
            lo, hi = vector(f"model.{f}", getattr(self, f), 2)
            if lo > hi:
                raise SpecError(f"model.{f} must be [low, high] (did you swap the limits?), got [{lo!r}, {hi!r}]")
            object.__setattr__(self, f, (lo, hi))
        if self.envelope_mixing_resistance_n[0] < 0:
            raise SpecError(f"model.envelope_mixing_resistance_n must be >= 0, got {self.envelope_mixing_resistance_n!r}")
        for f in ("envelope_load_points", "envelope_angle_points"):
            v = getattr(self, f)
            if isinstance(v, bool) or int(v) != v or v < 1:
                raise SpecError(f"model.{f} must be an integer >= 1, got {v!r}")
            object.__setattr__(self, f, int(v))
        if self.envelope_aggregate not in ("mean", "worst"):
            raise SpecError(f"model.envelope_aggregate must be 'mean' or 'worst', got {self.envelope_aggregate!r}")
        for f in ("period_s", "max_tool_load_n", "drag_regularisation_m_per_s", "copper_loss_w_per_nm",
                  "sizing_margin", "max_rated_torque_nm", "actuator_mass_exponent", "shear_coefficient",
                  "min_safety_factor", "max_joint_speed_rad_per_s", "max_deflection_mm", "frequency_ratio",
                  "material_cost_budget"):
            object.__setattr__(self, f, positive(f"model.{f}", getattr(self, f)))
        object.__setattr__(self, "max_tip_height_m", finite("model.max_tip_height_m", self.max_tip_height_m))
        object.__setattr__(self, "tool_pitch_deg", finite("model.tool_pitch_deg", self.tool_pitch_deg))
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

    def envelope(self, *, load_points: int | None = None, angle_points: int | None = None,
                 aggregate: str | None = None) -> Envelope:
        """The working envelope's grid (``[envelope]`` of ``model.toml``); the point counts and the
        aggregate can be overridden (a denser grid for checks and convergence studies)."""
        return Envelope.grid(self.envelope_mixing_resistance_n, self.envelope_boom_angle_deg,
                             load_points or self.envelope_load_points, angle_points or self.envelope_angle_points,
                             self.concrete_weight_n, aggregate or self.envelope_aggregate)

    @property
    def concrete_weight_n(self) -> float:
        return self.concrete_mass_kg * STANDARD_GRAVITY_M_PER_S2

    @property
    def calibrated(self) -> bool:
        return self.actuator_mass_coefficient > 0 and self.joint_stiffness_per_rated_torque > 0

    def replace(self, **changes) -> EvaluationConfig:
        return replace(self, **changes)


def with_overrides(config: EvaluationConfig, sections: dict, source: str = "<overrides>") -> EvaluationConfig:
    """``config`` with some keys of its file's sections replaced (``{section: {key: value}}``),
    validated as the file itself would be; errors name ``source``, the section and the key."""
    changes: dict[str, Any] = {}  # raw file values: EvaluationConfig checks each, as it does a file's
    names = {f.name for f in fields(EvaluationConfig)}
    for sec, table in sections.items():
        if sec not in _SECTIONS:
            raise SpecError(f"{source}: [{sec}] is not a section of the model file; known: {list(_SECTIONS)!r}")
        for k, v in table.items():
            name = f"{sec}_{k}" if sec in _PREFIXED else k
            if name not in names:
                known = sorted(n.removeprefix(f"{sec}_") for n in names if sec not in _PREFIXED or n.startswith(sec))
                raise SpecError(f"{source}: [{sec}] has no key {k!r}; the model file's keys: {known!r}")
            changes[name] = list(v) if isinstance(v, tuple) else v
    try:
        return replace(config, **changes)
    except SpecError as e:
        raise SpecError(f"{source}: {e}") from None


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
        flat.update({(f"{sec}_{k}" if sec in _PREFIXED else k): v for k, v in data[sec].items()})
    unknown = set(data) - set(_SECTIONS)
    names = {f.name for f in fields(EvaluationConfig)}
    extra = set(flat) - names
    if unknown or extra:
        raise SpecError(f"{source}: unknown sections {sorted(unknown)!r} or fields {sorted(extra)!r}")
    missing = names - set(flat) - {f.name for f in fields(EvaluationConfig) if f.default is not MISSING}
    if missing:
        raise SpecError(f"{source}: missing fields {sorted(missing)!r}")
    return EvaluationConfig(**flat)
