"""Closed-form structural mechanics of hollow circular tubes (numpy or CasADi alike).

Every function takes plain floats, numpy arrays or CasADi SX and uses only arithmetic, so
the same formula serves the hand checks in the tests and the compiled evaluation graph.

References: Timoshenko & Gere, *Mechanics of Materials*; Roark's *Formulas for Stress and
Strain*, table 9 (thin-walled tube shear coefficient ~ 0.5); the unit-load (virtual work)
method for the compliance of a statically determinate serial frame.
"""

from __future__ import annotations

import math

import casadi as ca


def section(outer_diameter, wall_thickness):
    """Area, second moment I (about a diameter), polar J = 2I, outer radius of a tube."""
    ro = outer_diameter / 2
    ri = ro - wall_thickness
    area = math.pi * (ro**2 - ri**2)
    second = math.pi * (ro**4 - ri**4) / 4
    return area, second, 2 * second, ro, ri


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def segment_compliance(start, end, tool, E, G, area, second, polar, shear_coefficient):
    """3x3 translational compliance (m/N) at ``tool`` due to one straight tube from ``start``
    to ``end`` (3-vectors, same frame), clamped at ``start``, by the unit-load method.

    For a force F at the tool the internal moment at arc length s along the axis e is
    ``M(s) = (P - start - s e) x F``: torsion ``e . M`` (constant), bending the rest (linear
    in s); axial force ``e . F``, shear the rest. Integrating ``M_b^2 / EI + T^2 / GJ +
    N^2 / EA + V^2 / (k G A)`` over the length gives a quadratic form ``F^T C F``, exact for
    Euler-Bernoulli bending with Timoshenko shear. Works on CasADi SX (returns SX).
    """
    d = end - start
    length = ca.norm_2(d)
    e = d / length
    Pb = ca.SX.eye(3) - ca.mtimes(e, e.T)  # projector onto the section plane
    S0 = _skew(tool - start)  # M(s) = (S0 - s S1) F
    S1 = _skew(e)
    bend = (length * ca.mtimes([S0.T, Pb, S0])
            - length**2 / 2 * (ca.mtimes([S0.T, Pb, S1]) + ca.mtimes([S1.T, Pb, S0]))
            + length**3 / 3 * ca.mtimes([S1.T, Pb, S1])) / (E * second)
    t_row = ca.mtimes(e.T, S0)  # torsion = t_row F
    torsion = length * ca.mtimes(t_row.T, t_row) / (G * polar)
    axial = length * ca.mtimes(e, e.T) / (E * area)
    shear = length * Pb / (shear_coefficient * G * area)
    return bend + torsion + axial + shear


def cantilever_tip_stiffness(length, E, G, second, area, shear_coefficient):
    """Textbook tip stiffness of a clamped tube under a transverse tip load (N/m):
    1 / (L^3 / (3 E I) + L / (k G A))."""
    return 1.0 / (length**3 / (3 * E * second) + length / (shear_coefficient * G * area))


def von_mises_root(force, moment, axis, area, second, polar, outer_radius, eps=1e-9):
    """Conservative von Mises stress (Pa) at a tube section under force/moment (same frame).

    Bending and axial normal stresses are added at the outer fibre; torsional shear
    ``T r / J`` and the peak transverse shear of a thin tube ``2 V / A`` are added too
    (they peak at different points, so the sum is an upper bound); then
    ``sqrt(sigma^2 + 3 tau^2)``. ``eps`` (N^2, N^2 m^2) keeps the norms smooth at zero.
    """
    axial = ca.dot(force, axis)
    shear = ca.sqrt(ca.sumsqr(force - axial * axis) + eps)
    torsion = ca.dot(moment, axis)
    bending = ca.sqrt(ca.sumsqr(moment - torsion * axis) + eps)
    sigma = bending * outer_radius / second + ca.sqrt(axial**2 + eps) / area
    tau = ca.sqrt(torsion**2 + eps) * outer_radius / polar + 2 * shear / area
    return ca.sqrt(sigma**2 + 3 * tau**2)


def tube_inertia_about_com(mass, length, ro, ri, axis: int):
    """3x3 inertia of a tube about its COM, its axis along coordinate ``axis`` (SX or float)."""
    axial = mass * (ro**2 + ri**2) / 2
    transverse = mass * (3 * (ro**2 + ri**2) + length**2) / 12
    diag = [transverse, transverse, transverse]
    diag[axis] = axial
    return ca.diag(ca.vertcat(*diag))


def lump(parts):
    """Lump rigid parts ``(mass, com (3,), inertia about own COM (3x3))`` (SX): parallel axis."""
    m = sum(p[0] for p in parts)
    c = sum((p[0] * p[1] for p in parts), ca.SX.zeros(3)) / m
    inertia = ca.SX.zeros(3, 3)
    for mi, ci, ii in parts:
        r = ci - c
        inertia += ii + mi * (ca.dot(r, r) * ca.SX.eye(3) - ca.mtimes(r, r.T))
    return m, c, inertia


__all__ = ["cantilever_tip_stiffness", "lump", "section", "segment_compliance", "tube_inertia_about_com",
           "von_mises_root"]
