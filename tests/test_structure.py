"""Structural formulas against textbook hand calculations."""

import math

import casadi as ca
import numpy as np
import pytest

from mixopt.evaluation import structure as st
from mixopt.spec import default_catalogue
from mixopt.spec.mixing_arm import Tube, TubeSection

STEEL = default_catalogue()["Q345"]


def _num(x):
    return np.array(ca.evalf(x), dtype=float)


@pytest.mark.parametrize("D,t,L", [(0.2, 0.01, 1.3), (0.11, 0.004, 0.82), (0.245, 0.02, 1.46)])
def test_tube_mass_and_section_against_hand_formulas(D, t, L):
    d = D - 2 * t
    tube = Tube(L, TubeSection(D, t), STEEL)
    area = math.pi / 4 * (D**2 - d**2)
    second = math.pi / 64 * (D**4 - d**4)
    assert tube.section.area_m2 == pytest.approx(area, rel=1e-14)
    assert tube.section.second_moment_m4 == pytest.approx(second, rel=1e-14)
    assert tube.section.polar_moment_m4 == pytest.approx(math.pi / 32 * (D**4 - d**4), rel=1e-14)
    assert tube.mass_kg == pytest.approx(7837 * area * L, rel=1e-14)
    A, I, J, ro, ri = st.section(D, t)
    assert (A, I, J, ro) == pytest.approx((area, second, 2 * second, D / 2), rel=1e-14)


@pytest.mark.parametrize("direction", [np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])])
def test_single_tube_tip_stiffness_is_3EI_over_L3_plus_shear(direction):
    D, t, L = 0.2, 0.01, 1.2
    A, I, J, ro, _ = st.section(D, t)
    E, G, k = STEEL.youngs_modulus_pa, STEEL.shear_modulus_pa, 0.5
    C = _num(st.segment_compliance(ca.DM([0, 0, 0]), ca.DM([L, 0, 0]), ca.DM([L, 0, 0]), E, G, A, I, J, k))
    expected = 1 / (L**3 / (3 * E * I) + L / (k * G * A))
    assert 1 / (direction @ C @ direction) == pytest.approx(expected, rel=1e-12)
    assert st.cantilever_tip_stiffness(L, E, G, I, A, k) == pytest.approx(expected, rel=1e-14)
    # axial: EA / L
    assert 1 / C[0, 0] == pytest.approx(E * A / L, rel=1e-12)


def test_tip_load_off_the_axis_adds_torsion():
    """A transverse load at a lever arm b beyond the tube end: bending at the end plus torsion b^2 L / GJ."""
    D, t, L, b = 0.2, 0.01, 1.0, 0.5
    A, I, J, ro, _ = st.section(D, t)
    E, G, k = STEEL.youngs_modulus_pa, STEEL.shear_modulus_pa, 0.5
    C = _num(st.segment_compliance(ca.DM([0, 0, 0]), ca.DM([L, 0, 0]), ca.DM([L, b, 0]), E, G, A, I, J, k))
    expected = L**3 / (3 * E * I) + L / (k * G * A) + b**2 * L / (G * J)
    assert C[2, 2] == pytest.approx(expected, rel=1e-12)


def test_cantilever_root_stress_is_Mc_over_I():
    D, t = 0.2, 0.01
    A, I, J, ro, _ = st.section(D, t)
    M = 5000.0
    s = _num(st.von_mises_root(ca.DM([0, 0, 0]), ca.DM([0, M, 0]), ca.DM([1, 0, 0]), A, I, J, ro)).item()
    assert s == pytest.approx(M * ro / I, rel=1e-8)  # eps = 1e-9 regularises the norms
    # pure torsion: sqrt(3) T r / J
    s = _num(st.von_mises_root(ca.DM([0, 0, 0]), ca.DM([M, 0, 0]), ca.DM([1, 0, 0]), A, I, J, ro)).item()
    assert s == pytest.approx(math.sqrt(3) * M * ro / J, rel=1e-8)  # eps = 1e-9 regularises the norms
    # axial force only: N / A
    s = _num(st.von_mises_root(ca.DM([1e5, 0, 0]), ca.DM([0, 0, 0]), ca.DM([1, 0, 0]), A, I, J, ro)).item()
    assert s == pytest.approx(1e5 / A, rel=1e-8)  # eps = 1e-9 regularises the norms


def test_lumping_by_parallel_axis():
    m1, m2 = 2.0, 3.0
    c1, c2 = ca.DM([0, 0, 0]), ca.DM([1, 0, 0])
    m, c, inertia = st.lump([(m1, c1, ca.DM.zeros(3, 3)), (m2, c2, ca.DM.zeros(3, 3))])
    assert float(m) == 5
    assert _num(c).ravel() == pytest.approx([0.6, 0, 0])
    # two point masses on x: I_yy = I_zz = m1 m2 / (m1 + m2) d^2
    assert _num(inertia)[1, 1] == pytest.approx(6 / 5)
    assert _num(inertia)[0, 0] == pytest.approx(0)
