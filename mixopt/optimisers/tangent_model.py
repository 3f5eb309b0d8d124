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
   directions fill whole passes of the lane loop (padded with zero directions to the
   build's width, :func:`lanes_per_pass`), so the lanes of a pass share one point;
4. the aggregation (:attr:`mixopt.problem.graph.Parts.aggregate`: the envelope's KS or mean
   aggregates, the weighted sum, the constraint rows), a few hundred operations, and its
   Jacobian run on CasADi's virtual machine through zero-copy buffers (:class:`Buffered`),
   and the chain rule is a matrix product.

**Cost.** A Jacobian in ``k`` directions costs, per condition column, ``ceil(k / width)``
passes of the tangent body (about twice a value pass: forward mode carries a value and a
derivative per operation), plus the sizing's; the value ``(F, g)`` costs one pass of each
graph. ``python3 tasks.py run cost_ratio`` measures both against the batched evaluation.
Reverse mode would not be cheaper here: a column feeds ``F`` and up to 13 constraint rows,
so it needs as many adjoint sweeps as the 10 forward directions, each dearer.

Nothing here derives a graph at run time: a process loads the library (built once, cached on
disk) and builds the small aggregation function, so a solver on these functions is ready in a
fraction of a second. The values are the SX graph's (:func:`mixopt.problem.graph.parametric_graph`)
to rounding, and the derivatives are exact (forward mode); the tests compare both.

The functions are ``casadi.Callback`` objects, so a solver (or the MINLP's one-hot
composition, ``mixopt.optimisers.minlp``) uses them as any CasADi function; they are not differentiable themselves.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from functools import cache

import casadi as ca
import numpy as np

from ..evaluation.tangents import library_for
from ..model import compiled, lanes
from ..problem.graph import parts

__all__ = ["Buffered", "Converted", "NumericFunction", "TangentModel", "lanes_per_pass", "tangent_functions"]

# Every callback made here, for the life of the process: a CasADi graph built on a callback
# (the MINLP's one-hot functions) holds only a pointer to it, so a callback dropped from a
# cache while such a graph lives would leave the graph a dangling pointer. A few small objects
# per (problem, rho).
_ALIVE: list[tuple[ca.Callback, ...]] = []


class NumericFunction(ca.Callback):
    """``(z, p) -> outputs`` of dense shapes ``shapes`` through the numpy function ``fn``.

    CasADi hands the callback its inputs and outputs as buffers (``eval_buffer``): a call
    through ``eval`` converted every input and output to a ``DM``, about 60 us each here,
    several times the cost of the aggregation it wraps."""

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

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        z, p = (np.frombuffer(a, float) for a in arg)
        for r, o in zip(res, self.fn(z, p)):
            if r is not None and len(r):  # an output nobody asked for has no buffer
                np.frombuffer(r, float)[:] = np.asarray(o, float).ravel(order="F")  # CasADi stores by column
        return 0

    def eval(self, arg):  # CasADi calls eval_buffer; kept for a caller that asks for eval by name
        return [ca.DM(o) for o in self.fn(np.asarray(arg[0], float).ravel(), np.asarray(arg[1], float).ravel())]


class Buffered:
    """A CasADi function called on numpy arrays through its zero-copy buffer (``Function.buffer``).

    Called through the Python API, a function converts each argument to a ``DM``: the 64
    instructions of the design map took 92 us, against about 5 us through the buffer. The
    outputs are arrays owned by this object (dense, in their declared shapes), overwritten by
    the next call; a lock keeps two threads off one buffer."""

    def __init__(self, fn: ca.Function):
        for i in range(fn.n_in()):
            if not fn.sparsity_in(i).is_dense():
                raise ValueError(f"Buffered: input {fn.name_in(i)!r} of {fn.name()} must be dense")
        if not all(fn.sparsity_out(i).is_dense() for i in range(fn.n_out())):  # a Jacobian's structural zeros
            ins = fn.mx_in()
            fn = ca.Function(f"{fn.name()}_dense", ins, [ca.densify(o) for o in fn.call(ins)])
        self.fn = fn
        self.buffer, self._call = fn.buffer()
        self._lock = threading.Lock()
        self.out = [np.zeros(fn.size_out(i), order="F") for i in range(fn.n_out())]
        for i, o in enumerate(self.out):
            # CasADi's stubs ask for a size, but its API takes the memoryview alone (its docstring)
            self.buffer.set_res(i, memoryview(o.reshape(-1, order="F")))  # type: ignore[call-arg, arg-type]

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        a = [np.ascontiguousarray(x, float).ravel() for x in args]
        with self._lock:
            for i, x in enumerate(a):
                self.buffer.set_arg(i, memoryview(x))  # type: ignore[call-arg, arg-type]
            self._call()
            return [o.copy() for o in self.out]


@cache
def lanes_per_pass() -> int:
    """Samples per pass of this build's lane loops: the directions of one column are padded to
    a whole number of passes (:mod:`mixopt.model.lanes`: 8 doubles with AVX-512, 4 with AVX,
    1 where the build keeps the scalar loop). The C picks the width from the same facts
    (its prelude); a wrong guess here would only cost speed, never change a value."""
    flags, cpu = compiled.compiler_flags(), compiled.cpu_features()
    if not lanes.applies(flags, cpu):
        return 1
    return 8 if "avx512f" in cpu.split("|")[-1].split() else 4


class Converted:
    """A CasADi function called through the Python API (each argument and output converted to
    and from a ``DM``): the baseline :class:`Buffered` is measured against."""

    def __init__(self, fn: ca.Function):
        self.fn = fn

    def __call__(self, *args: np.ndarray) -> list[np.ndarray]:
        out = self.fn(*args)
        return [np.asarray(o, float) for o in (out if isinstance(out, (list, tuple)) else [out])]


class TangentModel:
    """``problem``'s gradient model at KS parameter ``smooth`` on the compiled tangent library.

    ``baseline=True`` builds it as it was before issue 29 (directions padded to
    :data:`~mixopt.model.lanes.MAX_WIDTH` whatever the build's width, CasADi functions called
    through the Python API): ``python3 tasks.py run cost_ratio --baseline`` times both in one
    run."""

    def __init__(self, problem, smooth: float, lo: np.ndarray, hi: np.ndarray, *, baseline: bool = False):
        call = Converted if baseline else Buffered
        pt = parts(problem, smooth)
        self.lib = library_for(problem.evaluator)
        self.lo, self.span = np.asarray(lo, float), np.asarray(hi, float) - np.asarray(lo, float)
        self.rho = np.array([float(smooth)])
        self.sizing, self.constants, self.columns = pt.sizing, pt.constants, np.ascontiguousarray(pt.columns.T)
        self.design = call(ca.Function("design", [pt.x, pt.p], [pt.design]))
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
        self.back = call(ca.Function("aggregate", [M, G], [F, g]))
        self.back_jac = call(ca.Function("aggregate_jac", [M, G],
                                             [ca.densify(ca.jacobian(F, M)), ca.densify(ca.jacobian(F, G)),
                                              ca.densify(ca.jacobian(g, M)), ca.densify(ca.jacobian(g, G))]))
        self.width = lanes.MAX_WIDTH if baseline else lanes_per_pass()
        self._layout: dict[int, tuple[int, np.ndarray]] = {}

    def _design(self, z: np.ndarray, p: np.ndarray) -> np.ndarray:
        return self.design(self.lo + z * self.span, p)[0].ravel()

    def values(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(F, g)`` at ``(z, p)``."""
        d = self._design(z, p)
        (rated,) = self.lib["ks_sizing"](d, self.sizing, self.constants, self.rho)
        m, g = self.lib["ks_condition"](d, rated[:, 0], self.columns, self.constants, self.rho)
        F, gv = self.back(m.ravel(order="F"), g.ravel(order="F"))
        return F.reshape(1, 1), gv.reshape(-1, 1)

    def _columns(self, k: int) -> tuple[int, np.ndarray]:
        """Samples per column for ``k`` directions (whole passes), and the columns' condition
        inputs repeated that often (cached per ``k``)."""
        if k not in self._layout:
            per = -(-k // self.width) * self.width
            self._layout[k] = per, np.repeat(self.columns, per, axis=1)
        return self._layout[k]

    def derivatives(self, z: np.ndarray, p: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(dF, dg)`` along the design-vector ``directions`` (one column each) at ``(z, p)``.

        Each condition column takes the ``k`` directions as samples of one call, padded with
        zero directions to whole passes of the lane loop, so the lanes of a pass share one
        point (and its libm calls)."""
        d = self._design(z, p)
        k = directions.shape[1]
        rated, d_rated = self.lib["tangent_sizing"](d, self.sizing, self.constants, self.rho,
                                                    np.ascontiguousarray(directions))
        per, cols = self._columns(k)
        n_cols = self.columns.shape[1]
        dd = np.zeros((directions.shape[0], n_cols, per))
        dr = np.zeros((d_rated.shape[0], n_cols, per))
        dd[:, :, :k], dr[:, :, :k] = directions[:, None, :], d_rated[:, None, :]
        m, g, dm, dg = self.lib["tangent_condition"](d, rated[:, 0], cols, self.constants, self.rho,
                                                     dd.reshape(dd.shape[0], -1), dr.reshape(dr.shape[0], -1))
        first = np.arange(n_cols) * per
        M, G = m[:, first].ravel(order="F"), g[:, first].ravel(order="F")
        # rows: column by column, each column's outputs (the order of M and G)
        dM = dm.reshape(dm.shape[0], n_cols, per)[:, :, :k].transpose(1, 0, 2).reshape(-1, k)
        dG = dg.reshape(dg.shape[0], n_cols, per)[:, :, :k].transpose(1, 0, 2).reshape(-1, k)
        FM, FG, gM, gG = self.back_jac(M, G)
        return FM @ dM + FG @ dG, gM @ dM + gG @ dG

    def jac_z(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.derivatives(z, p, self.D_z)

    def jac_p(self, z: np.ndarray, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.derivatives(z, p, self.D_p)


class _ConvertedNumericFunction(NumericFunction):
    """:class:`NumericFunction` through ``eval`` (``DM`` in and out): the baseline's callback."""

    def has_eval_buffer(self):
        return False


def tangent_functions(problem, smooth: float, lo: np.ndarray, hi: np.ndarray, *,
                      baseline: bool = False) -> tuple[ca.Function, ...]:
    """``fn``, ``jac`` and ``jac_p`` (see the module docstring) over ``z = (x - lo) / (hi - lo)``
    (``baseline``: see :class:`TangentModel`)."""
    tm = TangentModel(problem, smooth, lo, hi, baseline=baseline)
    nz, np_, ng = tm.n_z, tm.n_p, tm.n_g
    kind = _ConvertedNumericFunction if baseline else NumericFunction
    fn = kind("mixopt_tangent_fg" + "_baseline" * baseline, tm.values, nz, np_, [(1, 1), (ng, 1)])
    jac = kind("mixopt_tangent_jac" + "_baseline" * baseline, tm.jac_z, nz, np_, [(1, nz), (ng, nz)])
    jac_p = kind("mixopt_tangent_jac_p" + "_baseline" * baseline, tm.jac_p, nz, np_, [(1, np_), (ng, np_)])
    fn.model = jac.model = jac_p.model = tm  # type: ignore[attr-defined]
    _ALIVE.append((fn, jac, jac_p))
    return fn, jac, jac_p
