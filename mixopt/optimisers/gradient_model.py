"""The model functions the gradient solvers call: ``(F, g)`` and its Jacobian, counted and cached.

Every gradient solver here (``sqp``, ``ipopt-enum``, ``minlp``, ``memetic``'s local search and
the reference study) sees the problem through the same two functions of the scaled continuous
genes ``z = (x - xl) / (xu - xl)`` and the material properties ``p``
(:meth:`~mixopt.problem.problem.MixingArmProblem.casadi_model_parametric`):

* ``fn(z, p) -> (F, g)``: the raw fitness (maximised) and the constraints (``<= 0`` feasible);
* ``jac(z, p) -> (dF/dz, dg/dz)``, and for the one-hot MINLP ``jac_p(z, p) -> (dF/dp, dg/dp)``.

**Three routes, one default.** ``route="tangents"`` (the default for a mixing-arm problem
with a compiled evaluator and a smooth model, :func:`default_route`): compiled C, the
evaluation graphs and their forward derivatives of :mod:`mixopt.evaluation.tangents`,
assembled by :mod:`mixopt.optimisers.tangent_model`. The library is compiled once per
topology (about 3 minutes on this 2-core machine) and cached on disk; a process after that
has the functions in about 0.1 s, for every rho. ``route="vm"``: the inlined SX graph on
CasADi's virtual machine, built once per (problem, smooth) in a process (about 13 s for the
mixing arm: the graph, then its Jacobian); every problem that has a
``casadi_model_parametric`` but no compiled evaluator gets it. ``route="split"``: the whole
SX graph's C, split and compiled at ``-O0`` by :mod:`mixopt.model.compiled_nlp`, for a
problem that names its graph (``problem.casadi_model_key(smooth)``); kept for measurement,
as it is slower than either (see that module). ``python3 tasks.py run perf_nlp`` times the
routes against each other.

**Counted.** Solvers call the functions through :class:`CountedModel`, a CasADi callback that
counts each distinct point (``nfev``) and each distinct Jacobian (``njev``) on a
:class:`Ledger`, and refuses (NaN) once the budget is spent. Built on this callback, a solver
costs milliseconds to construct: CasADi derives nothing.
"""

from __future__ import annotations

import time
from pathlib import Path

import casadi as ca
import numpy as np

from ..model import compiled_nlp
from .base import ProblemCache, bounds
from .tangent_model import Buffered, NumericFunction, tangent_functions

__all__ = ["ROUTES", "CountedModel", "Ledger", "compiled_functions", "continuous_bounds", "default_route",
           "model_functions", "numeric", "parameter_jacobian", "scaled_graph"]

_CACHE = ProblemCache(8)
#: the files that turn a problem's graph into the compiled functions (the graph's own code is
#: in the problem's key)
SOURCES = [Path(__file__), Path(compiled_nlp.__file__), Path(compiled_nlp.csplit.__file__)]


# -- budget ----------------------------------------------------------------------------------------
class Ledger:
    """Evaluations and gradient evaluations spent against a budget.

    ``cost_ratio=r``: the budget caps ``nfev + r * njev`` (evaluation-equivalents);
    ``cost_ratio=None``: it caps ``nfev`` and ``njev`` separately. ``deadline``: a
    ``time.perf_counter()`` value after which nothing more is afforded (a wall-time budget,
    see ``mixopt.optimisers.run``) except the exact re-evaluation held in reserve.
    """

    def __init__(self, budget: int, cost_ratio: float | None = None, deadline: float | None = None):
        self.budget, self.ratio = int(budget), None if cost_ratio is None else float(cost_ratio)
        self.deadline = deadline
        self.nfev = self.njev = 0

    def out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() >= self.deadline

    @property
    def equivalents(self) -> float | None:
        return None if self.ratio is None else self.nfev + self.ratio * self.njev

    def affords(self, n_f: int = 0, n_j: int = 0, reserve: int = 0) -> bool:
        if (n_f > 0 or n_j > 0) and self.out_of_time():
            return False
        if self.ratio is None:
            return self.nfev + n_f + reserve <= self.budget and self.njev + n_j <= self.budget
        return self.nfev + n_f + reserve + self.ratio * (self.njev + n_j) <= self.budget + 1e-9

    def take(self, n_f: int = 0, n_j: int = 0, reserve: int = 0) -> bool:
        if not self.affords(n_f, n_j, reserve):
            return False
        self.nfev += n_f
        self.njev += n_j
        return True


# -- counted model functions (the callbacks IPOPT and Bonmin call) ----------------------------------
class _CountedJacobian(ca.Callback):
    """The Jacobian of :class:`CountedModel`'s outputs w.r.t. ``w`` (zero w.r.t. the parameter)."""

    def __init__(self, name: str, parent: CountedModel, opts: dict):
        ca.Callback.__init__(self)
        self.parent, self._key, self._val = parent, None, None
        self.construct(name, opts)

    def get_n_in(self):
        return 4

    def get_n_out(self):
        return 4

    def get_sparsity_in(self, i):
        m = self.parent
        return [ca.Sparsity.dense(m.nw), ca.Sparsity.dense(m.np), ca.Sparsity.dense(1), ca.Sparsity.dense(m.ng)][i]

    def get_sparsity_out(self, i):
        m = self.parent
        return [ca.Sparsity.dense(1, m.nw), ca.Sparsity(1, m.np), ca.Sparsity.dense(m.ng, m.nw),
                ca.Sparsity(m.ng, m.np)][i]

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        m = self.parent
        z, p = np.frombuffer(arg[0], float), np.frombuffer(arg[1], float)
        key = (z.tobytes(), p.tobytes())
        if key != self._key:
            if m.ledger is not None and not m.ledger.take(n_j=1, reserve=m.reserve):
                m.refused = True
                _fill(res, None)
                return 0
            dF, dg = m.numeric_jac(z, p)
            self._key, self._val = key, [_flat(dF), None, _flat(dg), None]
        _fill(res, self._val)
        return 0


def _flat(a) -> np.ndarray:
    """A dense output as CasADi stores it (column by column)."""
    return np.asarray(a, float).ravel(order="F")


def _fill(res, values) -> None:
    """Write ``values`` (None: NaN; a None entry: a structurally empty output) into CasADi's
    output buffers; an output nobody asked for has no buffer."""
    for i, r in enumerate(res):
        if r is None or not len(r):
            continue
        out = np.frombuffer(r, float)
        v = None if values is None else values[i]
        out[:] = np.nan if v is None else v


def numeric(fn: ca.Function):
    """``fn`` as a function of numpy arrays: a compiled model function's own numpy function
    (:class:`~mixopt.optimisers.tangent_model.NumericFunction`), else ``fn`` through its
    zero-copy buffer (:class:`~mixopt.optimisers.tangent_model.Buffered`)."""
    return fn.fn if isinstance(fn, NumericFunction) else Buffered(fn)


class CountedModel(ca.Callback):
    """``(w, p) -> (F, g)`` through ``fn`` with derivatives through ``jac``, counted on ``ledger``.

    Repeated calls at one point (IPOPT asks for ``f`` and ``g`` separately) cost one
    evaluation. When ``ledger`` cannot pay the next one (keeping ``reserve`` evaluations), the
    callback returns NaN without evaluating and sets ``refused``.
    """

    def __init__(self, name: str, fn: ca.Function, jac: ca.Function):
        ca.Callback.__init__(self)
        self.fn, self.jac = fn, jac
        self.numeric_fn, self.numeric_jac = numeric(fn), numeric(jac)
        self.nw, self.np, self.ng = fn.size1_in(0), fn.size1_in(1), fn.size1_out(1)
        self.ledger: Ledger | None = None
        self.reserve, self.refused = 0, False
        self._key, self._val, self._jac = None, None, None
        self.construct(name, {})

    def start(self, ledger: Ledger | None, reserve: int) -> None:
        """Count on ``ledger`` from now on, with a clean cache (a new solve pays for its points);
        ``ledger=None`` stops counting and keeps ``refused`` for the caller to read."""
        self.ledger, self.reserve = ledger, int(reserve)
        if ledger is not None:
            self.refused = False
        self._key = None
        if self._jac is not None:
            self._jac._key = None

    def get_n_in(self):
        return 2

    def get_n_out(self):
        return 2

    def get_sparsity_in(self, i):
        return ca.Sparsity.dense([self.nw, self.np][i])

    def get_sparsity_out(self, i):
        return ca.Sparsity.dense([1, self.ng][i])

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        z, p = np.frombuffer(arg[0], float), np.frombuffer(arg[1], float)
        key = (z.tobytes(), p.tobytes())
        if key != self._key:
            if self.ledger is not None and not self.ledger.take(n_f=1, reserve=self.reserve):
                self.refused = True
                _fill(res, None)
                return 0
            F, g = self.numeric_fn(z, p)
            self._key, self._val = key, [_flat(F), _flat(g)]
        _fill(res, self._val)
        return 0

    def has_jacobian(self):
        return True

    def get_jacobian(self, name, inames, onames, opts):
        self._jac = _CountedJacobian(name, self, opts)  # kept: CasADi holds only a reference
        return self._jac


# -- the functions (cached; compiled where the problem names its graph) ----------------------------
def continuous_bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    xl, xu, integ = bounds(problem)
    return xl[~integ], xu[~integ]


def scaled_graph(problem, smooth):
    """``(z, p, F(z, p), g(z, p))`` as SX over the scaled continuous genes, ``x = xl + z (xu - xl)``
    (cached): the graph the model functions are built from, and that a solver deriving its
    own exact Hessian uses."""

    def build():
        if not hasattr(problem, "casadi_model_parametric"):
            raise TypeError(f"{type(problem).__name__} has no casadi_model_parametric(smooth=...) (needed by the "
                            "gradient methods over the material assignments)")
        lo, hi = continuous_bounds(problem)
        x, p, F, g = problem.casadi_model_parametric(smooth=smooth)
        z = ca.SX.sym("z", x.shape[0])
        Fz, gz = ca.Function("model", [x, p], [F, g])(lo + z * (hi - lo), p)
        return z, p, Fz, gz

    return _CACHE.get(problem, ("graph", smooth), build)


def _build(problem, smooth, part: str) -> list[ca.Function]:
    z, p, Fz, gz = scaled_graph(problem, smooth)
    if part == "z":
        return [ca.Function("mixopt_nlp_fg", [z, p], [Fz, gz]),
                ca.Function("mixopt_nlp_jac", [z, p], [ca.jacobian(Fz, z), ca.jacobian(gz, z)])]
    return [ca.Function("mixopt_nlp_jac_p", [z, p], [ca.jacobian(Fz, p), ca.jacobian(gz, p)])]


#: the functions of each part's library
NAMES = {"z": ("mixopt_nlp_fg", "mixopt_nlp_jac"), "p": ("mixopt_nlp_jac_p",)}


def compiled_functions(problem, smooth, part: str = "z") -> list[ca.Function]:
    """The compiled functions of ``part`` (``"z"``: ``fn`` and ``jac``; ``"p"``: ``jac_p``),
    from the disk cache, built on a miss; not cached in the process (see :func:`model_functions`)."""
    key = problem.casadi_model_key(smooth)
    what = ("the gradient model (F, g and dF/dz, dg/dz) as C, a few minutes on a first run" if part == "z" else
            "the gradient model's derivatives in the materials (dF/dp, dg/dp) as C, a minute or two on a first run")
    fns = compiled_nlp.load_or_build_functions(f"mixopt_nlp_{part}", (key, float(smooth)), SOURCES,
                                               lambda: _build(problem, smooth, part), NAMES[part], what=what)
    return [fns[n] for n in NAMES[part]]


#: the routes to the model functions (see the module docstring)
ROUTES = ("tangents", "vm", "split")


def default_route(problem, smooth) -> str:
    """``"tangents"`` for a mixing-arm problem with a compiled evaluator and a smooth model,
    else ``"vm"``."""
    evaluator = getattr(problem, "evaluator", None)
    return "tangents" if smooth is not None and getattr(evaluator, "compiled", False) else "vm"


def _functions(problem, smooth, part: str, route: str | None) -> list[ca.Function]:
    route = default_route(problem, smooth) if route is None else route
    if route not in ROUTES:
        raise ValueError(f"route must be one of {ROUTES}, got {route!r}")

    def build():
        if route == "tangents":
            fn, jac, jac_p = _CACHE.get(problem, ("tangents", smooth), lambda: tangent_functions(
                problem, float(smooth), *continuous_bounds(problem)))
            return [fn, jac] if part == "z" else [jac_p]
        if route == "split" and getattr(problem, "casadi_model_key", lambda s: None)(smooth) is not None:
            return compiled_functions(problem, smooth, part)
        return _build(problem, smooth, part)

    return _CACHE.get(problem, ("functions", part, smooth, route), build)


def model_functions(problem, smooth, *, route: str | None = None) -> tuple[ca.Function, ca.Function]:
    """``fn(z, p) -> (F, g)`` and ``jac(z, p) -> (dF/dz, dg/dz)`` over the scaled continuous genes.

    ``z = (x - xl) / (xu - xl)``; ``F`` is the raw fitness (maximised), ``g <= 0`` feasible.
    Cached per (problem, smooth, route) in this process. ``route`` (see the module docstring):
    ``"tangents"`` (compiled values and forward derivatives; the default where
    :func:`default_route` says so), ``"vm"`` (the SX graph on CasADi's virtual machine) or
    ``"split"`` (the whole graph's C, split and compiled, where the problem names its graph).
    """
    fn, jac = _functions(problem, smooth, "z", route)
    return fn, jac


def parameter_jacobian(problem, smooth, *, route: str | None = None) -> ca.Function:
    """``jac_p(z, p) -> (dF/dp, dg/dp)``: the derivatives in the material properties (as :func:`model_functions`)."""
    return _functions(problem, smooth, "p", route)[0]
