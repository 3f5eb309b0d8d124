"""The gradient solvers' model functions on compiled C: values and forward derivatives.

:func:`tangent_functions` gives the functions of
:func:`mixopt.optimisers.gradient_model.model_functions` (``fn(z, p) -> (F, g)``,
``jac(z, p) -> (dF/dz, dg/dz)``, ``jac_p(z, p) -> (dF/dp, dg/dp)``) computed by the compiled
library of :mod:`mixopt.evaluation.tangents` instead of CasADi's virtual machine:

1. the design vector is affine in the genes and the material properties
   (:func:`mixopt.problem.graph.parts`): its value, and a constant matrix of directions;
2. ``tangent_sizing`` sizes the drives and differentiates them along every direction (one
   direction per column of one call);
3. ``tangent_condition`` evaluates every condition column of the model and differentiates it
   along the same directions, each direction's drive derivative with it; each column's
   directions fill whole passes of the lane loop (padded with zero directions), so the
   lanes of a pass share one point;
4. the aggregation (:attr:`mixopt.problem.graph.Parts.aggregate`: the envelope's KS or mean
   aggregates, the weighted sum, the constraint rows), a few hundred operations, and its
   Jacobian run on CasADi's virtual machine, and the chain rule is a matrix product.

Nothing here derives a graph at run time: a process loads the library (built once, cached on
disk) and builds the small aggregation function, so a solver on these functions is ready in a
fraction of a second. The values are the SX graph's (:func:`mixopt.problem.graph.parametric_graph`)
to rounding, and the derivatives are exact (forward mode); the tests compare both.

The functions are ``casadi.Callback`` objects, so a solver (or the MINLP's one-hot
composition, ``mixopt.optimisers.minlp``) uses them as any CasADi function; they are not differentiable themselves.
"""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from ..evaluation.tangents import library_for
from ..model.lanes import MAX_WIDTH
from ..problem.graph import parts

__all__ = ["NumericFunction", "TangentModel", "tangent_functions"]

# Every callback made here, for the life of the process: a CasADi graph built on a callback
# (the MINLP's one-hot functions) holds only a pointer to it, so a callback dropped from a
# cache while such a graph lives would leave the graph a dangling pointer. A few small objects
# per (problem, rho).
_ALIVE: list[tuple[ca.Callback, ...]] = []


class NumericFunction(ca.Callback):
    """``(z, p) -> outputs`` of dense shapes ``shapes`` through the numpy function ``fn``."""

    def __init__(self, name: str, fn: Callable, n_z: int, n_p: int, shapes: list[tuple[int, int]]):
        ca.Callback.__init__(self)
        self.fn, self.n_z, self.n_p, self.shapes = fn, n_z, n_p, shapes
        self.construct(name, {})

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return len(self.shapes)

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense([self.n_z, self.n_p][i])

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense(*self.shapes[i])

    def eval(self, arg):
        z, p = np.asarray(arg[0], float).ravel(), np.asarray(arg[1], float).ravel()
        return [ca.DM(o) for o in self.fn(z, p)]


class TangentModel:
    """``problem``'s gradient model at KS parameter ``smooth`` on the compiled tangent library."""

    def __init__(self, problem, smooth: float, lo: np.ndarray, hi: np.ndarray):
        pt = parts(problem, smooth)
        self.lib = library_for(problem.evaluator)
        self.lo, self.span = np.asarray(lo, float), np.asarray(hi, float) - np.asarray(lo, float)
        self.rho = np.array([float(smooth)])
        self.sizing, self.constants, self.columns = pt.sizing, pt.constants, np.ascontiguousarray(pt.columns.T)
        self.design = ca.Function("design", [pt.x, pt.p], [pt.design])
        zero_x, zero_p = np.zeros(pt.x.shape[0]), np.zeros(pt.p.shape[0])
        self.D_x = np.asarray(ca.Function("dx", [pt.x, pt.p], [ca.jacobian(pt.design, pt.x)])(zero_x, zero_p), float)
        self.D_p = np.asarray(ca.Function("dp", [pt.x, pt.p], [ca.jacobian(pt.design, pt.p)])(zero_x, zero_p), float)
        self.D_z = self.D_x * self.span  # x = lo + z * span
        n_cols = self.columns.shape[1]
        M = ca.SX.sym("metrics", self.lib["ks_condition"].out_sizes[0] * n_cols)
        G = ca.SX.sym("constraints", self.lib["ks_condition"].out_sizes[1] * n_cols)
        ms, gs = ca.vertsplit(M, M.shape[0] // n_cols), ca.vertsplit(G, G.shape[0] // n_cols)
        F, g = pt.aggregate(ms, gs)
        self.n_z, self.n_p, self.n_g = pt.x.shape[0], pt.p.shape[0], g.shape[0]
        self.back = ca.Function("aggregate", [M, G], [F, g])
        self.back_jac = ca.Function("aggregate_jac", [M, G],
                                    [ca.densify(ca.jacobian(F, M)), ca.densify(ca.jacobian(F, G)),
                                     ca.densify(ca.jacobian(g, M)), ca.densify(ca.jacobian(g, G))])

    def _design(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        return np.asarray(self.design(self.lo + z * self.span, p), float).ravel()

    def values(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F, g)`` at ``(z, p)``."""
        d = self._design(z, p)
        (rated,) = self.lib["ks_sizing"](d, self.sizing, self.constants, self.rho)
        m, g = self.lib["ks_condition"](d, rated[:, 0], self.columns, self.constants, self.rho)
        F, gv = self.back(m.ravel(order="F"), g.ravel(order="F"))
        return np.asarray(F, float).reshape(1, 1), np.asarray(gv, float).reshape(-1, 1)

    def derivatives(self, z: np.ndarray, p: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dF, dg)`` along the design-vector ``directions`` (one column each) at ``(z, p)``."""
        d = self._design(z, p)
        k = directions.shape[1]
        rated, d_rated = self.lib["tangent_sizing"](d, self.sizing, self.constants, self.rho,
                                                    np.ascontiguousarray(directions))
        per = -(-k // MAX_WIDTH) * MAX_WIDTH  # whole passes per column
        n_cols = self.columns.shape[1]
        dd = np.zeros((directions.shape[0], per))
        dr = np.zeros((d_rated.shape[0], per))
        dd[:, :k], dr[:, :k] = directions, d_rated
        m, g, dm, dg = self.lib["tangent_condition"](d, rated[:, 0], np.repeat(self.columns, per, axis=1),
                                                     self.constants, self.rho, np.tile(dd, n_cols), np.tile(dr, n_cols))
        first = np.arange(n_cols) * per
        M, G = m[:, first].ravel(order="F"), g[:, first].ravel(order="F")
        dM = np.concatenate([dm[:, c * per:c * per + k] for c in range(n_cols)])
        dG = np.concatenate([dg[:, c * per:c * per + k] for c in range(n_cols)])
        FM, FG, gM, gG = (np.asarray(a, float) for a in self.back_jac(M, G))
        return FM @ dM + FG @ dG, gM @ dM + gG @ dG

    def jac_z(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.derivatives(z, p, self.D_z)

    def jac_p(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.derivatives(z, p, self.D_p)


def tangent_functions(problem, smooth: float, lo: np.ndarray, hi: np.ndarray) -> tuple[ca.Function, ...]:
    """``fn``, ``jac`` and ``jac_p`` (see the module docstring) over ``z = (x - lo) / (hi - lo)``."""
    tm = TangentModel(problem, smooth, lo, hi)
    nz, np_, ng = tm.n_z, tm.n_p, tm.n_g
    fn = NumericFunction("mixopt_tangent_fg", tm.values, nz, np_, [(1, 1), (ng, 1)])
    jac = NumericFunction("mixopt_tangent_jac", tm.jac_z, nz, np_, [(1, nz), (ng, nz)])
    jac_p = NumericFunction("mixopt_tangent_jac_p", tm.jac_p, nz, np_, [(1, np_), (ng, np_)])
    fn.model = jac.model = jac_p.model = tm  # type: ignore[attr-defined]
    _ALIVE.append((fn, jac, jac_p))
    return fn, jac, jac_p
