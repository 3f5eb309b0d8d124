"""Layer 1: materials, arm configs, tube sections, validation messages, URDF export."""

from __future__ import annotations

import math
import re
import textwrap
import tomllib
import xml.etree.ElementTree as ET
from importlib import resources

import numpy as np
import pytest
from conftest import random_arm

import mixopt
from mixopt.spec import (
    ArmSpec,
    Inertial,
    Link,
    SpecError,
    Tube,
    TubeSection,
    default_catalogue,
    dh_link,
    load_arm,
    load_catalogue,
    reference_mixing_arm,
)
from mixopt.spec.config import mixing_arm_from_dict
from mixopt.spec.mixing_arm import ACTUATOR_DENSITY_KG_PER_M3

# Hand formulas and the package evaluate the same closed forms: round-off only.
RTOL_FORMULA = 1e-13
# URDF numbers are written with 17 significant digits, so the exported transforms must
# reproduce the D-H chain to round-off.
ATOL_URDF = 1e-12

# ------------------------------------------------------------------ materials (Table 1)
TABLE_1 = {  # key: density kg/m^3, E GPa, yield MPa, Poisson
    "Q345": (7837, 213, 347, 0.27),
    "40Cr": (7913, 209, 613, 0.31),
    "Al6061": (2729, 73, 281, 0.35),
    "CFRP": (1637, 137, 811, 0.26),
}


def test_catalogue_holds_table_1_exactly():
    cat = default_catalogue()
    assert cat.keys == tuple(TABLE_1)  # the order defines the material gene index
    for i, (key, (rho, e, sy, nu)) in enumerate(TABLE_1.items()):
        mat = cat[key]
        assert (mat.density_kg_per_m3, mat.youngs_modulus_gpa, mat.yield_strength_mpa, mat.poisson_ratio) == \
            (rho, e, sy, nu)
        assert cat.index(key) == i and cat.by_index(i) is mat
        assert mat.youngs_modulus_pa == e * 1e9 and mat.yield_strength_pa == sy * 1e6
        assert mat.shear_modulus_pa == pytest.approx(e * 1e9 / (2 * (1 + nu)), rel=RTOL_FORMULA)
    assert load_catalogue() is cat


def test_custom_catalogue_from_toml(tmp_path):
    path = tmp_path / "mats.toml"
    path.write_text(textwrap.dedent("""
        [[material]]
        key = "Ti"
        name = "Ti-6Al-4V"
        density_kg_per_m3 = 4430
        youngs_modulus_gpa = 114
        yield_strength_mpa = 880
        poisson_ratio = 0.34
    """))
    cat = load_catalogue(path)
    assert cat.keys == ("Ti",) and cat["Ti"].density_kg_per_m3 == 4430


TI_ROW = dict(key='"Ti"', name='"Ti"', density_kg_per_m3="4430", youngs_modulus_gpa="114",
              yield_strength_mpa="880", poisson_ratio="0.34")


@pytest.mark.parametrize("changes, match", [
    (dict(poisson_ratio="0.5"), r"'Ti'\.poisson_ratio must be < 0\.5, got 0\.5"),
    (dict(density_kg_per_m3="-4430"), r"'Ti'\.density_kg_per_m3 must be > 0, got -4430"),
    (dict(youngs_modulus_gpa="nan"), r"'Ti'\.youngs_modulus_gpa must be finite, got nan"),
    (dict(colour='"grey"'), r"material\[0\] has unknown fields \['colour'\]"),
    (dict(yield_strength_mpa=None), r"material\[0\] lacks fields \['yield_strength_mpa'\]"),
])
def test_bad_catalogue_rows(tmp_path, changes, match):
    row = {k: v for k, v in (TI_ROW | changes).items() if v is not None}
    path = tmp_path / "bad.toml"
    path.write_text("[[material]]\n" + "".join(f"{k} = {v}\n" for k, v in row.items()))
    with pytest.raises(SpecError, match=match):
        load_catalogue(path)


def test_negative_density_and_duplicate_keys():
    from mixopt.spec import Catalogue, Material
    with pytest.raises(SpecError, match=r"'X'\.density_kg_per_m3 must be > 0, got -1"):
        Material("X", "x", -1, 1, 1, 0.3)
    m = Material("X", "x", 1, 1, 1, 0.3)
    with pytest.raises(SpecError, match=r"duplicates \['X'\]"):
        Catalogue((m, m))


def test_unknown_material_names_it():
    with pytest.raises(SpecError, match=r"unknown material 'Unobtainium'.*Q345"):
        default_catalogue()["Unobtainium"]


# ------------------------------------------------------------------ tube sections
@pytest.mark.parametrize("D, t", [(0.21, 0.010), (0.15, 0.008), (0.30, 0.012), (0.05, 0.0249)])
def test_tube_section_against_hand_formulas(D, t):
    sec = TubeSection(D, t)
    d = D - 2 * t
    A = math.pi / 4 * (D**2 - d**2)
    I = math.pi * (D**4 - d**4) / 64
    assert sec.inner_radius_m == pytest.approx(d / 2, rel=RTOL_FORMULA)
    assert sec.area_m2 == pytest.approx(A, rel=RTOL_FORMULA)
    # thin-wall check of the area formula itself: A ~ pi D_mean t
    assert sec.area_m2 == pytest.approx(math.pi * (D - t) * t, rel=RTOL_FORMULA)
    assert sec.second_moment_m4 == pytest.approx(I, rel=RTOL_FORMULA)
    assert sec.polar_moment_m4 == pytest.approx(2 * I, rel=RTOL_FORMULA)
    assert sec.section_modulus_m3 == pytest.approx(I / (D / 2), rel=RTOL_FORMULA)


@pytest.mark.parametrize("key", list(TABLE_1))
def test_tube_mass_and_inertia(key):
    mat = default_catalogue()[key]
    D, t, L = 0.18, 0.009, 1.15
    tube = Tube(L, TubeSection(D, t), mat)
    ro, ri = D / 2, D / 2 - t
    m = TABLE_1[key][0] * math.pi * (ro**2 - ri**2) * L
    assert tube.mass_kg == pytest.approx(m, rel=RTOL_FORMULA)
    for axis in range(3):
        inertia = tube.inertia_about_com(axis)
        expected = np.full(3, m * (3 * (ro**2 + ri**2) + L**2) / 12)  # hollow cylinder, transverse
        expected[axis] = m * (ro**2 + ri**2) / 2  # about its own axis
        np.testing.assert_allclose(inertia, np.diag(expected), rtol=RTOL_FORMULA)


# ------------------------------------------------------------------ D-H arm configs
DH_TOML = """
name = "test 3R"
gravity_m_per_s2 = [0.0, -9.81, 0.0]
tool_offset_m = [0.1, 0.0, 0.05]

[[link]]
name = "slew"
a_m = 0.0
alpha_deg = 90.0
d_m = 0.9
theta_offset_deg = 15.0
q_min_deg = -170.0
q_max_deg = 170.0
mass_kg = 40.0
com_m = [0.0, -0.45, 0.0]
inertia_kg_m2 = [[2.0, 0.1, 0.0], [0.1, 1.5, 0.0], [0.0, 0.0, 2.5]]

[[link]]
name = "boom"
a_m = 1.3
alpha_deg = 0.0
mass_kg = 25.0
com_m = [-0.65, 0.0, 0.0]
inertia_kg_m2 = {ixx = 0.2, iyy = 3.6, izz = 3.6, ixz = 0.01}

[[link]]
name = "stick"
a_m = 1.15
q_min_deg = -150
q_max_deg = 0
mass_kg = 15.0
com_m = [-0.5, 0.01, 0.0]
inertia_kg_m2 = [[0.1, 0, 0], [0, 1.7, 0], [0, 0, 1.7]]
"""


def _dh_file(tmp_path, text=DH_TOML, name="arm.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_load_dh_arm_from_toml(tmp_path):
    arm = load_arm(_dh_file(tmp_path))
    assert arm.name == "test 3R" and arm.n_joints == 3
    assert arm.gravity_m_per_s2 == (0.0, -9.81, 0.0) and arm.tool_offset_m == (0.1, 0.0, 0.05)
    slew, boom, stick = arm.links
    assert (slew.a_m, slew.d_m) == (0.0, 0.9)
    assert slew.alpha_rad == pytest.approx(math.pi / 2, abs=1e-15)
    assert slew.theta_offset_rad == pytest.approx(math.radians(15.0), abs=1e-15)
    assert (slew.q_min_rad, slew.q_max_rad) == pytest.approx((math.radians(-170), math.radians(170)), abs=1e-15)
    assert slew.inertial.inertia_kg_m2 == ((2.0, 0.1, 0.0), (0.1, 1.5, 0.0), (0.0, 0.0, 2.5))
    # named keys, products not given are zero
    assert boom.inertial.inertia_kg_m2 == ((0.2, 0.0, 0.01), (0.0, 3.6, 0.0), (0.01, 0.0, 3.6))
    # defaults: d = 0, alpha = 0, offset = 0, limits +-180 deg
    assert (boom.d_m, boom.alpha_rad, boom.theta_offset_rad) == (0.0, 0.0, 0.0)
    assert (boom.q_min_rad, boom.q_max_rad) == pytest.approx((-math.pi, math.pi), abs=1e-15)
    assert arm.joint_limits_rad[2] == pytest.approx(np.radians([-150, 0]), abs=1e-15)
    assert arm.total_mass_kg == 80.0
    # the same arm built in code
    inertia_boom = ((0.2, 0.0, 0.01), (0.0, 3.6, 0.0), (0.01, 0.0, 3.6))
    built = ArmSpec("test 3R", (
        dh_link("slew", alpha_deg=90.0, d_m=0.9, theta_offset_deg=15.0, q_min_deg=-170, q_max_deg=170,
                inertial=Inertial(40.0, (0, -0.45, 0), ((2.0, 0.1, 0), (0.1, 1.5, 0), (0, 0, 2.5)), "slew")),
        dh_link("boom", a_m=1.3, inertial=Inertial(25.0, (-0.65, 0, 0), inertia_boom, "boom")),
        dh_link("stick", a_m=1.15, q_min_deg=-150, q_max_deg=0,
                inertial=Inertial(15.0, (-0.5, 0.01, 0), np.diag([0.1, 1.7, 1.7]), "stick")),
    ), (0, -9.81, 0), (0.1, 0, 0.05))
    assert arm == built
    np.testing.assert_array_equal(arm.parameters(), built.parameters())


def test_dh_arm_defaults(tmp_path):
    text = "[[link]]\nmass_kg = 1.0\ncom_m = [0, 0, 0]\ninertia_kg_m2 = [1, 1, 1, 0, 0, 0]\n"
    arm = load_arm(_dh_file(tmp_path, text, name="minimal_arm.toml"))
    assert arm.name == "minimal_arm"  # from the file name
    assert arm.gravity_m_per_s2 == (0.0, 0.0, -9.81) and arm.tool_offset_m == (0.0, 0.0, 0.0)
    assert arm.links[0].name == "link[0]"


def test_shipped_reference_arm():
    """The shipped baseline, checked against hand formulas on the numbers of its own TOML
    (so the test follows recalibrations of the data but not changes of the model)."""
    res = resources.files("mixopt.spec.data").joinpath("reference_arm.toml")
    data = tomllib.loads(res.read_text())
    arm = mixopt.reference_arm()
    spec = reference_mixing_arm()
    assert arm.structure is spec
    joints, segments, turret, head = data["joint"], data["segment"], data["turret"], data["head"]
    assert arm.n_joints == len(joints) == len(segments) + 1
    assert [l.name for l in arm.links] == [j["name"] for j in joints]
    # loading the shipped file by path gives the same arm
    with resources.as_file(res) as path:
        assert load_arm(path) == arm
    # geometry: slew turret (alpha = 90 deg, d = height), then pitch segments along x
    assert arm.links[0].alpha_rad == pytest.approx(math.pi / 2, abs=1e-15)
    assert arm.links[0].d_m == pytest.approx(turret["height_mm"] / 1e3, rel=RTOL_FORMULA)
    assert [l.a_m for l in arm.links] == pytest.approx([0.0] + [s["length_mm"] / 1e3 for s in segments])
    assert all(l.alpha_rad == 0.0 and l.d_m == 0.0 for l in arm.links[1:])
    np.testing.assert_allclose(arm.joint_limits_rad, np.radians([[j["q_min_deg"], j["q_max_deg"]] for j in joints]))
    assert arm.gravity_m_per_s2 == tuple(data.get("gravity_m_per_s2", (0.0, 0.0, -9.81)))

    def tube_mass(row, length_key):
        rho = TABLE_1[row["material"]][0]
        D, t, L = row["outer_diameter_mm"] / 1e3, row["wall_thickness_mm"] / 1e3, row[length_key] / 1e3
        return rho * math.pi / 4 * (D**2 - (D - 2 * t) ** 2) * L

    tubes = [tube_mass(turret, "height_mm")] + [tube_mass(s, "length_mm") for s in segments]
    # lumped at each link's distal end: the next joint's actuator, or the head on the last link
    lumped = [j["actuator_mass_kg"] for j in joints[1:]] + [head["mass_kg"]]
    for link, mt, extra in zip(arm.links, tubes, lumped):
        assert link.inertial.mass_kg == pytest.approx(mt + extra, rel=RTOL_FORMULA)
    # COMs: segment tube centred at x = -a/2, turret tube at y_1 = -d/2 (y_1 is the base
    # vertical), lumped masses at the frame origin
    for link, mt, extra in zip(arm.links[1:], tubes[1:], lumped[1:]):
        assert link.inertial.com_m == pytest.approx((-link.a_m / 2 * mt / (mt + extra), 0, 0), abs=1e-15)
    d1 = arm.links[0].d_m
    assert arm.links[0].inertial.com_m == pytest.approx((0, -d1 / 2 * tubes[0] / (tubes[0] + lumped[0]), 0),
                                                         abs=1e-15)
    total = sum(tubes) + sum(j["actuator_mass_kg"] for j in joints) + head["mass_kg"]
    assert spec.total_mass_kg == pytest.approx(total, rel=RTOL_FORMULA)
    # the slew drive sits on the fixed base: not part of the moving links
    assert arm.total_mass_kg == pytest.approx(total - joints[0]["actuator_mass_kg"], rel=RTOL_FORMULA)


def test_lumped_link_inertia_parallel_axis():
    """Link 2 of the reference arm: tube about its centre plus a sphere at the joint, moved to
    the combined COM by the parallel-axis theorem (about z, the pitch axis)."""
    from mixopt.spec.mixing_arm import ACTUATOR_DENSITY_KG_PER_M3

    spec = reference_mixing_arm()
    link = spec.to_arm().links[1]
    tube, m_act = spec.segments[0], spec.joints[2].actuator_mass_kg
    mt, L = tube.mass_kg, tube.length_m
    ro, ri = tube.section.outer_radius_m, tube.section.inner_radius_m
    r_act = (3 * m_act / (4 * math.pi * ACTUATOR_DENSITY_KG_PER_M3)) ** (1 / 3)
    c = -L / 2 * mt / (mt + m_act)
    izz = (mt * (3 * (ro**2 + ri**2) + L**2) / 12 + mt * (-L / 2 - c) ** 2
           + 0.4 * m_act * r_act**2 + m_act * c**2)
    ixx = mt * (ro**2 + ri**2) / 2 + 0.4 * m_act * r_act**2
    inertia = np.array(link.inertial.inertia_kg_m2)
    assert inertia[2, 2] == pytest.approx(izz, rel=RTOL_FORMULA)
    assert inertia[1, 1] == pytest.approx(izz, rel=RTOL_FORMULA)
    assert inertia[0, 0] == pytest.approx(ixx, rel=RTOL_FORMULA)
    assert np.abs(inertia - np.diag(np.diag(inertia))).max() < 1e-12 * izz


MIXING_TOML = """
kind = "mixing_arm"
name = "small mixer"
{extra}
[turret]
height_mm = 800
outer_diameter_mm = 250
wall_thickness_mm = 10
material = "{turret_material}"

[head]
mass_kg = 40
radius_mm = 200

[[joint]]
name = "slew"
q_min_deg = -170
q_max_deg = 170
actuator_mass_kg = 100

[[joint]]
name = "shoulder"
q_min_deg = {q_min}
q_max_deg = {q_max}
actuator_mass_kg = 80

[[segment]]
name = "boom"
length_mm = {length}
outer_diameter_mm = {diameter}
wall_thickness_mm = {wall}
material = "Q345"
"""
MIXING_DEFAULTS = dict(extra="", turret_material="Al6061", q_min=-20, q_max=80, length=1300, diameter=210, wall=10)


def _mixing_file(tmp_path, **changes):
    path = tmp_path / "mixer.toml"
    path.write_text(MIXING_TOML.format(**(MIXING_DEFAULTS | changes)))
    return path


def test_load_mixing_arm_toml(tmp_path):
    arm = load_arm(_mixing_file(tmp_path))
    assert arm.n_joints == 2 and arm.name == "small mixer"
    turret = arm.structure.turret
    assert turret.material.key == "Al6061" and turret.length_m == 0.8
    assert turret.section.outer_diameter_m == 0.25 and turret.section.wall_thickness_m == 0.01


def test_mixing_arm_with_own_catalogue(tmp_path):
    (tmp_path / "mats.toml").write_text('[[material]]\nkey = "Q345"\nname = "heavy steel"\ndensity_kg_per_m3 = 10000\n'
                                        'youngs_modulus_gpa = 200\nyield_strength_mpa = 300\npoisson_ratio = 0.3\n')
    arm = load_arm(_mixing_file(tmp_path, extra='materials = "mats.toml"', turret_material="Q345"))
    assert arm.structure.segments[0].material.density_kg_per_m3 == 10000


# ------------------------------------------------------------------ validation messages
BOX = np.diag([1.0, 1.2, 1.5])


@pytest.mark.parametrize("changes, match", [
    (dict(turret_material="Unobtainium"), r"turret\.material: unknown material 'Unobtainium'"),
    (dict(length=-1300), r"boom\.length_mm must be > 0, got -1300"),
    (dict(diameter=-210), r"boom\.outer_diameter_mm must be > 0, got -210"),
    (dict(wall=105), r"boom\.wall_thickness_mm must be < the outer radius 105\.0 mm, got 105"),
    (dict(wall=150), r"boom\.wall_thickness_mm .*got 150"),
    (dict(length="nan"), r"boom\.length_mm must be finite, got nan"),
    (dict(extra="colour = 'red'"), r"unknown fields \['colour'\]"),
])
def test_bad_mixing_arm_config(tmp_path, changes, match):
    with pytest.raises(SpecError, match=match):
        load_arm(_mixing_file(tmp_path, **changes))


def test_swapped_joint_limits_in_mixing_config(tmp_path):
    with pytest.raises(SpecError, match=r"shoulder\.q_min.*< q_max.*swap"):
        load_arm(_mixing_file(tmp_path, q_min=80, q_max=-20))


@pytest.mark.parametrize("make, match", [
    (lambda: TubeSection(-0.2, 0.01), r"section\.outer_diameter must be > 0, got -0\.2"),
    (lambda: TubeSection(0.2, -0.01), r"section\.wall_thickness must be > 0, got -0\.01"),
    (lambda: TubeSection(0.2, 0.1), r"wall_thickness must be < the outer radius 0\.1 m, got 0\.1 m"),
    (lambda: TubeSection(0.2, 0.12, "boom"), r"boom\.wall_thickness .*got 0\.12 m"),
    (lambda: Tube(-1.0, TubeSection(0.2, 0.01), default_catalogue()["Q345"], "boom"),
     r"boom\.length must be > 0, got -1\.0"),
    (lambda: Inertial(float("nan"), (0, 0, 0), BOX, "arm2"), r"arm2\.mass_kg must be finite, got nan"),
    (lambda: Inertial(-2.0, (0, 0, 0), BOX, "arm2"), r"arm2\.mass_kg must be >= 0, got -2\.0"),
    (lambda: Inertial(2.0, (0, float("inf"), 0), BOX, "arm2"), r"arm2\.com_m\[1\] must be finite, got inf"),
    (lambda: Inertial(2.0, (0, 0), BOX, "arm2"), r"arm2\.com_m must have shape \(3,\)"),
    (lambda: Inertial(2.0, (0, 0, 0), np.diag([1.0, 1.0, -0.5]), "arm2"),
     r"arm2\.inertia_kg_m2 must be positive semi-definite .*-0\.5"),
    (lambda: Inertial(0.0, (0, 0, 0), BOX, "arm2"), r"arm2\.inertia_kg_m2 must be zero for a massless link"),
    (lambda: Inertial(2.0, (0, 0, 0), {"ixx": 1, "iyy": 1}, "arm2"), r"arm2\.inertia_kg_m2 .*missing \['izz'\]"),
    (lambda: Inertial(2.0, (0, 0, 0), {"ixx": 1, "iyy": 1, "izz": 1, "Iyz": 0.1}, "arm2"),
     r"arm2\.inertia_kg_m2 .*unknown \['Iyz'\]"),
    (lambda: Inertial(2.0, (0, 0, 0), [1, 1, 1, 0.1, 0, 0], "arm2"),
     r"arm2\.inertia_kg_m2: a flat 6-vector with products of inertia is ambiguous .*Ixy, Iyz, Ixz"),
    (lambda: Inertial(2.0, (0, 0, 0), [[1, 0.5, 0], [0.4, 1, 0], [0, 0, 1]], "arm2"),
     r"arm2\.inertia_kg_m2 must be symmetric, got .*0\.4"),
    (lambda: Inertial(2.0, (0, 0, 0), np.diag([1.0, 1.0, 3.0]), "arm2"),
     r"arm2\.inertia_kg_m2 breaks the triangle inequality .*3\.0"),
    (lambda: Inertial(2.0, (0, 0, 0), [1, 2, 3, 0], "arm2"), r"arm2\.inertia_kg_m2 must be a 3x3 matrix"),
    (lambda: Link("elbow", 1, 0, 0, 0, 1.0, -1.0, Inertial(1, (0, 0, 0), BOX)),
     r"elbow\.q_min_rad must be < q_max_rad .*got 1\.0 >= -1\.0"),
    (lambda: dh_link("elbow", alpha_deg=float("nan"), inertial=Inertial(1, (0, 0, 0), BOX)),
     r"elbow\.alpha_deg must be finite, got nan"),
    (lambda: ArmSpec("a", (), (0, 0, -9.81)), r"arm\.links must hold at least one link"),
    (lambda: ArmSpec("a", (dh_link("x", inertial=Inertial(1, (0, 0, 0), BOX)),) * 2),
     r"arm\.links names must be unique, got \['x', 'x'\]"),
    (lambda: ArmSpec("a", (dh_link("x", inertial=Inertial(1, (0, 0, 0), BOX)),), (0, 0)),
     r"arm\.gravity_m_per_s2 must have shape \(3,\)"),
])
def test_bad_specs_raise_naming_field_and_value(make, match):
    with pytest.raises(SpecError, match=match):
        make()


def test_triangle_inequality_is_checked_on_principal_moments():
    """A rotated tensor whose diagonal satisfies the inequality but whose principal moments
    (1, 1, 3) break it: the check must use eigenvalues, not the diagonal."""
    u3 = np.ones(3) / math.sqrt(3)
    u1 = np.array([1.0, -1.0, 0.0]) / math.sqrt(2)
    R = np.column_stack([u1, np.cross(u3, u1), u3])
    bad = R @ np.diag([1.0, 1.0, 3.0]) @ R.T
    np.testing.assert_allclose(np.diag(bad), [5 / 3] * 3)  # 2 * 5/3 <= 5: the diagonal looks fine
    with pytest.raises(SpecError, match="triangle inequality"):
        Inertial(2.0, (0, 0, 0), bad)
    # the boundary case, a flat plate (1, 1, 2), is a rigid body and is accepted
    plate = Inertial(2.0, (0, 0, 0), R @ np.diag([1.0, 1.0, 2.0]) @ R.T)
    np.testing.assert_allclose(np.linalg.eigvalsh(np.array(plate.inertia_kg_m2)), [1, 1, 2])


def test_swapped_joint_limits_in_degrees_name_the_given_values():
    """dh_link takes degrees: the message must repeat the values the caller passed (the
    checks contract: 'names the field and repeats the offending value, so a user can find
    the bad line of a config file')."""
    with pytest.raises(SpecError, match=r"q_min.*< .*q_max") as err:
        dh_link("elbow", q_min_deg=90.0, q_max_deg=-90.0, inertial=Inertial(1, (0, 0, 0), BOX))
    assert re.search(r"\b90(\.0)?\b", str(err.value)), str(err.value)


@pytest.mark.parametrize("text, match", [
    (DH_TOML.replace('mass_kg = 25.0', 'mass_kg = 25.0\nmas = 2.0'), r"boom has unknown fields \['mas'\]"),
    (DH_TOML.replace('tool_offset_m', 'tool_m'), r"unknown fields \['tool_m'\]"),
    (DH_TOML.replace('mass_kg = 25.0', 'mass_kg = nan'), r"boom\.mass_kg must be finite, got nan"),
    (DH_TOML.replace('mass_kg = 25.0\n', ''), r"boom lacks required fields \['mass_kg'\]"),
    (DH_TOML.replace('{ixx = 0.2, iyy = 3.6, izz = 3.6, ixz = 0.01}', '[0.2, 0.2, 3.6, 0.0, 0.0, 0.0]'),
     r"boom\.inertia_kg_m2 breaks the triangle inequality"),
    (DH_TOML.replace('q_min_deg = -150', 'q_min_deg = 10'), r"stick\.q_min.*< .*q_max"),
    (DH_TOML.replace('a_m = 1.3', 'a_m = "long"'), r"boom\.a_m must be a number, got 'long'"),
    (DH_TOML.replace('name = "test 3R"', 'kind = "delta"'), r"kind must be one of \['dh', 'mixing_arm'\], got 'delta'"),
    (DH_TOML.replace('[[link]]\nname = "boom"', '[[link]\nname = "boom"'), r"not valid TOML"),
])
def test_bad_dh_config(tmp_path, text, match):
    with pytest.raises(SpecError, match=match):
        load_arm(_dh_file(tmp_path, text))


@pytest.fixture(scope="module")
def ref_dyn():
    return mixopt.reference_arm().dynamics()


@pytest.mark.parametrize("call, match", [
    (lambda d: d.M(np.zeros(5)), r"q must have shape \(4,\) or \(4, N\), got shape \(5,\)"),
    (lambda d: d.M(np.zeros((3, 2))), r"q must have shape \(4,\) or \(4, N\), got shape \(3, 2\)"),
    (lambda d: d.M(np.zeros((4, 2, 1))), r"q must have shape .*got shape \(4, 2, 1\)"),
    (lambda d: d.inverse_dynamics(np.zeros(4), np.zeros(3), np.zeros(4)), r"qd must have shape .*\(3,\)"),
    (lambda d: d.inverse_dynamics(np.zeros(4), np.zeros(4), np.zeros(4), f_ext=np.zeros(4)),
     r"f_ext must have shape .*\(4,\)"),
    (lambda d: d.inverse_dynamics(np.zeros((4, 3)), np.zeros((4, 2)), np.zeros((4, 3))),
     r"same number of samples"),
    (lambda d: d.M([0.0, np.nan, 0.0, 0.0]), r"q must be finite, got .*nan.* at index \(1,\)"),
    (lambda d: d.inverse_dynamics(np.zeros(4), np.zeros(4), [0, 0, np.inf, 0]), r"qdd must be finite, got .*inf"),
    (lambda d: d.G(np.array([[0.0, 0.0], [0.0, 0.0], [0.0, np.nan], [0.0, 0.0]])),
     r"q must be finite, got .*nan.* at index \(2, 1\)"),
])
def test_bad_dynamics_inputs(ref_dyn, call, match):
    with pytest.raises(SpecError, match=match):
        call(ref_dyn)


def test_empty_batch(ref_dyn):
    """A batch of N = 0 samples: empty results of the documented shapes, or a SpecError,
    but not an internal numpy reshape error."""
    q = np.zeros((4, 0))
    try:
        M, G, T = ref_dyn.M(q), ref_dyn.G(q), ref_dyn.forward_kinematics(q)
    except SpecError:
        return
    assert M.shape == (0, 4, 4) and G.shape == (4, 0) and T.shape == (0, 4, 4)


# ------------------------------------------------------------------ URDF export
def _parse(text):
    root = ET.fromstring(text)
    assert root.tag == "robot"
    return root


def test_urdf_file_parses(tmp_path):
    arm = mixopt.reference_arm()
    path = tmp_path / "a.urdf"
    text = arm.to_urdf(path)
    assert path.read_text() == text
    root = ET.parse(path).getroot()
    joints = root.findall("joint")
    revolute = [j for j in joints if j.get("type") == "revolute"]
    assert len(revolute) == arm.n_joints
    assert [j.get("type") for j in joints] == ["revolute"] * arm.n_joints + ["fixed"]
    for j, link in zip(revolute, arm.links):
        assert j.find("axis").get("xyz") == "0 0 1"
        lim = j.find("limit")
        assert float(lim.get("lower")) == link.q_min_rad and float(lim.get("upper")) == link.q_max_rad
    links = root.findall("link")
    assert [l.get("name") for l in links][0] == "base" and links[-1].get("name") == "tool"
    assert len(links) == arm.n_joints + 2
    masses = [float(l.find("inertial/mass").get("value")) for l in links[1:-1]]
    assert masses == [l.inertial.mass_kg for l in arm.links]
    # the parent/child chain is a single path base -> ... -> tool
    chain = [(j.find("parent").get("link"), j.find("child").get("link")) for j in joints]
    assert chain[0][0] == "base" and chain[-1][1] == "tool"
    assert all(a[1] == b[0] for a, b in zip(chain, chain[1:]))


def _rpy_matrix(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                              math.sin(yaw))
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return Rz @ Ry @ Rx


def _urdf_tool_pose(text, q):
    """Base-to-tool transform from the URDF joint origins (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    T = np.eye(4)
    k = 0
    for joint in _parse(text).findall("joint"):
        origin = joint.find("origin")
        A = np.eye(4)
        A[:3, :3] = _rpy_matrix(*map(float, origin.get("rpy").split()))
        A[:3, 3] = list(map(float, origin.get("xyz").split()))
        T = T @ A
        if joint.get("type") == "revolute":
            c, s = math.cos(q[k]), math.sin(q[k])
            T = T @ np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
            k += 1
    return T


def _special_arm(alpha_deg, offsets_deg):
    box = np.diag([1.0, 1.2, 1.5])
    links = tuple(dh_link(f"j{i}", a_m=0.4, d_m=0.3, alpha_deg=alpha_deg, theta_offset_deg=off,
                          inertial=Inertial(5.0, (0.1, -0.2, 0.05), box, f"j{i}"))
                  for i, off in enumerate(offsets_deg))
    return ArmSpec("special", links, (0, 0, -9.81), (0.1, 0.2, 0.3))


URDF_ARMS = {
    **{f"random{n}": (lambda n=n: random_arm(np.random.default_rng([71, n]), n)) for n in (2, 4, 6)},
    "reference": mixopt.reference_arm,
    # Rx(90) Rz(90): pitch exactly -90 deg, the rpy gimbal-lock branch
    "gimbal lock": lambda: _special_arm(90.0, (0.0, 90.0, -90.0)),
    # a calibrated offset a hair off 90 deg: pitch within 1e-8 rad of the lock
    "near gimbal lock": lambda: _special_arm(90.0, (0.0, 90.0 + 6e-7, 0.0)),
}


@pytest.mark.parametrize("which", list(URDF_ARMS))
def test_urdf_origins_reproduce_forward_kinematics(which):
    arm = URDF_ARMS[which]()
    dyn = arm.dynamics()
    text = arm.to_urdf()
    rng = np.random.default_rng(72)
    for _ in range(3):
        q = rng.uniform(-math.pi, math.pi, arm.n_joints)
        np.testing.assert_allclose(_urdf_tool_pose(text, q), dyn.forward_kinematics(q), rtol=0, atol=ATOL_URDF)


def test_urdf_escapes_names():
    """Link names come from config files and may hold any character; the URDF must stay XML."""
    inertial = Inertial(2.0, (0, 0, 0), BOX)
    arm = ArmSpec('arm "A" & co', (dh_link("upper <arm> & wrist", a_m=1.0, inertial=inertial),
                                   dh_link('fore"arm', a_m=0.5, inertial=inertial)))
    root = _parse(arm.to_urdf())
    joints = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    assert len(joints) == 2
    names = [l.get("name") for l in root.findall("link")]
    assert len(set(names)) == len(names) == 4


def test_actuator_density_comes_from_the_arm_file(tmp_path):
    """The actuators' effective density is arm data: the default file states today's value, another
    value changes only the actuators' rotational inertia, and a bad one is refused by name."""
    text = resources.files("mixopt.spec.data").joinpath("reference_arm.toml").read_text()
    assert tomllib.loads(text)["actuator_density_kg_per_m3"] == ACTUATOR_DENSITY_KG_PER_M3
    base = reference_mixing_arm()
    dense = mixing_arm_from_dict(tomllib.loads(text.replace("actuator_density_kg_per_m3 = 3000",
                                                            "actuator_density_kg_per_m3 = 8000")), source="dense.toml")
    assert dense.actuator_density_kg_per_m3 == 8000.0
    a, b = base.to_arm(), dense.to_arm()
    for la, lb in zip(a.links[:-1], b.links[:-1]):  # every link carries the next joint's actuator
        assert la.inertial.mass_kg == lb.inertial.mass_kg
        np.testing.assert_array_equal(la.inertial.com_m, lb.inertial.com_m)
        # a denser sphere is smaller: less inertia about its centre, by (3000/8000)^(2/3) for its share
        assert np.trace(np.array(lb.inertial.inertia_kg_m2)) < np.trace(np.array(la.inertial.inertia_kg_m2))
    with pytest.raises(SpecError, match=r"bad.toml.*actuator_density_kg_per_m3.*-1"):
        mixing_arm_from_dict(tomllib.loads(text.replace("actuator_density_kg_per_m3 = 3000",
                                                        "actuator_density_kg_per_m3 = -1")), source="bad.toml")
