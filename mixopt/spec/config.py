"""Load arms from TOML (stdlib ``tomllib``), validating every field on the way in.

Two kinds of file, told apart by the top-level ``kind`` key:

``kind = "dh"`` (the default): any serial revolute arm, one ``[[link]]`` table per joint::

    name = "planar 2R"
    gravity_m_per_s2 = [0.0, 0.0, -9.81]   # optional, world frame
    base_position_m = [0.0, 0.0, 0.5]      # optional: frame 0 in the world
    base_rpy_deg = [0.0, 0.0, 90.0]        # optional (URDF roll-pitch-yaw), or base_rotation = 3x3
    tool_offset_m = [0.0, 0.0, 0.0]        # optional, in the last link frame
    tool_rpy_deg = [0.0, 90.0, 0.0]        # optional, or tool_rotation = 3x3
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
    inertia_kg_m2 = [[0.1, 0, 0], [0, 0.9, 0], [0, 0, 0.9]]  # about the COM, link axes
    # or by name: inertia_kg_m2 = {ixx = 0.1, iyy = 0.9, izz = 0.9, ixy = 0.0, ixz = 0.0, iyz = 0.0};
    # a flat 6-vector only without products (toolboxes order the products differently)
    [link.drive]                           # optional
    gear_ratio = 150.0
    rotor_inertia_kg_m2 = 2e-4             # motor side; armature J_m G^2 on M's diagonal
    viscous_friction_nm_s_per_rad = 5.0    # joint side
    coulomb_friction_nm = 20.0

A massless link has ``mass_kg = 0`` and a zero inertia (``com_m`` and ``inertia_kg_m2`` may
then be left out).

``kind = "mixing_arm"``: the tube-level description of :mod:`mixopt.spec.mixing_arm`
(see ``mixopt/spec/data/reference_arm.toml``); a segment may carry non-structural mass along
it, ``line_mass_kg_per_m`` (a pump boom's concrete-filled pipe, see ``pump_boom_arm.toml``).
The slew joint's D-H row is the turret's: ``d`` its ``height_mm``, the optional ``a_mm``
(default 0: the first pitch axis offset from the slew axis, a rigid bracket) and ``alpha_deg``
(default 90: horizontal pitch axes) in ``[turret]``, the theta offset the slew joint's
``theta_offset_deg``. The optional top-level ``actuator_density_kg_per_m3`` (default 3000,
gear motors) gives the actuators' lumped masses their rotational inertia (spheres of it).
"""

from __future__ import annotations

import math
import tomllib
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .arm import IDENTITY3, ArmSpec, Drive, Inertial, dh_link, rotation_from_rpy
from .checks import SpecError, finite, one_of, positive, vector
from .checks import check_keys as _check_keys
from .checks import named_source as _named
from .constants import DEFAULT_GRAVITY_M_PER_S2
from .materials import Catalogue, default_catalogue, load_catalogue
from .mixing_arm import ACTUATOR_DENSITY_KG_PER_M3, ArmJoint, MixingArmSpec, tube_from_mm

_DH_LINK_FIELDS = {"name", "a_m", "alpha_deg", "d_m", "theta_offset_deg", "q_min_deg", "q_max_deg",
                   "mass_kg", "com_m", "inertia_kg_m2", "drive"}
_DRIVE_FIELDS = {"gear_ratio", "rotor_inertia_kg_m2", "viscous_friction_nm_s_per_rad", "coulomb_friction_nm"}
_DH_ARM_FIELDS = {"kind", "name", "gravity_m_per_s2", "tool_offset_m", "tool_rpy_deg", "tool_rotation",
                  "base_position_m", "base_rpy_deg", "base_rotation", "link"}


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


def _rotation(data: dict[str, Any], prefix: str) -> Any:
    """``{prefix}_rpy_deg`` (URDF roll-pitch-yaw) or ``{prefix}_rotation`` (3x3), not both.

    Any: the 3x3 is passed on unchecked, :class:`~mixopt.spec.arm.ArmSpec` validates it (and names the field).
    """
    rpy, mat = f"{prefix}_rpy_deg", f"{prefix}_rotation"
    if rpy in data and mat in data:
        raise SpecError(f"give {rpy!r} or {mat!r}, not both; got {data[rpy]!r} and {data[mat]!r}")
    if rpy in data:
        return tuple(map(tuple, rotation_from_rpy(*(math.radians(v) for v in vector(rpy, data[rpy], 3)))))
    return data.get(mat, IDENTITY3)


def _dh_arm(data: dict[str, Any], source: str) -> ArmSpec:
    _check_keys(source, data, _DH_ARM_FIELDS, {"link"})
    rows = data["link"]
    if not isinstance(rows, list) or not rows:
        raise SpecError(f"{source}: expected one or more [[link]] tables, got {rows!r}")
    links = []
    for i, row in enumerate(rows):
        label = row.get("name", f"link[{i}]")
        where = label
        massless = row.get("mass_kg") == 0
        _check_keys(f"{source}: {where}", row, _DH_LINK_FIELDS,
                    {"mass_kg"} if massless else {"mass_kg", "com_m", "inertia_kg_m2"})
        inertial = Inertial(row["mass_kg"], row.get("com_m", (0.0, 0.0, 0.0)),
                            row.get("inertia_kg_m2", ((0.0,) * 3,) * 3), label=where)
        drive_row = row.get("drive", {})
        if not isinstance(drive_row, dict):
            raise SpecError(f"{where}.drive must be a table of {sorted(_DRIVE_FIELDS)!r}, got {drive_row!r}")
        _check_keys(f"{source}: {where}.drive", drive_row, _DRIVE_FIELDS)
        drive = Drive(**drive_row, label=f"{where}.drive")
        kw = {k: row[k] for k in ("a_m", "alpha_deg", "d_m", "theta_offset_deg", "q_min_deg", "q_max_deg") if k in row}
        links.append(dh_link(label, inertial=inertial, drive=drive, **kw))
    return ArmSpec(data.get("name", Path(source).stem), tuple(links),
                   data.get("gravity_m_per_s2", DEFAULT_GRAVITY_M_PER_S2), data.get("tool_offset_m", (0.0, 0.0, 0.0)),
                   base_rotation=_rotation(data, "base"), base_position_m=data.get("base_position_m", (0.0, 0.0, 0.0)),
                   tool_rotation=_rotation(data, "tool"))


def mixing_arm_from_dict(data: dict[str, Any], *, source: str = "<dict>", base: Path | None = None) -> MixingArmSpec:
    """The tube-level arm of ``data``; every :class:`~mixopt.spec.SpecError` names ``source``."""
    with _named(source):
        return _mixing_arm(data, source, base)


def _mixing_arm(data: dict[str, Any], source: str, base: Path | None) -> MixingArmSpec:
    _check_keys(source, data, {"kind", "name", "gravity_m_per_s2", "materials", "turret", "head", "joint",
                               "segment", "working_range_deg", "actuator_density_kg_per_m3"},
                {"turret", "head", "joint", "segment"})
    catalogue: Catalogue = default_catalogue()
    if "materials" in data:  # a path to another catalogue, relative to the arm file
        if not isinstance(data["materials"], str):
            raise SpecError(f"materials must be the path of a materials file, got {data['materials']!r}")
        path = (base or Path(".")) / data["materials"]
        try:
            catalogue = load_catalogue(path)
        except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
            why = getattr(e, "strerror", None) or str(e)
            raise SpecError(f"materials = {data['materials']!r}: cannot load {str(path)!r}: {why}") from None
    tube_keys = {"name", "length_mm", "outer_diameter_mm", "wall_thickness_mm", "material"}
    turret = dict(data["turret"])
    _check_keys(f"{source}: turret", turret, tube_keys - {"length_mm"} | {"height_mm", "a_mm", "alpha_deg"},
                tube_keys - {"name", "length_mm"} | {"height_mm"})
    turret_tube = tube_from_mm("turret", length_mm=turret["height_mm"],
                               outer_diameter_mm=turret["outer_diameter_mm"],
                               wall_thickness_mm=turret["wall_thickness_mm"], material=turret["material"],
                               catalogue=catalogue)
    segments = []
    for i, row in enumerate(data["segment"]):
        label = row.get("name", f"segment[{i}]")
        _check_keys(f"{source}: {label}", row, tube_keys | {"line_mass_kg_per_m"}, tube_keys - {"name"})
        segments.append(tube_from_mm(label, **{k: v for k, v in row.items() if k != "name"}, catalogue=catalogue))
    joints = []
    for i, row in enumerate(data["joint"]):
        label = row.get("name", f"joint[{i}]")
        _check_keys(f"{source}: {label}", row, {"name", "q_min_deg", "q_max_deg", "theta_offset_deg",
                                                 "actuator_mass_kg", "viscous_friction_nm_s_per_rad",
                                                 "coulomb_friction_nm"}, {"q_min_deg", "q_max_deg", "actuator_mass_kg"})
        lo, hi = finite(f"{label}.q_min_deg", row["q_min_deg"]), finite(f"{label}.q_max_deg", row["q_max_deg"])
        if lo >= hi:
            raise SpecError(f"{label}.q_min_deg must be < q_max_deg (did you swap the limits?), got "
                            f"{row['q_min_deg']!r} >= {row['q_max_deg']!r}")
        offset = finite(f"{label}.theta_offset_deg", row.get("theta_offset_deg", 0.0))
        joints.append(ArmJoint(label, math.radians(lo), math.radians(hi),
                               row["actuator_mass_kg"], math.radians(offset),
                               row.get("viscous_friction_nm_s_per_rad", 0.0), row.get("coulomb_friction_nm", 0.0)))
    head = data["head"]
    _check_keys(f"{source}: head", head, {"mass_kg", "radius_mm"}, {"mass_kg", "radius_mm"})
    return MixingArmSpec(data.get("name", "mixing arm"), turret_tube, tuple(segments), tuple(joints),
                         head["mass_kg"], positive("head.radius_mm", head["radius_mm"]) / 1e3,
                         tuple(data.get("gravity_m_per_s2", DEFAULT_GRAVITY_M_PER_S2)), catalogue,
                         math.radians(positive("working_range_deg", data.get("working_range_deg", 100.0))),
                         finite("turret.a_mm", turret.get("a_mm", 0.0)) / 1e3,
                         math.radians(finite("turret.alpha_deg", turret.get("alpha_deg", 90.0))),
                         positive("actuator_density_kg_per_m3",
                                  data.get("actuator_density_kg_per_m3", ACTUATOR_DENSITY_KG_PER_M3)))


@cache
def reference_mixing_arm() -> MixingArmSpec:
    """The shipped pre-optimisation mixing arm, tube-level description."""
    res = resources.files("mixopt.spec.data").joinpath("reference_arm.toml")
    return mixing_arm_from_dict(tomllib.loads(res.read_text()), source="reference_arm.toml")


def reference_arm() -> ArmSpec:
    """The baseline concrete-mixing arm as an :class:`~mixopt.spec.arm.ArmSpec` (``arm.structure`` holds the tubes)."""
    return reference_mixing_arm().to_arm()
