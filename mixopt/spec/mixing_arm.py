"""The concrete-mixing arm: hollow circular tubes, joint actuators and a mixing head.

Layout (standard D-H, see :mod:`mixopt.spec.arm`):

* joint 1, *slew*, about the vertical base axis; link 1 is the turret, a vertical tube of
  height ``d_1`` (``alpha_1 = +90 deg`` turns the next axes horizontal);
* joints 2..n, *pitch* joints about parallel horizontal axes; link ``i`` is arm segment
  ``i - 1``, a tube of length ``a_i`` lying along ``x_i`` from ``-a_i`` to 0;
* the actuator of joint ``j`` is lumped on the link before it (its housing and gearbox sit
  there), at the joint axis, as a solid sphere of an effective density (documented below);
  the slew actuator sits on the fixed base and adds mass but no dynamics;
* the mixing head is a solid sphere at the tool point of the last link.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .arm import ArmSpec, Drive, Inertial, Link
from .checks import SpecError, finite, non_negative, positive, vector
from .constants import DEFAULT_GRAVITY_M_PER_S2
from .materials import Catalogue, Material, default_catalogue

#: Default effective density of a joint actuator (motor + gearbox + housing), kg/m^3, used only
#: to give its lumped mass a plausible rotational inertia (a sphere). Gear motors are roughly
#: half cast iron / steel and half air and copper, hence about 40 % of steel. An arm file sets
#: its own with ``actuator_density_kg_per_m3`` (:attr:`MixingArmSpec.actuator_density_kg_per_m3`).
ACTUATOR_DENSITY_KG_PER_M3 = 3000.0


@dataclass(frozen=True, slots=True)
class TubeSection:
    """Hollow circular section. Units in names (m); the derived properties are exact formulas."""

    outer_diameter_m: float
    wall_thickness_m: float
    label: str = "section"

    def __post_init__(self) -> None:
        d = positive(f"{self.label}.outer_diameter", self.outer_diameter_m)
        t = positive(f"{self.label}.wall_thickness", self.wall_thickness_m)
        if t >= d / 2:
            raise SpecError(
                f"{self.label}.wall_thickness must be < the outer radius {d / 2!r} m, got {t!r} m"
            )
        object.__setattr__(self, "outer_diameter_m", d)
        object.__setattr__(self, "wall_thickness_m", t)

    @property
    def outer_radius_m(self) -> float:
        return self.outer_diameter_m / 2

    @property
    def inner_radius_m(self) -> float:
        return self.outer_diameter_m / 2 - self.wall_thickness_m

    @property
    def area_m2(self) -> float:
        """A = pi (ro^2 - ri^2)."""
        return math.pi * (self.outer_radius_m**2 - self.inner_radius_m**2)

    @property
    def second_moment_m4(self) -> float:
        """I = pi (ro^4 - ri^4) / 4 about a diameter (I_y = I_z)."""
        return math.pi * (self.outer_radius_m**4 - self.inner_radius_m**4) / 4

    @property
    def polar_moment_m4(self) -> float:
        """J = 2 I (torsion constant of a circular tube)."""
        return 2 * self.second_moment_m4

    @property
    def section_modulus_m3(self) -> float:
        """W = I / ro (bending); torsion uses 2 W."""
        return self.second_moment_m4 / self.outer_radius_m


@dataclass(frozen=True, slots=True)
class Tube:
    """A straight prismatic tube of one material.

    ``line_mass_kg_per_m``: non-structural mass carried along the tube (a pump boom's
    concrete-filled delivery pipe, hoses, cables): it adds weight and inertia (distributed as
    the tube's own), no stiffness, strength or material cost.
    """

    length_m: float
    section: TubeSection
    material: Material
    label: str = "tube"
    line_mass_kg_per_m: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "length_m", positive(f"{self.label}.length", self.length_m))
        lm = finite(f"{self.label}.line_mass_kg_per_m", self.line_mass_kg_per_m)
        if lm < 0:
            raise SpecError(f"{self.label}.line_mass_kg_per_m must be >= 0, got {self.line_mass_kg_per_m!r}")
        object.__setattr__(self, "line_mass_kg_per_m", lm)

    @property
    def line_mass_kg(self) -> float:
        return self.line_mass_kg_per_m * self.length_m

    @property
    def mass_kg(self) -> float:
        return self.material.density_kg_per_m3 * self.section.area_m2 * self.length_m

    def inertia_about_com(self, axis: int) -> np.ndarray:
        """3x3 inertia about the COM with the tube's axis along coordinate ``axis`` (0, 1, 2)."""
        m, ro, ri, length = self.mass_kg, self.section.outer_radius_m, self.section.inner_radius_m, self.length_m
        axial = m * (ro**2 + ri**2) / 2
        transverse = m * (3 * (ro**2 + ri**2) + length**2) / 12
        diag = np.full(3, transverse)
        diag[axis] = axial
        return np.diag(diag)


@dataclass(frozen=True, slots=True)
class ArmJoint:
    """A joint: range of motion, the lumped actuator (mass) and its joint-side friction.

    The friction torque ``b qd + tau_c sign(qd)`` is supplied by the drive on top of the link
    torques: it enters the energy model (never the sizing: a drive's rating covers its own
    losses).
    """

    name: str
    q_min_rad: float
    q_max_rad: float
    actuator_mass_kg: float
    theta_offset_rad: float = 0.0
    viscous_friction_nm_s_per_rad: float = 0.0
    coulomb_friction_nm: float = 0.0

    def __post_init__(self) -> None:
        for f in ("q_min_rad", "q_max_rad", "theta_offset_rad"):
            object.__setattr__(self, f, finite(f"{self.name}.{f}", getattr(self, f)))
        if self.q_min_rad >= self.q_max_rad:
            raise SpecError(
                f"{self.name}.q_min must be < q_max (did you swap the limits?), "
                f"got {self.q_min_rad!r} >= {self.q_max_rad!r}"
            )
        object.__setattr__(self, "actuator_mass_kg", positive(f"{self.name}.actuator_mass_kg", self.actuator_mass_kg))
        for f in ("viscous_friction_nm_s_per_rad", "coulomb_friction_nm"):
            object.__setattr__(self, f, non_negative(f"{self.name}.{f}", getattr(self, f)))


@dataclass(frozen=True, slots=True)
class MixingArmSpec:
    """Tube-level description of a slewing, articulated mixing arm.

    ``joints[0]`` is the slew; ``joints[k]`` (k >= 1) drives ``segments[k - 1]``.
    """

    name: str
    turret: Tube
    segments: tuple[Tube, ...]
    joints: tuple[ArmJoint, ...]
    head_mass_kg: float
    head_radius_m: float
    gravity_m_per_s2: tuple[float, float, float] = DEFAULT_GRAVITY_M_PER_S2
    catalogue: Catalogue = default_catalogue()
    #: angular range the slew sweeps in the mixing cycle (the paper's "joint angle" gene)
    working_range_rad: float = math.radians(100.0)
    #: the slew joint's D-H row besides the turret height ``d`` (and the slew joint's theta
    #: offset): ``a`` offsets the first pitch axis from the slew axis (a rigid bracket on the
    #: turret top), ``alpha`` turns it (``+90 deg``: horizontal pitch axes)
    turret_a_m: float = 0.0
    turret_alpha_rad: float = math.pi / 2
    #: effective density of the joint actuators (kg/m^3): their lumped masses are spheres of it
    actuator_density_kg_per_m3: float = ACTUATOR_DENSITY_KG_PER_M3

    def __post_init__(self) -> None:
        object.__setattr__(self, "segments", tuple(self.segments))
        object.__setattr__(self, "joints", tuple(self.joints))
        if not self.segments:
            raise SpecError("mixing arm needs at least one segment, got []")
        if len(self.joints) != len(self.segments) + 1:
            raise SpecError(
                f"mixing arm needs one joint per segment plus the slew: {len(self.segments)} segments "
                f"need {len(self.segments) + 1} joints, got {len(self.joints)}"
            )
        object.__setattr__(self, "head_mass_kg", positive("head.mass_kg", self.head_mass_kg))
        object.__setattr__(self, "head_radius_m", positive("head.radius", self.head_radius_m))
        object.__setattr__(self, "working_range_rad", positive("working_range", self.working_range_rad))
        object.__setattr__(self, "gravity_m_per_s2", vector("gravity_m_per_s2", self.gravity_m_per_s2, 3))
        for f in ("turret_a_m", "turret_alpha_rad"):
            object.__setattr__(self, f, finite(f"turret.{f}", getattr(self, f)))
        object.__setattr__(self, "actuator_density_kg_per_m3",
                           positive("actuator_density_kg_per_m3", self.actuator_density_kg_per_m3))

    @property
    def tubes(self) -> tuple[Tube, ...]:
        return (self.turret, *self.segments)

    @property
    def total_mass_kg(self) -> float:
        """Tubes (with what they carry) + all actuators (slew included) + head."""
        return (sum(t.mass_kg + t.line_mass_kg for t in self.tubes) + sum(j.actuator_mass_kg for j in self.joints)
                + self.head_mass_kg)

    def replace_segment(self, k: int, *, length_m: float | None = None, outer_diameter_m: float | None = None,
                        wall_thickness_m: float | None = None,
                        material: Material | None = None) -> MixingArmSpec:
        old = self.segments[k]
        sec = TubeSection(old.section.outer_diameter_m if outer_diameter_m is None else outer_diameter_m,
                          old.section.wall_thickness_m if wall_thickness_m is None else wall_thickness_m,
                          old.section.label)
        new = Tube(old.length_m if length_m is None else length_m, sec,
                   old.material if material is None else material, old.label, old.line_mass_kg_per_m)
        segs = list(self.segments)
        segs[k] = new
        return replace(self, segments=tuple(segs))

    def to_arm(self) -> ArmSpec:
        """The rigid-body :class:`~mixopt.spec.arm.ArmSpec` (D-H rows and lumped link inertias)."""
        n = len(self.joints)
        links = []
        for i in range(n):
            joint = self.joints[i]
            if i == 0:
                tube, a, alpha, d = self.turret, self.turret_a_m, self.turret_alpha_rad, self.turret.length_m
                parts = [_turret_inertial(tube, a, alpha)]
            else:
                tube, a, alpha, d = self.segments[i - 1], self.segments[i - 1].length_m, 0.0, 0.0
                parts = [(tube.mass_kg, np.array([-a / 2, 0.0, 0.0]), tube.inertia_about_com(axis=0))]
                if tube.line_mass_kg_per_m:  # carried along the tube, distributed as the tube (as the evaluation)
                    parts.append((tube.line_mass_kg, np.array([-a / 2, 0.0, 0.0]),
                                  tube.inertia_about_com(axis=0) * (tube.line_mass_kg / tube.mass_kg)))
            if i + 1 < n:  # actuator of the next joint sits at this link's distal end
                m_act = self.joints[i + 1].actuator_mass_kg
                parts.append((m_act, np.zeros(3), _sphere(m_act, _actuator_radius(m_act, self.actuator_density_kg_per_m3))))
            else:
                parts.append((self.head_mass_kg, np.zeros(3), _sphere(self.head_mass_kg, self.head_radius_m)))
            links.append(Link(joint.name, a, alpha, d, joint.theta_offset_rad, joint.q_min_rad, joint.q_max_rad,
                              Inertial.combine(parts, label=joint.name),
                              Drive(viscous_friction_nm_s_per_rad=joint.viscous_friction_nm_s_per_rad,
                                    coulomb_friction_nm=joint.coulomb_friction_nm, label=f"{joint.name}.drive")))
        return ArmSpec(self.name, tuple(links), self.gravity_m_per_s2, (0.0, 0.0, 0.0), structure=self)


def _turret_inertial(tube: Tube, a: float, alpha: float) -> tuple[float, np.ndarray, np.ndarray]:
    """The turret tube in frame 1 (as ``mixopt.evaluation.mechanics.tubes``): along the slew
    axis ``z_0 = Rx(alpha)^T z`` from its top ``(-a, 0, 0)`` (the bracket ``a`` is rigid)."""
    d = tube.length_m
    if a == 0.0 and alpha == math.pi / 2:  # y_1 is the slew axis; the turret spans y_1 in [-d, 0]
        return tube.mass_kg, np.array([0.0, -d / 2, 0.0]), tube.inertia_about_com(axis=1)
    e = np.array([0.0, math.sin(alpha), math.cos(alpha)])
    along_axis = tube.inertia_about_com(axis=0)  # axial first: rotate it onto e
    axial, transverse = along_axis[0, 0], along_axis[1, 1]
    ee = np.outer(e, e)
    return tube.mass_kg, np.array([-a, 0.0, 0.0]) - d / 2 * e, transverse * (np.eye(3) - ee) + axial * ee


def _actuator_radius(mass_kg: float, density_kg_per_m3: float) -> float:
    return float((3 * mass_kg / (4 * math.pi * density_kg_per_m3)) ** (1 / 3))


def _sphere(mass_kg: float, radius_m: float) -> np.ndarray:
    return np.eye(3) * (0.4 * mass_kg * radius_m**2)


def tube_from_mm(label: str, *, length_mm: float, outer_diameter_mm: float, wall_thickness_mm: float, material: str,
                 catalogue: Catalogue, line_mass_kg_per_m: float = 0.0) -> Tube:
    """Build a tube from config units (mm), naming the field on bad input."""
    length = positive(f"{label}.length_mm", length_mm) / 1e3
    d = positive(f"{label}.outer_diameter_mm", outer_diameter_mm) / 1e3
    t = positive(f"{label}.wall_thickness_mm", wall_thickness_mm) / 1e3
    if t >= d / 2:
        raise SpecError(
            f"{label}.wall_thickness_mm must be < the outer radius {d / 2 * 1e3!r} mm, got {wall_thickness_mm!r}"
        )
    try:
        mat = catalogue[material]
    except SpecError as e:
        raise SpecError(f"{label}.material: {e}") from None
    return Tube(length, TubeSection(d, t, label), mat, label, line_mass_kg_per_m)


__all__ = ["ACTUATOR_DENSITY_KG_PER_M3", "ArmJoint", "MixingArmSpec", "Tube", "TubeSection", "tube_from_mm"]
