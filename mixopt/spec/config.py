"""Load arms from TOML (stdlib ``tomllib``), validating every field on the way in.

Two kinds of file, told apart by the top-level ``kind`` key:

``kind = "dh"`` (the default): any serial revolute arm, one ``[[link]]`` table per joint::

    name = "planar 2R"
    gravity_m_per_s2 = [0.0, 0.0, -9.81]   # optional
    tool_offset_m = [0.0, 0.0, 0.0]        # optional, in the last link frame
    [[link]]
    name = "shoulder"
    a_m = 1.0
    alpha_deg = 0.0
    d_m = 0.0
    theta_offset_deg = 0.0                 # optional
    q_min_deg = -170.0                     # optional (default -180)
    q_max_deg = 170.0
    mass_kg = 10.0
    com_m = [-0.5, 0.0, 0.0]               # in link frame i
    inertia_kg_m2 = [[0.1, 0, 0], [0, 0.9, 0], [0, 0, 0.9]]  # about the COM, or (ixx, iyy, izz, ixy, ixz, iyz)

``kind = "mixing_arm"``: the tube-level description of :mod:`mixopt.spec.mixing_arm`
(see ``mixopt/spec/data/reference_arm.toml``).
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Iterator
from collections.abc import Set as AbstractSet
from contextlib import contextmanager
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from ._checks import SpecError, finite, one_of, positive
from .arm import ArmSpec, Inertial, dh_link
from .constants import DEFAULT_GRAVITY_M_PER_S2
from .materials import Catalogue, default_catalogue, load_catalogue
from .mixing_arm import ArmJoint, MixingArmSpec, tube_from_mm

_DH_LINK_FIELDS = {"name", "a_m", "alpha_deg", "d_m", "theta_offset_deg", "q_min_deg", "q_max_deg",
                   "mass_kg", "com_m", "inertia_kg_m2"}


def load_arm(path: str | Path) -> ArmSpec:
    """Load any arm config (``kind = "dh"`` or ``"mixing_arm"``) and return its :class:`~mixopt.spec.arm.ArmSpec`."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    return arm_from_dict(data, source=str(path), base=path.parent)


def arm_from_dict(data: dict[str, Any], *, source: str = "<dict>", base: Path | None = None) -> ArmSpec:
    """An arm from the parsed TOML ``data``; every :class:`~mixopt.spec.SpecError` names ``source``."""
    with _named(source):
        kind = one_of("kind", data.get("kind", "dh"), ["dh", "mixing_arm"])
        if kind == "dh":
            return _dh_arm(data, source)
        return mixing_arm_from_dict(data, source=source, base=base).to_arm()


@contextmanager
def _named(source: str) -> Iterator[None]:
    """Prefix the file to a field error that does not name it yet (checks deep in the spec
    classes know the field, not the file)."""
    try:
        yield
    except SpecError as e:
        if str(e).startswith(f"{source}: "):
            raise
        raise SpecError(f"{source}: {e}") from None


def _check_keys(where: str, table: dict[str, Any], allowed: set[str], required: AbstractSet[str] = frozenset()) -> None:
    extra = set(table) - allowed
    if extra:
        raise SpecError(f"{where} has unknown fields {sorted(extra)!r}; allowed: {sorted(allowed)!r}")
    missing = set(required) - set(table)
    if missing:
        raise SpecError(f"{where} lacks required fields {sorted(missing)!r}")


def _dh_arm(data: dict[str, Any], source: str) -> ArmSpec:
    _check_keys(source, data, {"kind", "name", "gravity_m_per_s2", "tool_offset_m", "link"}, {"link"})
    rows = data["link"]
    if not isinstance(rows, list) or not rows:
        raise SpecError(f"{source}: expected one or more [[link]] tables, got {rows!r}")
    links = []
    for i, row in enumerate(rows):
        label = row.get("name", f"link[{i}]")
        _check_keys(f"{source}: {label}", row, _DH_LINK_FIELDS, {"mass_kg", "com_m", "inertia_kg_m2"})
        inertial = Inertial(row["mass_kg"], row["com_m"], row["inertia_kg_m2"], label=label)
        kw = {k: row[k] for k in ("a_m", "alpha_deg", "d_m", "theta_offset_deg", "q_min_deg", "q_max_deg") if k in row}
        links.append(dh_link(label, inertial=inertial, **kw))
    return ArmSpec(data.get("name", Path(source).stem), tuple(links),
                   data.get("gravity_m_per_s2", DEFAULT_GRAVITY_M_PER_S2), data.get("tool_offset_m", (0.0, 0.0, 0.0)))


def mixing_arm_from_dict(data: dict[str, Any], *, source: str = "<dict>", base: Path | None = None) -> MixingArmSpec:
    """The tube-level arm of ``data``; every :class:`~mixopt.spec.SpecError` names ``source``."""
    with _named(source):
        return _mixing_arm(data, source, base)


def _mixing_arm(data: dict[str, Any], source: str, base: Path | None) -> MixingArmSpec:
    _check_keys(source, data, {"kind", "name", "gravity_m_per_s2", "materials", "turret", "head", "joint",
                               "segment", "working_range_deg"}, {"turret", "head", "joint", "segment"})
    catalogue: Catalogue = default_catalogue()
    if "materials" in data:  # a path to another catalogue, relative to the arm file
        catalogue = load_catalogue((base or Path(".")) / data["materials"])
    tube_keys = {"name", "length_mm", "outer_diameter_mm", "wall_thickness_mm", "material"}
    turret = dict(data["turret"])
    _check_keys(f"{source}: turret", turret, tube_keys - {"length_mm"} | {"height_mm"},
                tube_keys - {"name", "length_mm"} | {"height_mm"})
    turret_tube = tube_from_mm("turret", length_mm=turret["height_mm"],
                               outer_diameter_mm=turret["outer_diameter_mm"],
                               wall_thickness_mm=turret["wall_thickness_mm"], material=turret["material"],
                               catalogue=catalogue)
    segments = []
    for i, row in enumerate(data["segment"]):
        label = row.get("name", f"segment[{i}]")
        _check_keys(f"{source}: {label}", row, tube_keys, tube_keys - {"name"})
        segments.append(tube_from_mm(label, **{k: v for k, v in row.items() if k != "name"}, catalogue=catalogue))
    joints = []
    for i, row in enumerate(data["joint"]):
        label = row.get("name", f"joint[{i}]")
        _check_keys(f"{source}: {label}", row, {"name", "q_min_deg", "q_max_deg", "theta_offset_deg",
                                                 "actuator_mass_kg"}, {"q_min_deg", "q_max_deg", "actuator_mass_kg"})
        lo, hi = finite(f"{label}.q_min_deg", row["q_min_deg"]), finite(f"{label}.q_max_deg", row["q_max_deg"])
        if lo >= hi:
            raise SpecError(f"{label}.q_min_deg must be < q_max_deg (did you swap the limits?), got "
                            f"{row['q_min_deg']!r} >= {row['q_max_deg']!r}")
        joints.append(ArmJoint(label, math.radians(row["q_min_deg"]), math.radians(row["q_max_deg"]),
                               row["actuator_mass_kg"], math.radians(row.get("theta_offset_deg", 0.0))))
    head = data["head"]
    _check_keys(f"{source}: head", head, {"mass_kg", "radius_mm"}, {"mass_kg", "radius_mm"})
    return MixingArmSpec(data.get("name", "mixing arm"), turret_tube, tuple(segments), tuple(joints),
                         head["mass_kg"], positive("head.radius_mm", head["radius_mm"]) / 1e3,
                         tuple(data.get("gravity_m_per_s2", DEFAULT_GRAVITY_M_PER_S2)), catalogue,
                         math.radians(positive("working_range_deg", data.get("working_range_deg", 100.0))))


@cache
def reference_mixing_arm() -> MixingArmSpec:
    """The shipped pre-optimisation mixing arm, tube-level description."""
    res = resources.files("mixopt.spec.data").joinpath("reference_arm.toml")
    return mixing_arm_from_dict(tomllib.loads(res.read_text()), source="reference_arm.toml")


def reference_arm() -> ArmSpec:
    """The baseline concrete-mixing arm as an :class:`~mixopt.spec.arm.ArmSpec` (``arm.structure`` holds the tubes)."""
    return reference_mixing_arm().to_arm()
