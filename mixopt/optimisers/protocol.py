"""The problem protocol every optimiser sees, and the budgeted evaluator that counts for it.

**The protocol** (:class:`Problem`) is all an optimiser may use of a problem (never the arm):

* ``n_var`` (int), ``xl`` and ``xu`` (float arrays ``(n_var,)``), ``integrality`` (bool array
  ``(n_var,)``: True for integer and categorical genes), ``var_names`` (tuple of str);
* ``kinds``: one of :data:`~mixopt.problem.design_space.KINDS` per gene (``"continuous"``,
  ``"integer"`` for ordered integers, ``"categorical"`` for unordered choices such as the
  materials), and ``choices``: per gene, the tuple of category labels of a categorical gene
  (``choices[i][k]`` is the label of value ``xl[i] + k``) or None;
* ``objective_names``, ``constraint_names`` (tuples of str);
* ``evaluate(X)`` for ``X`` of shape ``(n_pop, n_var)``, returning an :class:`EvaluationLike`:
  arrays ``fitness`` (penalised, to be **maximised**; feasible designs always above
  infeasible ones), ``fitness_raw``, ``feasible``, ``violation``, ``objectives``
  ``(n_pop, n_obj)`` and ``constraints`` ``(n_pop, n_constr)``, ``<= 0`` feasible.
  ``evaluate`` raises on a gene outside its bounds or a non-integral integer gene;
* ``repair(X)``: the nearest evaluable population: genes clipped to the bounds, integer and
  categorical genes rounded to the nearest value, in the shape of ``X`` (one design
  ``(n_var,)`` or a population ``(n_pop, n_var)``; the counter reshapes a ``(1, n_var)`` answer
  for one design back to ``(n_var,)``). **Adapter writers:** a library that
  proposes continuous values (or values a hair outside the box) passes them through
  ``problem.repair`` before ``problem.evaluate``; a library with native integer or choice
  variables declares them from ``kinds`` and ``choices`` instead, so that categories are not
  imposed an order.

Optional: ``describe(x)`` (the design in words, for the run record, :class:`Describable`) and, for
gradient solvers, ``casadi_model(materials, smooth=...)`` and ``baseline_x``.

**The optimiser signature** (what :func:`mixopt.optimisers.register
<mixopt.optimisers.base.register>` registers, or what a ``"package.module:function"`` method
name points to)::

    def my_method(problem: Problem, *, budget: int, rng, callback, **options) -> RunRecord

``problem`` is a :class:`BudgetedProblem` (the protocol, counting), ``rng`` an int seed, a
``numpy.random.Generator`` or None, ``callback(history) -> bool`` (True stops) or None. Build
the record with :func:`mixopt.optimisers.base.best_record`.

**Accounting** (:class:`BudgetedProblem`): :func:`mixopt.optimisers.run
<mixopt.optimisers.base.run>` hands every method the problem wrapped in a counter that
counts every evaluated design, times the calls (``eval_time_s``), keeps the best design seen
and a cache of evaluated designs (so the run record's final evaluation is served, not
recomputed) and refuses to evaluate beyond the budget: a population that does not fit is
evaluated up to the budget, then :class:`BudgetExhausted` is raised, which stops any library
that calls back into Python.
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ..problem.design_space import CATEGORICAL, CONTINUOUS, INTEGER, KINDS, repair_box
from ..problem.problem import Evaluation

__all__ = ["CATEGORICAL", "CONTINUOUS", "INTEGER", "KINDS", "BudgetExhausted", "BudgetedProblem", "Describable",
           "EvaluationLike", "GradientProblem", "Problem", "check_problem", "preserved_global_rng", "repair_box"]


@runtime_checkable
class EvaluationLike(Protocol):
    """What ``Problem.evaluate`` returns for ``n_pop`` designs (read-only: a frozen dataclass serves)."""

    @property
    def fitness(self) -> np.ndarray: ...

    @property
    def fitness_raw(self) -> np.ndarray: ...

    @property
    def feasible(self) -> np.ndarray: ...

    @property
    def violation(self) -> np.ndarray: ...

    @property
    def objectives(self) -> np.ndarray: ...

    @property
    def constraints(self) -> np.ndarray: ...


@runtime_checkable
class Problem(Protocol):
    """The problem protocol (see the module docstring)."""

    @property
    def n_var(self) -> int: ...

    @property
    def xl(self) -> np.ndarray: ...

    @property
    def xu(self) -> np.ndarray: ...

    @property
    def integrality(self) -> np.ndarray: ...

    @property
    def var_names(self) -> tuple[str, ...]: ...

    @property
    def kinds(self) -> tuple[str, ...]: ...

    @property
    def choices(self) -> tuple[tuple[str, ...] | None, ...]: ...

    @property
    def objective_names(self) -> tuple[str, ...]: ...

    @property
    def constraint_names(self) -> tuple[str, ...]: ...

    def evaluate(self, X: ArrayLike) -> EvaluationLike: ...

    def repair(self, X: ArrayLike) -> np.ndarray: ...


@runtime_checkable
class GradientProblem(Protocol):
    """A problem a gradient solver can use: the model as a CasADi graph and a start."""

    def casadi_model(self, materials: Any, *, smooth: Any = None) -> Any: ...

    @property
    def baseline_x(self) -> np.ndarray: ...


@runtime_checkable
class Describable(Protocol):
    """A problem that describes a gene vector in words (``describe(x) -> dict``, JSON-friendly),
    kept in the run record's ``design``. The optimisers never look inside: what a design is
    belongs to the problem."""

    def describe(self, x: ArrayLike) -> dict[str, Any]: ...


PROTOCOL_MEMBERS = ("n_var", "xl", "xu", "integrality", "var_names", "kinds", "choices", "objective_names",
                    "constraint_names", "evaluate", "repair")


def check_problem(problem: object) -> Problem:
    """``problem`` if it follows :class:`Problem` with consistent declarations, else a
    TypeError naming the missing members or a ValueError naming the bad declaration."""
    if not isinstance(problem, Problem):
        missing = [m for m in PROTOCOL_MEMBERS if not hasattr(problem, m)]
        raise TypeError(f"{type(problem).__name__} does not follow the problem protocol "
                        f"(mixopt.optimisers.protocol.Problem): missing {missing}")
    n = int(problem.n_var)
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    integ, kinds = np.asarray(problem.integrality, bool), tuple(problem.kinds)
    if xl.shape != (n,) or xu.shape != (n,) or integ.shape != (n,) or len(kinds) != n or len(problem.choices) != n:
        raise ValueError(f"problem declarations must all have n_var = {n} entries: xl {xl.shape}, xu {xu.shape}, "
                         f"integrality {integ.shape}, kinds {len(kinds)}, choices {len(problem.choices)}")
    if np.any(xl > xu):
        i = int(np.argmax(xl > xu))
        raise ValueError(f"problem bound of gene {i} has xl = {xl[i]:g} > xu = {xu[i]:g} "
                         "(did you swap the lower and upper bounds?)")
    bad = [k for k in kinds if k not in KINDS]
    if bad or any((k != CONTINUOUS) != bool(i) for k, i in zip(kinds, integ)):
        raise ValueError(f"problem kinds must be in {KINDS} and 'continuous' exactly where integrality is False, "
                         f"got kinds={kinds}, integrality={integ.tolist()}")
    for i, (k, c) in enumerate(zip(kinds, problem.choices)):
        if k == CATEGORICAL and (c is None or len(c) != int(xu[i] - xl[i]) + 1):
            raise ValueError(f"categorical gene {i} needs {int(xu[i] - xl[i]) + 1} choices, got {c!r}")
    return problem


class BudgetExhausted(Exception):
    """Raised by :class:`BudgetedProblem` when a method asks for evaluations beyond its budget.

    ``evaluation``: the evaluation of the designs that still fitted (None if none did).
    """

    def __init__(self, message: str, evaluation: EvaluationLike | None = None) -> None:
        super().__init__(message)
        self.evaluation = evaluation


class BudgetedProblem:
    """``problem`` behind a counter: at most ``budget`` evaluated designs (rows).

    Follows the protocol (and forwards every other attribute, e.g. ``casadi_model`` or
    ``decode``, to the wrapped problem). ``nfev`` counts evaluated designs, ``n_calls``
    ``evaluate`` calls, ``eval_time_s`` the time spent inside the wrapped ``evaluate``;
    ``best_x`` / ``best_fitness`` are the best design evaluated so far (first of equals);
    :meth:`lookup` returns the cached evaluation of a design already evaluated.

    ``strict=True`` raises :class:`BudgetExhausted` without evaluating anything when a call
    does not fit (a test's strict counter); by default the designs that fit are evaluated
    first, so the budget is spent exactly.
    """

    def __init__(self, problem: Problem, budget: int, *, strict: bool = False) -> None:
        self.problem = problem
        self.budget = int(budget)
        self.strict = strict
        self.nfev = 0
        self.n_calls = 0
        self.eval_time_s = 0.0
        self.best_x: np.ndarray | None = None
        self.best_fitness = -np.inf
        self._cache: dict[bytes, tuple[Evaluation, int]] = {}
        #: ``time.perf_counter()`` at which a wall-time budget runs out (None: no wall budget)
        self.deadline: float | None = None

    @property
    def out_of_time(self) -> bool:
        """True once the wall-time budget (if any) is spent."""
        return self.deadline is not None and time.perf_counter() >= self.deadline

    def __getattr__(self, name: str) -> Any:  # only reached for attributes not defined here
        if name == "problem":
            raise AttributeError(name)
        return getattr(self.problem, name)

    def __repr__(self) -> str:
        return f"BudgetedProblem({self.problem!r}, budget={self.budget}, nfev={self.nfev})"

    # -- the protocol, forwarded -------------------------------------------------------------
    n_var = property(lambda self: self.problem.n_var)
    xl = property(lambda self: self.problem.xl)
    xu = property(lambda self: self.problem.xu)
    integrality = property(lambda self: self.problem.integrality)
    var_names = property(lambda self: self.problem.var_names)
    kinds = property(lambda self: self.problem.kinds)
    choices = property(lambda self: self.problem.choices)
    objective_names = property(lambda self: self.problem.objective_names)
    constraint_names = property(lambda self: self.problem.constraint_names)

    def repair(self, X: ArrayLike) -> np.ndarray:
        """The wrapped problem's ``repair``, in the shape of ``X``: a problem whose ``repair``
        always returns a population (``(1, n_var)`` for one design ``(n_var,)``, as a library's
        wrapper may) is reshaped back; any other change of shape is an error that says so."""
        out = self.problem.repair(X)
        shape, got = np.shape(X), np.shape(out)
        if got == shape:
            return out
        if np.size(out) == int(np.prod(shape)) and got[-1:] == shape[-1:]:
            return np.reshape(out, shape)
        raise ValueError(f"{type(self.problem).__name__}.repair returned an array of shape {got} for designs of shape "
                         f"{shape}: repair must keep the shape ((n_var,) -> (n_var,), (n_pop, n_var) -> (n_pop, n_var))")

    @property
    def remaining(self) -> int:
        return self.budget - self.nfev

    @property
    def exhausted(self) -> bool:
        return self.nfev >= self.budget

    # -- counting ------------------------------------------------------------------------------
    def _admit(self, n: int) -> int:
        """How many of ``n`` designs may be evaluated; raise when none (or, strict, not all)."""
        if n > self.remaining and (self.strict or self.remaining <= 0):
            raise BudgetExhausted(f"budget of {self.budget} evaluations exhausted: {self.nfev} used, "
                                  f"{n} more requested")
        return min(n, self.remaining)

    def _note(self, X: np.ndarray, ev: EvaluationLike, dt: float) -> None:
        self.nfev += len(X)
        self.n_calls += 1
        self.eval_time_s += dt
        b = Evaluation.of(ev, metrics=False)  # the metrics are not kept per design
        for i, row in enumerate(X):
            self._cache.setdefault(row.tobytes(), (b, i))
        if len(X):
            i = int(np.argmax(b.fitness))
            if b.fitness[i] > self.best_fitness:
                self.best_fitness, self.best_x = float(b.fitness[i]), X[i].copy()

    def evaluate(self, X: ArrayLike) -> EvaluationLike:
        """Evaluate up to the budget; raises :class:`BudgetExhausted` after evaluating the
        designs that fit when ``X`` does not fit whole."""
        X = np.asarray(X, float)
        k = self._admit(len(X))
        part = X[:k]
        t0 = time.perf_counter()
        ev = self.problem.evaluate(part)
        self._note(part, ev, time.perf_counter() - t0)
        if k < len(X):
            raise BudgetExhausted(f"budget of {self.budget} evaluations spent: evaluated {k} of a population "
                                  f"of {len(X)}", ev)
        return ev

    def evaluate_blocks(self, X: ArrayLike, map_fn: Callable[..., Iterable[EvaluationLike]], chunks: int) -> list[EvaluationLike]:
        """``X`` split into ``chunks`` blocks evaluated by ``map_fn(problem.evaluate, blocks)``
        (the wrapped problem's bound method travels to the workers, not this counter)."""
        X = np.asarray(X, float)
        k = self._admit(len(X))
        blocks = [b for b in np.array_split(X[:k], min(int(chunks), k)) if len(b)]
        t0 = time.perf_counter()
        evs = list(map_fn(self.problem.evaluate, blocks))
        dt = time.perf_counter() - t0
        for b, ev in zip(blocks, evs):
            self._note(b, ev, dt / len(blocks))
        self.n_calls -= len(blocks) - 1
        if k < len(X):
            raise BudgetExhausted(f"budget of {self.budget} evaluations spent: evaluated {k} of a population "
                                  f"of {len(X)}")
        return evs

    def lookup(self, x: ArrayLike) -> Evaluation | None:
        """The cached evaluation (one-row arrays) of design ``x``, or None if never evaluated."""
        hit = self._cache.get(np.asarray(x, float).tobytes())
        return None if hit is None else hit[0].take(slice(hit[1], hit[1] + 1))


@contextmanager
def preserved_global_rng() -> Iterator[None]:
    """Restore the ``random`` and ``numpy.random`` global states on exit.

    For libraries that seed or draw from the global streams (pymoo's ``seed=`` calls
    ``np.random.seed``; cma's ``seed`` option does too): the run is still seeded through the
    library's own seed, and the caller's global state is left as it was.
    """
    py, npy = random.getstate(), np.random.get_state()  # noqa: NPY002 - the legacy global stream is what it guards
    try:
        yield
    finally:
        random.setstate(py)
        np.random.set_state(npy)  # noqa: NPY002 - restores the legacy global stream
