"""Materials catalogue (paper Table 1), loaded from a shipped TOML file."""

from __future__ import annotations

import tomllib
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .checks import SpecError, non_negative, positive


@dataclass(frozen=True, slots=True)
class Material:
    """A linear-elastic isotropic material.

    Units are in the field names. ``relative_cost_per_kg`` is optional (the paper gives
    none); the evaluation layer documents where its figures come from.
    """

    key: str
    name: str
    density_kg_per_m3: float
    youngs_modulus_gpa: float
    yield_strength_mpa: float
    poisson_ratio: float
    relative_cost_per_kg: float = 1.0

    def __post_init__(self) -> None:
        f = f"material {self.key!r}"
        object.__setattr__(self, "density_kg_per_m3", positive(f"{f}.density_kg_per_m3", self.density_kg_per_m3))
        object.__setattr__(self, "youngs_modulus_gpa", positive(f"{f}.youngs_modulus_gpa", self.youngs_modulus_gpa))
        object.__setattr__(self, "yield_strength_mpa", positive(f"{f}.yield_strength_mpa", self.yield_strength_mpa))
        nu = non_negative(f"{f}.poisson_ratio", self.poisson_ratio)
        if nu >= 0.5:
            raise SpecError(f"{f}.poisson_ratio must be < 0.5, got {self.poisson_ratio!r}")
        object.__setattr__(self, "poisson_ratio", nu)
        object.__setattr__(
            self, "relative_cost_per_kg", positive(f"{f}.relative_cost_per_kg", self.relative_cost_per_kg)
        )

    @property
    def youngs_modulus_pa(self) -> float:
        return self.youngs_modulus_gpa * 1e9

    @property
    def shear_modulus_pa(self) -> float:
        """G = E / (2 (1 + nu)) for an isotropic material."""
        return self.youngs_modulus_pa / (2.0 * (1.0 + self.poisson_ratio))

    @property
    def yield_strength_pa(self) -> float:
        return self.yield_strength_mpa * 1e6


@dataclass(frozen=True, slots=True)
class Catalogue:
    """An ordered, immutable set of materials; the order defines material gene indices."""

    materials: tuple[Material, ...]

    def __post_init__(self) -> None:
        if not self.materials:
            raise SpecError("materials catalogue must not be empty, got []")
        keys = [m.key for m in self.materials]
        dup = sorted({k for k in keys if keys.count(k) > 1})
        if dup:
            raise SpecError(f"material keys must be unique, got duplicates {dup!r}")

    @property
    def keys(self) -> tuple[str, ...]:
        return tuple(m.key for m in self.materials)

    def __len__(self) -> int:
        return len(self.materials)

    def __iter__(self) -> Iterator[Material]:
        return iter(self.materials)

    def __getitem__(self, key: str) -> Material:
        for m in self.materials:
            if m.key == key:
                return m
        raise SpecError(f"unknown material {key!r}; the catalogue has {list(self.keys)!r}")

    def index(self, key: str) -> int:
        self[key]  # raises with the catalogue listed
        return self.keys.index(key)

    def by_index(self, i: int) -> Material:
        if not (0 <= int(i) < len(self.materials)) or int(i) != i:
            raise SpecError(f"material index must be an integer in [0, {len(self.materials) - 1}], got {i!r}")
        return self.materials[int(i)]


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """Load a catalogue from TOML (``[[material]]`` tables); the shipped Table 1 by default."""
    if path is None:
        return default_catalogue()
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    return _from_dict(data, str(path))


@cache
def default_catalogue() -> Catalogue:
    text = resources.files("mixopt.spec.data").joinpath("materials.toml").read_text()
    return _from_dict(tomllib.loads(text), "materials.toml")


def _from_dict(data: dict[str, Any], source: str) -> Catalogue:
    rows = data.get("material")
    if not isinstance(rows, list):
        raise SpecError(f"{source}: expected [[material]] tables, got {type(rows).__name__}")
    allowed = set(Material.__dataclass_fields__)
    mats = []
    for i, row in enumerate(rows):
        extra = set(row) - allowed
        if extra:
            raise SpecError(f"{source}: material[{i}] has unknown fields {sorted(extra)!r}")
        missing = {"key", "name", "density_kg_per_m3", "youngs_modulus_gpa", "yield_strength_mpa", "poisson_ratio"} - set(row)
        if missing:
            raise SpecError(f"{source}: material[{i}] lacks fields {sorted(missing)!r}")
        mats.append(Material(**row))
    return Catalogue(tuple(mats))
