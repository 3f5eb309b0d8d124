"""Internal (root) wrenches of the rigid arm and the tube-root von Mises stress, in numpy.

The inward Newton-Euler pass of :mod:`mixopt.model.symbolic`, with the tube-root wrenches
kept, for the validation's finite-element and fatigue checks and the studies' as-built
stresses."""

from __future__ import annotations

from functools import cache
from typing import Any

import casadi as ca
import numpy as np

from ..evaluation import structure as st
from ..model import symbolic
from ..spec.arm import ArmSpec
from ..spec.mixing_arm import MixingArmSpec


@cache
def internal_wrench_function(n: int) -> ca.Function:
    """``(q, qd, qdd, w, p) -> (tau, f_root, m_root, f_inertia, m_inertia, com, origins)``.

    The inward Newton-Euler pass of :mod:`mixopt.model.symbolic` with the tool wrench ``w``
    (force; moment, base frame, exerted *on* the tool at the tool point) entering the recursion
    at the tip, as in the evaluation. ``f_root, m_root`` (3 x n, base frame): the wrench link
    ``i-1`` exerts on link ``i`` at its joint origin (the tube root); ``f_inertia, m_inertia``:
    ``m (a_c - g)`` and ``I wd + w x I w`` of each link (base frame; the structure feels their
    negatives at the COM); ``com`` (3 x n) and the joint origins (3 x (n+1)), base frame.
    """
    s = symbolic.symbols(n)
    ch = symbolic.chain(s.q, s.p, n)
    motion = symbolic.rnea_forward(ch, s.qd, s.qdd)
    Rn = ch.R[-1]
    f = -ca.mtimes(Rn.T, s.w[:3])
    m = -ca.mtimes(Rn.T, s.w[3:]) + ca.cross(ch.tool, f)
    tau: list[Any] = [None] * n  # SX entries, filled by the passes below
    fr, mr, fi, mi, com = list(tau), list(tau), list(tau), list(tau), list(tau)
    for i in reversed(range(n)):
        if i + 1 < n:
            R_next = ch.rel_R[i + 1]
            f, m = ca.mtimes(R_next, f), ca.mtimes(R_next, m)
        L, mo = ch.links[i], motion[i]
        f, m, tau[i] = symbolic.rnea_backward_step(mo, L.mass, L.com, L.inertia, f, m)
        R = ch.R[i + 1]
        fr[i], mr[i] = ca.mtimes(R, f), ca.mtimes(R, m)
        vcd = ca.cross(mo.wd, L.com) + ca.cross(mo.w, ca.cross(mo.w, L.com)) + mo.vd
        fi[i] = ca.mtimes(R, L.mass * vcd)
        mi[i] = ca.mtimes(R, ca.mtimes(L.inertia, mo.wd) + ca.cross(mo.w, ca.mtimes(L.inertia, mo.w)))
        com[i] = ch.o[i + 1] + ca.mtimes(R, L.com)
    outs = [ca.vertcat(*tau), ca.horzcat(*fr), ca.horzcat(*mr), ca.horzcat(*fi), ca.horzcat(*mi), ca.horzcat(*com),
            ca.horzcat(*ch.o)]
    return ca.Function("internal_wrenches", [s.q, s.qd, s.qdd, s.w, s.p], outs,
                       ["q", "qd", "qdd", "w", "p"], ["tau", "f_root", "m_root", "f_inertia", "m_inertia", "com",
                                                      "origins"], {"cse": True})


def internal_wrenches(arm: ArmSpec, q, qd, qdd, f_tool) -> dict:
    """:func:`internal_wrench_function` over ``N`` samples: arrays ``(N, 3, n)`` (``tau``: ``(n, N)``)."""
    n = arm.n_joints
    q = np.asarray(q, float).reshape(n, -1)
    N = q.shape[1]
    w = np.vstack([np.asarray(f_tool, float).reshape(3, N), np.zeros((3, N))])
    fn = internal_wrench_function(n).map(N)
    out = fn(q, np.asarray(qd, float).reshape(n, N), np.asarray(qdd, float).reshape(n, N), w, arm.parameters())
    tau = np.array(out[0])
    res = {"tau": tau}
    for name, val, cols in zip(("f_root", "m_root", "f_inertia", "m_inertia", "com", "origins"), out[1:],
                               (n, n, n, n, n, n + 1)):
        res[name] = np.array(val).reshape(3, N, cols).transpose(1, 0, 2)
    return res


def tube_sections(mixing_arm: MixingArmSpec) -> list[dict]:
    """Per tube (turret first): E, G (Pa), A (m^2), I, J (m^4), outer radius (m), yield (Pa), material."""
    out = []
    for t in mixing_arm.tubes:
        s = t.section
        out.append({"E": t.material.youngs_modulus_pa, "G": t.material.shear_modulus_pa, "A": s.area_m2,
                    "I": s.second_moment_m4, "J": s.polar_moment_m4, "ro": s.outer_radius_m,
                    "yield": t.material.yield_strength_pa, "material": t.material.key, "label": t.label,
                    "length": t.length_m})
    return out


def root_von_mises(mixing_arm: MixingArmSpec, wrenches: dict) -> np.ndarray:
    """Von Mises stress (Pa) at every tube root, ``(n_tubes, N)``, by the evaluation's formula
    (:func:`mixopt.evaluation.structure.von_mises_root`)."""
    secs = tube_sections(mixing_arm)
    f, m, o = wrenches["f_root"], wrenches["m_root"], wrenches["origins"]
    N = f.shape[0]
    out = np.empty((len(secs), N))
    fs, ms, es = ca.SX.sym("f", 3), ca.SX.sym("m", 3), ca.SX.sym("e", 3)
    props = ca.SX.sym("props", 4)
    vm = ca.Function("vm", [fs, ms, es, props], [st.von_mises_root(fs, ms, es, props[0], props[1], 2 * props[1],
                                                                    props[2])])
    for i, sec in enumerate(secs):
        e = o[:, :, i + 1] - o[:, :, i]
        e = e / np.linalg.norm(e, axis=1, keepdims=True)
        out[i] = np.array(vm.map(N)(f[:, :, i].T, m[:, :, i].T, e.T, [sec["A"], sec["I"], sec["ro"], 0.0])).ravel()
    return out


__all__ = ["internal_wrench_function", "internal_wrenches", "root_von_mises", "tube_sections"]
