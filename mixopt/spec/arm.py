"""Serial revolute arms in standard Denavit-Hartenberg form, with per-link inertial data.

Conventions (standard D-H, paper Eq. 7): joint ``i`` rotates about ``z_{i-1}``; the link
transform is ``A_i = Rz(q_i + theta_offset_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``; link ``i`` is
rigidly attached to frame ``i`` (at its distal end), so its centre of mass and inertia are
given in frame ``i``. Frame 0 is the chain's base; ``base_rotation`` and ``base_position_m``
place it in the world (the frame gravity, tool wrenches, kinematics and Jacobians are given
in). The tool frame is ``tool_offset_m`` and ``tool_rotation`` in frame ``n``.

Each joint may carry drive data (:class:`Drive`): gear ratio ``G``, rotor inertia ``J_m``
(motor side) and joint-side friction. The rotor adds the armature ``J_m G^2`` to the diagonal
of the mass matrix (the rotor spins ``G`` times faster than the joint, and its own gyroscopic
coupling is neglected, as in MuJoCo's ``armature`` and Pinocchio's ``model.armature``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .checks import SpecError, bounded, finite, inertia_tensor, non_negative, positive, rotation, vector
from .constants import DEFAULT_GRAVITY_M_PER_S2

if TYPE_CHECKING:  # for the annotation only: loading a spec never loads the model (ALLOWED_EDGES)
    from ..model.dynamics import ArmDynamics

#: Layout of the parameter vector every compiled dynamics function takes (see mixopt.model): the
#: global entries first, then :data:`LINK_PARAMS` per link.
GLOBAL_PARAMS = ("gravity_x", "gravity_y", "gravity_z", "tool_x", "tool_y", "tool_z")
#: the entries of one link in the parameter vector (a D-H row, then the inertial data)
LINK_PARAMS = ("a", "alpha", "d", "theta_offset", "mass", "com_x", "com_y", "com_z",
               "ixx", "iyy", "izz", "ixy", "ixz", "iyz", "armature")
IDENTITY3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def rotation_from_rpy(roll_rad: float, pitch_rad: float, yaw_rad: float) -> np.ndarray:
    """``R = Rz(yaw) Ry(pitch) Rx(roll)`` (the URDF convention)."""
    cr, sr, cp, sp, cy, sy = (f(a) for a in (roll_rad, pitch_rad, yaw_rad) for f in (math.cos, math.sin))
    return np.array([[cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
                     [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
                     [-sp, cp * sr, cp * cr]])


def n_params(n_joints: int) -> int:
    """Length of the parameter vector for an arm of ``n_joints`` revolute joints."""
    return len(GLOBAL_PARAMS) + len(LINK_PARAMS) * n_joints


@dataclass(frozen=True, slots=True)
class Inertial:
    """Mass, centre of mass (m, link frame) and 3x3 inertia about the COM (kg m^2, link axes).

    ``mass_kg = 0`` with a zero inertia is a massless link (a pure frame, e.g. a wrist
    offset); the inertia is positive semi-definite (a point mass has none, a thin rod none
    about its axis). ``inertia_kg_m2`` is a 3x3 matrix or a mapping of named keys
    ``ixx, iyy, izz, ixy, ixz, iyz`` (see ``mixopt.spec.checks.matrix3``).
    """

    mass_kg: float
    com_m: tuple[float, float, float]
    inertia_kg_m2: tuple[tuple[float, float, float], ...]
    label: str = "link"

    def __post_init__(self) -> None:
        object.__setattr__(self, "mass_kg", non_negative(f"{self.label}.mass_kg", self.mass_kg))
        bounded(f"{self.label}.mass_kg", self.mass_kg, "kg")
        object.__setattr__(self, "com_m", vector(f"{self.label}.com_m", self.com_m, 3))
        for i, c in enumerate(self.com_m):
            bounded(f"{self.label}.com_m[{i}]", c, "m")
        object.__setattr__(self, "inertia_kg_m2", inertia_tensor(f"{self.label}.inertia_kg_m2", self.inertia_kg_m2,
                                                                 massless=self.mass_kg == 0.0))
        for i, row in enumerate(self.inertia_kg_m2):
            for j, v in enumerate(row):
                bounded(f"{self.label}.inertia_kg_m2[{i}][{j}]", v, "kg m^2")

    @staticmethod
    def combine(parts: list[tuple[float, np.ndarray, np.ndarray]], label: str = "link") -> Inertial:
        """Lump rigid parts ``(mass, com, inertia_about_own_com)`` by the parallel-axis theorem."""
        m = sum(p[0] for p in parts)
        if m == 0.0:
            return Inertial(0.0, (0.0, 0.0, 0.0), ((0.0,) * 3,) * 3, label)
        # a sum of arrays is an array (mypy sees sum's int start); asarray returns it as is
        c = np.asarray(sum(p[0] * np.asarray(p[1], float) for p in parts) / m)
        inertia = np.zeros((3, 3))
        for mi, ci, ii in parts:
            r = np.asarray(ci, float) - c
            inertia += np.asarray(ii, float) + mi * (r @ r * np.eye(3) - np.outer(r, r))
        return Inertial(m, (float(c[0]), float(c[1]), float(c[2])), tuple(map(tuple, inertia)), label)

    def as_vector(self) -> np.ndarray:
        i = np.array(self.inertia_kg_m2)
        return np.array([self.mass_kg, *self.com_m, i[0, 0], i[1, 1], i[2, 2], i[0, 1], i[0, 2], i[1, 2]])


@dataclass(frozen=True, slots=True)
class Drive:
    """The drive of one joint: reducer and motor as the joint sees them.

    Parameters
    ----------
    gear_ratio : float, > 0 - motor turns per joint turn
    rotor_inertia_kg_m2 : float, >= 0 - motor rotor (and input stage) inertia, motor side
    viscous_friction_nm_s_per_rad : float, >= 0 - joint-side viscous friction
    coulomb_friction_nm : float, >= 0 - joint-side dry friction
    """

    gear_ratio: float = 1.0
    rotor_inertia_kg_m2: float = 0.0
    viscous_friction_nm_s_per_rad: float = 0.0
    coulomb_friction_nm: float = 0.0
    label: str = "drive"

    def __post_init__(self) -> None:
        object.__setattr__(self, "gear_ratio", positive(f"{self.label}.gear_ratio", self.gear_ratio))
        for f in ("rotor_inertia_kg_m2", "viscous_friction_nm_s_per_rad", "coulomb_friction_nm"):
            object.__setattr__(self, f, non_negative(f"{self.label}.{f}", getattr(self, f)))

    @property
    def armature_kg_m2(self) -> float:
        """Rotor inertia reflected to the joint, ``J_m G^2`` (added to ``M_jj``)."""
        return self.rotor_inertia_kg_m2 * self.gear_ratio**2

    def friction_torque_nm(self, qd: float | np.ndarray) -> float | np.ndarray:
        """Joint-side friction torque opposing ``qd`` (rad/s): ``b qd + tau_c sign(qd)``."""
        return self.viscous_friction_nm_s_per_rad * qd + self.coulomb_friction_nm * np.sign(qd)

    @property
    def is_ideal(self) -> bool:
        return self.rotor_inertia_kg_m2 == 0.0 and self.viscous_friction_nm_s_per_rad == 0.0 \
            and self.coulomb_friction_nm == 0.0


@dataclass(frozen=True, slots=True)
class Link:
    """One revolute joint and the rigid link it drives (standard D-H row plus inertia)."""

    name: str
    a_m: float
    alpha_rad: float
    d_m: float
    theta_offset_rad: float
    q_min_rad: float
    q_max_rad: float
    inertial: Inertial
    drive: Drive = Drive()

    def __post_init__(self) -> None:
        if not isinstance(self.drive, Drive):
            raise SpecError(f"{self.name}.drive must be a Drive, got {self.drive!r}")
        for f in ("a_m", "alpha_rad", "d_m", "theta_offset_rad", "q_min_rad", "q_max_rad"):
            object.__setattr__(self, f, finite(f"{self.name}.{f}", getattr(self, f)))
        for f in ("a_m", "d_m"):
            bounded(f"{self.name}.{f}", getattr(self, f), "m")
        if self.q_min_rad >= self.q_max_rad:
            raise SpecError(
                f"{self.name}.q_min_rad must be < q_max_rad (did you swap the limits?), "
                f"got {self.q_min_rad!r} >= {self.q_max_rad!r}"
            )

    def dh_vector(self) -> np.ndarray:
        return np.array([self.a_m, self.alpha_rad, self.d_m, self.theta_offset_rad])


@dataclass(frozen=True, slots=True)
class ArmSpec:
    """An immutable serial revolute arm.

    Parameters
    ----------
    name : str
    links : tuple of Link, length n (number of joints)
    gravity_m_per_s2 : (3,) gravity in the world frame
    tool_offset_m : (3,) tool point in the last link's frame
    structure : optional description the arm was built from (e.g. a
        :class:`mixopt.spec.mixing_arm.MixingArmSpec`), for structural metrics.
    base_rotation : (3, 3) orientation of frame 0 in the world (default identity)
    base_position_m : (3,) origin of frame 0 in the world
    tool_rotation : (3, 3) orientation of the tool frame in the last link's frame
    """

    name: str
    links: tuple[Link, ...]
    gravity_m_per_s2: tuple[float, float, float] = DEFAULT_GRAVITY_M_PER_S2
    tool_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    structure: object = field(default=None, compare=False)
    base_rotation: tuple[tuple[float, float, float], ...] = IDENTITY3
    base_position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    tool_rotation: tuple[tuple[float, float, float], ...] = IDENTITY3

    def __post_init__(self) -> None:
        links = tuple(self.links)
        if not links:
            raise SpecError("arm.links must hold at least one link, got []")
        if not all(isinstance(l, Link) for l in links):
            raise SpecError(f"arm.links must be Link objects, got {[type(l).__name__ for l in links]!r}")
        names = [l.name for l in links]
        if len(set(names)) != len(names):
            raise SpecError(f"arm.links names must be unique, got {names!r}")
        object.__setattr__(self, "links", links)
        object.__setattr__(self, "gravity_m_per_s2", vector("arm.gravity_m_per_s2", self.gravity_m_per_s2, 3))
        object.__setattr__(self, "tool_offset_m", vector("arm.tool_offset_m", self.tool_offset_m, 3))
        object.__setattr__(self, "base_rotation", rotation("arm.base_rotation", self.base_rotation))
        object.__setattr__(self, "base_position_m", vector("arm.base_position_m", self.base_position_m, 3))
        object.__setattr__(self, "tool_rotation", rotation("arm.tool_rotation", self.tool_rotation))

    @property
    def n_joints(self) -> int:
        return len(self.links)

    @property
    def joint_limits_rad(self) -> np.ndarray:
        """(n, 2) array of [q_min, q_max]."""
        return np.array([[l.q_min_rad, l.q_max_rad] for l in self.links])

    @property
    def total_mass_kg(self) -> float:
        """Mass of the moving links (what the dynamics sees)."""
        return float(sum(l.inertial.mass_kg for l in self.links))

    @property
    def armature_kg_m2(self) -> np.ndarray:
        """(n,) rotor inertia reflected to each joint, ``J_m G^2``."""
        return np.array([l.drive.armature_kg_m2 for l in self.links])

    @property
    def base_transform(self) -> np.ndarray:
        """4x4 world-from-frame-0 transform."""
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = self.base_rotation, self.base_position_m
        return T

    @property
    def has_base_transform(self) -> bool:
        return self.base_rotation != IDENTITY3 or any(self.base_position_m)

    def parameters(self) -> np.ndarray:
        """The parameter vector of the compiled dynamics (layout: GLOBAL_PARAMS, LINK_PARAMS per link).

        The dynamics run in frame 0, so gravity enters rotated into it (``R_base^T g``); a
        fixed base's placement changes nothing else in the joint-space dynamics.
        """
        g = np.asarray(self.gravity_m_per_s2)
        if self.base_rotation != IDENTITY3:
            g = np.asarray(self.base_rotation).T @ g
        rows = [g, np.asarray(self.tool_offset_m)]
        rows += [np.concatenate([l.dh_vector(), l.inertial.as_vector(), [l.drive.armature_kg_m2]]) for l in self.links]
        return np.concatenate(rows)

    def dynamics(self, *, compiled: bool | None = None) -> ArmDynamics:
        """Compiled dynamics bound to this arm (see :class:`mixopt.model.dynamics.ArmDynamics`)."""
        from ..model import ArmDynamics

        return ArmDynamics(self, compiled=compiled)

    def to_urdf(self, path: str | Path | None = None) -> str:
        """Write (and return) a URDF of this arm; see :func:`mixopt.spec.urdf.arm_to_urdf`."""
        from .urdf import arm_to_urdf

        return arm_to_urdf(self, path)

    def replace(self, **changes: Any) -> ArmSpec:
        return replace(self, **changes)


def dh_link(name: str, *, a_m: float = 0.0, alpha_deg: float = 0.0, d_m: float = 0.0, theta_offset_deg: float = 0.0,
            q_min_deg: float = -180.0, q_max_deg: float = 180.0, inertial: Inertial, drive: Drive | None = None) -> Link:
    """Build a :class:`Link` from degrees (the unit configs use)."""
    rad = math.radians
    lo, hi = finite(f"{name}.q_min_deg", q_min_deg), finite(f"{name}.q_max_deg", q_max_deg)
    if lo >= hi:
        raise SpecError(f"{name}.q_min_deg must be < q_max_deg (did you swap the limits?), got {q_min_deg!r} >= "
                        f"{q_max_deg!r}")
    return Link(name, a_m, rad(finite(f"{name}.alpha_deg", alpha_deg)), d_m,
                rad(finite(f"{name}.theta_offset_deg", theta_offset_deg)),
                rad(finite(f"{name}.q_min_deg", q_min_deg)), rad(finite(f"{name}.q_max_deg", q_max_deg)), inertial,
                Drive(label=f"{name}.drive") if drive is None else drive)
