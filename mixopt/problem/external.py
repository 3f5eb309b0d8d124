"""Outside problems behind the optimiser protocol: a pymoo problem, or your own functions.

:class:`ExternalProblem` turns any single-objective problem given by its objective and
constraints into the protocol of :mod:`mixopt.optimisers.protocol`, so that it joins the suite
without a hand-written wrapper::

    from pymoo.problems import get_problem
    problem = ExternalProblem.from_pymoo(get_problem("g7"))       # CEC 2006 G7, x* and f* from pymoo
    problem = ExternalProblem(f, g, xl, xu, equalities=h)          # your own (vectorised) functions

The package computes what every optimiser sees, by the rules the textbook problems follow
(``mixopt.optimisers.testproblems``):

* ``fitness_raw = -f`` (the one objective is minimised; fitness is maximised);
* ``constraints``: the inequalities ``g <= 0`` as given, then each equality ``h = 0`` as
  ``|h| - equality_tol <= 0`` (the CEC 2006 rule, ``equality_tol`` = :data:`EQUALITY_TOL`);
* ``violation``, ``feasible`` and the penalised ``fitness`` by
  :func:`mixopt.fitness.fitness.penalised`, the package's one penalty rule: the violation is the
  sum of the constraint values above ``FEASIBILITY_TOL``, a design whose objective is not
  finite is infeasible with ``NAN_VIOLATION``, and an infeasible design scores
  ``fitness_floor - violation``.

Notes
-----
A hand-written problem states a ``fitness_floor`` below every feasible ``-f`` (``G04``'s);
an outside one has none. Unless one is given, it is placed from a seeded sample of
:data:`FLOOR_SAMPLES` designs over the box: :data:`FLOOR_SPREADS` times the spread between the
:data:`FLOOR_TAIL_PCT` percentile of ``-f`` and the opposite one, below the former; fixed at
construction (a design's fitness never depends on its batch). Percentiles, not extremes: a pole
or an exponential (G13's ``exp`` of a product) would put the floor where a double cannot
resolve the violations. More than one spread: constraints may hold the feasible designs far
below the box's typical ``-f`` (G14's optimum lies a spread below its 5th percentile). Feasible
fitness is clipped up to just above the floor, so feasible designs stay above infeasible ones
whatever the floor; a feasible design worse than it ties there.

The published optimum is kept as ``known_optimum`` (``f*``, in the problem's own units) and
``optimum_fitness`` (``-f*``, the protocol's fitness, as the textbook problems name it), with
``optimum_x`` (and ``optimum_set``, every published optimal design) where one is published.
Where the published design and value disagree, or the design is infeasible, ``optimum_notes``
says so (see :data:`REFERENCE_RTOL`).

References
----------
J. J. Liang et al., "Problem definitions and evaluation criteria for the CEC 2006 special
session on constrained real-parameter optimization", Technical report, NTU Singapore, 2006.
"""

from __future__ import annotations

import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..fitness.fitness import NAN_VIOLATION, penalised
from .design_space import CATEGORICAL, CONTINUOUS, INTEGER, repair_box
from .problem import Evaluation

__all__ = ["EQUALITY_TOL", "ExternalProblem", "FLOOR_SAMPLES", "FLOOR_SPREADS", "FLOOR_TAIL_PCT", "REFERENCE_RTOL"]

#: an equality ``h = 0`` counts as met when ``|h| <= EQUALITY_TOL`` (CEC 2006, Liang et al. 2006)
EQUALITY_TOL = 1e-4
#: a published optimal design whose objective is further than this (relative) from the published
#: value gets a note: the suite's reference must equal the published optimum to this (issue 30)
REFERENCE_RTOL = 1e-4
#: designs sampled over the box to place the fitness floor (cheap next to any run: one evaluate call)
FLOOR_SAMPLES = 1024
#: the floor is placed from this percentile of the sampled ``-f`` and the opposite one (the sample's
#: central 90 %: a few extreme designs do not move it) ...
FLOOR_TAIL_PCT = 5.0
#: ... this many of their spreads below the lower one (see the module notes for why more than one)
FLOOR_SPREADS = 2.0
#: seed of that sample: the floor, hence every fitness, is the same on every machine and run
FLOOR_SEED = 20060101
#: slack of the bound check, relative to the bound (as ``DesignSpace.check``): a hair outside is round-off
BOUND_RTOL = 1e-9

#: ``X (n_pop, n_var) -> (f (n_pop,), g (n_pop, n_ieq), h (n_pop, n_eq))``
Model = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def _columns(value: Any, n_pop: int, what: str, width: int | None = None) -> np.ndarray:
    """``value`` as a float array ``(n_pop, width)`` (a vector ``(n_pop,)`` is one column); a
    ValueError naming ``what`` and the shapes otherwise."""
    a = np.zeros((n_pop, 0)) if value is None else np.asarray(value, dtype=float)
    if a.ndim == 1 and len(a) == n_pop:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != n_pop or (width is not None and a.shape[1] != width):
        want = f"({n_pop}, {width})" if width is not None else f"({n_pop},) or ({n_pop}, k)"
        raise ValueError(f"{what} for {n_pop} designs must have shape {want}, got shape {a.shape}")
    return a


@dataclass(frozen=True)
class FunctionModel:
    """Your functions as a :data:`Model`: ``objective(X) -> (n_pop,)``, ``constraints(X) ->
    (n_pop, n_ieq)`` (``<= 0`` feasible), ``equalities(X) -> (n_pop, n_eq)`` (``= 0``), each
    on a population ``(n_pop, n_var)``; ``elementwise=True``: on one design ``(n_var,)``."""

    objective: Callable[[np.ndarray], Any]
    constraints: Callable[[np.ndarray], Any] | None = None
    equalities: Callable[[np.ndarray], Any] | None = None
    elementwise: bool = False

    def _call(self, fn: Callable[[np.ndarray], Any] | None, X: np.ndarray) -> Any:
        if fn is None:
            return None
        if self.elementwise:
            return np.array([np.atleast_1d(np.asarray(fn(x), dtype=float)) for x in X]).reshape(len(X), -1)
        return fn(X)

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        f = _columns(self._call(self.objective, X), len(X), "the objective")
        if f.shape[1] != 1:
            raise ValueError(f"the objective must give one value per design (ExternalProblem wraps single-objective "
                             f"problems), got {f.shape[1]} values per design")
        return (f[:, 0], _columns(self._call(self.constraints, X), len(X), "the constraints"),
                _columns(self._call(self.equalities, X), len(X), "the equalities"))


@dataclass(frozen=True)
class PymooModel:
    """A pymoo ``Problem`` as a :data:`Model`: ``out["F"]``, ``out["G"]`` and ``out["H"]`` of
    ``problem.evaluate``. ``names`` (a mixed-variable problem's ``vars`` keys, else None) makes
    each row a dict, with ``options[j]`` the values of a ``Choice`` gene; ``dtype`` (int or
    bool) is the type of an all-integer problem's genes."""

    problem: Any
    n_ieq: int
    n_eq: int
    names: tuple[str, ...] | None = None
    options: tuple[tuple[Any, ...] | None, ...] = ()
    casts: tuple[type, ...] = ()
    dtype: type | None = None

    def _rows(self, X: np.ndarray) -> np.ndarray:
        rows = np.empty(len(X), dtype=object)
        for i, x in enumerate(X):
            rows[i] = {k: (o[int(round(v))] if o is not None else cast(v))
                       for k, v, o, cast in zip(self.names or (), x, self.options, self.casts)}
        return rows

    def __call__(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        arg = self._rows(X) if self.names is not None else X.astype(self.dtype) if self.dtype else X
        out = self.problem.evaluate(arg, return_as_dictionary=True)
        who = f"pymoo problem {type(self.problem).__name__}"
        f = _columns(out.get("F"), len(X), f"{who}: out['F']", 1)[:, 0]
        return (f, _columns(out.get("G"), len(X), f"{who}: out['G']", self.n_ieq),
                _columns(out.get("H"), len(X), f"{who}: out['H']", self.n_eq))


def _bounds(xl: Any, xu: Any, names: Sequence[str] | None, who: str) -> tuple[np.ndarray, np.ndarray]:
    """``(xl, xu)`` as float arrays of one shape, finite, ``xl <= xu``; else a ValueError naming the field."""
    arrays = []
    for field, v in (("xl", xl), ("xu", xu)):
        if v is None:
            raise ValueError(f"{who} has no bounds: {field} is None (the protocol needs a finite box "
                             f"xl <= x <= xu for every gene; give {field})")
        a = np.atleast_1d(np.asarray(v, dtype=float))
        if a.ndim != 1 or a.size == 0:
            raise ValueError(f"{who}: {field} must be a vector with one bound per gene, got shape {a.shape}")
        arrays.append(a)
    lo, hi = arrays
    if lo.shape != hi.shape:
        raise ValueError(f"{who}: xl and xu must have one bound per gene each, got {lo.size} and {hi.size}")
    names = names or [f"x{j + 1}" for j in range(lo.size)]
    for field, a in (("xl", lo), ("xu", hi)):
        bad = ~np.isfinite(a)
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(f"{who}: {field}[{j}] (gene {names[j]!r}) must be a finite number, got {a[j]}")
    if np.any(lo > hi):
        j = int(np.argmax(lo > hi))
        raise ValueError(f"{who}: gene {names[j]!r} has xl = {lo[j]:g} > xu = {hi[j]:g} "
                         "(did you swap the lower and upper bounds?)")
    return lo, hi


class ExternalProblem:
    """A single-objective problem from its functions, behind the optimiser protocol.

    Parameters
    ----------
    objective : callable - ``objective(X) -> (n_pop,)``, minimised, on a population ``(n_pop, n_var)``
    constraints : callable or None - ``constraints(X) -> (n_pop, n_ieq)``, ``<= 0`` feasible
    xl, xu : array (n_var,) - finite bounds of every gene
    equalities : callable, optional - ``equalities(X) -> (n_pop, n_eq)``, ``= 0`` feasible,
        met within ``equality_tol`` (default :data:`EQUALITY_TOL`)
    integrality : array of bool (n_var,), optional - integer genes (default: none)
    var_names, constraint_names, equality_names : optional names (default ``x1.., g1.., h1..``)
    elementwise : bool - the functions take one design ``(n_var,)`` instead of a population
    name : str - what the suite calls the problem
    optimum : float, optional - the published minimum ``f*`` (``known_optimum``)
    optimum_x : array (n_var,) or (k, n_var), optional - published optimal design(s)
    fitness_floor : float, optional - a bound below every feasible ``-f`` (default: from a sample)
    reference_source : str, optional - where ``optimum`` comes from (kept for the report)

    The number of constraints is read from one evaluation of the box centre. What the suite
    reads: ``known_optimum``, ``optimum_fitness``, ``optimum_x``, ``optimum_set``,
    ``optimum_notes``, ``reference_source`` (module notes), ``fitness_floor``, ``baseline_x``.
    """

    objective_names: tuple[str, ...] = ("f",)
    objective_senses: tuple[int, ...] = (-1,)  # -1: minimised

    def __init__(self, objective: Callable[[np.ndarray], Any], constraints: Callable[[np.ndarray], Any] | None,
                 xl: ArrayLike, xu: ArrayLike, *, equalities: Callable[[np.ndarray], Any] | None = None,
                 integrality: ArrayLike | None = None, var_names: Sequence[str] | None = None,
                 constraint_names: Sequence[str] | None = None, equality_names: Sequence[str] | None = None,
                 elementwise: bool = False, name: str = "external", optimum: float | None = None,
                 optimum_x: ArrayLike | None = None, equality_tol: float = EQUALITY_TOL,
                 fitness_floor: float | None = None, reference_source: str | None = None) -> None:
        if not callable(objective):
            raise TypeError(f"{name}: objective must be a function of the population, got {type(objective).__name__}")
        for field, fn in (("constraints", constraints), ("equalities", equalities)):
            if fn is not None and not callable(fn):
                raise TypeError(f"{name}: {field} must be a function of the population or None, got {type(fn).__name__}")
        lo, hi = _bounds(xl, xu, var_names, name)
        integ = np.zeros(lo.size, bool) if integrality is None else np.asarray(integrality, bool)
        if integ.shape != lo.shape:
            raise ValueError(f"{name}: integrality must hold one flag per gene ({lo.size}), got shape {integ.shape}")
        model = FunctionModel(objective, constraints, equalities, elementwise)
        centre = repair_box((lo + hi) / 2, lo, hi, integ)[None, :]
        _, g, h = model(centre)
        given = "given" if optimum is not None else None
        self._setup(model, lo, hi, integ, name=name, var_names=var_names, choices=None,
                    constraint_names=constraint_names, equality_names=equality_names, n_ieq=g.shape[1],
                    n_eq=h.shape[1], optimum=optimum, optimum_x=optimum_x, equality_tol=equality_tol,
                    fitness_floor=fitness_floor, reference_source=reference_source or given)

    @classmethod
    def from_pymoo(cls, problem: Any, *, name: str | None = None, optimum: float | None = None,
                   equality_tol: float = EQUALITY_TOL, fitness_floor: float | None = None) -> ExternalProblem:
        """Any single-objective pymoo ``Problem`` (``n_obj = 1``; ``out["G"] <= 0``, ``out["H"] = 0``).

        ``known_optimum`` is ``problem.pareto_front()`` (None where pymoo has none) unless
        ``optimum`` is given; ``optimum_set`` is ``problem.pareto_set()``. Genes: continuous,
        integer where ``vtype`` is an integer (or bool) type, and for a mixed-variable problem
        (``vars``) its ``Real``, ``Integer``, ``Binary`` and ``Choice`` (categorical) variables.
        """
        missing = [k for k in ("n_var", "n_obj", "xl", "xu", "evaluate") if not hasattr(problem, k)]
        if missing:
            raise TypeError(f"from_pymoo takes a pymoo Problem (pymoo.core.problem.Problem), got "
                            f"{type(problem).__name__} without {missing}")
        label = name or type(problem).__name__.lower()
        who = f"pymoo problem {type(problem).__name__}"
        if problem.n_obj != 1:
            raise ValueError(f"{who} has n_obj = {problem.n_obj}: ExternalProblem wraps single-objective problems "
                             "(one objective to minimise); pick one objective or use a multi-objective method's own "
                             "interface")
        n_ieq, n_eq = int(getattr(problem, "n_ieq_constr", 0) or 0), int(getattr(problem, "n_eq_constr", 0) or 0)
        variables = getattr(problem, "vars", None)
        if variables is not None:
            names, lo_list, hi_list, kinds, options, casts = _pymoo_vars(variables, who)
            lo, hi = _bounds(lo_list, hi_list, names, who)
            model = PymooModel(problem, n_ieq, n_eq, names, options, casts)
            choices = tuple(None if o is None else tuple(str(v) for v in o) for o in options)
            integ = np.array([k != CONTINUOUS for k in kinds])
            kinds_given: tuple[str, ...] | None = kinds
        else:
            lo, hi = _bounds(problem.xl, problem.xu, None, who)
            if lo.size != problem.n_var:
                raise ValueError(f"{who}: n_var = {problem.n_var} but xl and xu hold {lo.size} bounds")
            vtype = getattr(problem, "vtype", None)
            dtype = (bool if isinstance(vtype, type) and issubclass(vtype, (bool, np.bool_)) else
                     int if isinstance(vtype, type) and issubclass(vtype, (int, np.integer)) else None)
            model, names, choices, kinds_given = PymooModel(problem, n_ieq, n_eq, dtype=dtype), None, None, None
            integ = np.full(lo.size, dtype is not None)
        notes: list[str] = []
        front = _published(problem, "pareto_front", notes) if optimum is None else None
        source = "given" if optimum is not None else None
        if front is not None and front.size:
            optimum, source = float(np.min(front)), f"pymoo {_version(problem)} {type(problem).__name__}.pareto_front()"
        optimum_x = _published(problem, "pareto_set", notes) if variables is None else None
        if optimum_x is not None and np.shape(np.atleast_2d(optimum_x))[-1] != lo.size:
            notes.append(f"pareto_set() has shape {np.shape(optimum_x)}, not (k, {lo.size}): not used")
            optimum_x = None
        out = cls.__new__(cls)
        out._setup(model, lo, hi, integ, name=label, var_names=names, choices=choices, kinds=kinds_given,
                   constraint_names=None, equality_names=None, n_ieq=n_ieq, n_eq=n_eq, optimum=optimum,
                   optimum_x=optimum_x, equality_tol=equality_tol, fitness_floor=fitness_floor,
                   reference_source=source, notes=notes)
        out.source_problem = problem
        return out

    def _setup(self, model: Model, xl: np.ndarray, xu: np.ndarray, integrality: np.ndarray, *, name: str,
               var_names: Sequence[str] | None, choices: tuple[tuple[str, ...] | None, ...] | None,
               constraint_names: Sequence[str] | None, equality_names: Sequence[str] | None, n_ieq: int, n_eq: int,
               optimum: float | None, optimum_x: ArrayLike | None, equality_tol: float, fitness_floor: float | None,
               reference_source: str | None, kinds: tuple[str, ...] | None = None,
               notes: list[str] | None = None) -> None:
        self.name = name
        self._model = model
        self._xl, self._xu, self._integrality = xl, xu, integrality
        for a in (xl, xu, integrality):
            a.setflags(write=False)
        n = xl.size
        self._var_names = _names(var_names, n, "x", "var_names", name)
        bad = integrality & ((xl != np.round(xl)) | (xu != np.round(xu)))
        if bad.any():
            j = int(np.argmax(bad))
            raise ValueError(f"{name}: integer gene {self._var_names[j]!r} needs integral bounds, got "
                             f"xl = {xl[j]:g}, xu = {xu[j]:g}")
        self._kinds = kinds or tuple(INTEGER if i else CONTINUOUS for i in integrality)
        self._choices = choices or (None,) * n
        self.constraint_names = (_names(constraint_names, n_ieq, "g", "constraint_names", name)
                                 + _names(equality_names, n_eq, "h", "equality_names", name))
        self.n_ieq, self.n_eq = n_ieq, n_eq
        if not (np.isfinite(equality_tol) and equality_tol >= 0):
            raise ValueError(f"{name}: equality_tol must be a finite number >= 0, got {equality_tol!r}")
        self.equality_tol = float(equality_tol)
        self.baseline_x = self.repair((xl + xu) / 2)
        self.fitness_floor = self._floor() if fitness_floor is None else float(fitness_floor)
        if not np.isfinite(self.fitness_floor):
            raise ValueError(f"{name}: fitness_floor must be a finite number, got {fitness_floor!r}")
        if optimum is not None and not np.isfinite(optimum):
            raise ValueError(f"{name}: optimum (the published f*) must be a finite number, got {optimum!r}")
        self.known_optimum = None if optimum is None else float(optimum)
        self.optimum_fitness = None if optimum is None else -float(optimum)
        self.reference_source = reference_source
        self.optimum_set = None if optimum_x is None else np.atleast_2d(np.asarray(optimum_x, dtype=float))
        if self.optimum_set is not None and self.optimum_set.shape[1] != n:
            raise ValueError(f"{name}: optimum_x must hold {n} genes per design, got shape {self.optimum_set.shape}")
        self.optimum_x = None if self.optimum_set is None else self.optimum_set[0]
        self.optimum_notes = tuple(notes or ()) + self._check_optimum()
        self.source_problem: Any = None

    # -- declaration ------------------------------------------------------------------------------
    @property
    def n_var(self) -> int:
        return int(self._xl.size)

    @property
    def xl(self) -> np.ndarray:
        return self._xl.copy()

    @property
    def xu(self) -> np.ndarray:
        return self._xu.copy()

    @property
    def integrality(self) -> np.ndarray:
        return self._integrality.copy()

    @property
    def var_names(self) -> tuple[str, ...]:
        return self._var_names

    @property
    def kinds(self) -> tuple[str, ...]:
        return self._kinds

    @property
    def choices(self) -> tuple[tuple[str, ...] | None, ...]:
        return self._choices

    def repair(self, X: ArrayLike) -> np.ndarray:
        """Clip to the bounds and round the integer and categorical genes (:func:`~mixopt.problem.design_space.repair_box`)."""
        return repair_box(X, self._xl, self._xu, self._integrality)

    def describe(self, x: ArrayLike) -> dict[str, Any]:
        """Design ``x`` by gene name (a categorical gene by its label), JSON-friendly."""
        x = np.asarray(x, dtype=float)
        return {k: (c[int(round(v - lo))] if c is not None else float(v))
                for k, v, c, lo in zip(self._var_names, x, self._choices, self._xl)}

    def __repr__(self) -> str:
        return (f"ExternalProblem({self.name!r}, n_var={self.n_var}, n_ieq={self.n_ieq}, n_eq={self.n_eq}, "
                f"known_optimum={self.known_optimum})")

    # -- evaluation ---------------------------------------------------------------------------------
    def check(self, X: ArrayLike) -> np.ndarray:
        """``X`` as a float population ``(n_pop, n_var)`` inside the box with integral integer
        genes; a ValueError naming the gene, design and value otherwise."""
        raw = np.asarray(X)
        if raw.dtype.kind not in "biuf":
            raise ValueError(f"{self.name}: a population holds numbers (genes {list(self._var_names)}), "
                             f"got an array of {raw.dtype}")
        X = raw.astype(float)
        if X.ndim != 2 or X.shape[1] != self.n_var:
            raise ValueError(f"{self.name}: a population must have shape (n_pop, {self.n_var}) with genes "
                             f"{list(self._var_names)}, got shape {X.shape}")
        tol = BOUND_RTOL * np.maximum(1.0, np.abs(self._xu))
        for mask, word in ((~np.isfinite(X), "must be finite"), (X < self._xl - tol, "is below its lower bound"),
                           (X > self._xu + tol, "is above its upper bound"),
                           (self._integrality & (np.abs(X - np.round(X)) > BOUND_RTOL), "must be an integer")):
            if mask.any():
                r, c = np.argwhere(mask)[0]
                raise ValueError(f"{self.name}: gene {self._var_names[c]!r} (column {c}) of design {r} {word} "
                                 f"(bounds [{self._xl[c]:g}, {self._xu[c]:g}]), got {X[r, c]:g}")
        return X

    def _constraints(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(f, constraints)``: the objective and every constraint column, ``<= 0`` feasible."""
        f, g, h = self._model(X)
        n = len(X)
        g = _columns(g, n, f"{self.name}: the inequality constraints", self.n_ieq)
        h = _columns(h, n, f"{self.name}: the equality constraints", self.n_eq)
        return np.asarray(f, dtype=float).reshape(n), np.hstack([g, np.abs(h) - self.equality_tol])

    def evaluate(self, X: ArrayLike) -> Evaluation:
        """Evaluate a population ``(n_pop, n_var)`` (the module docstring gives the rules)."""
        X = self.check(X)
        f, constraints = self._constraints(X)
        raw = -f
        nonfinite = np.where(np.isfinite(f), 0.0, NAN_VIOLATION)
        # clipped up to just above the floor: a feasible design stays above floor - violation whatever its f
        lowest = np.nextafter(self.fitness_floor, np.inf)
        fit, feasible, violation = penalised(np.maximum(raw, lowest), constraints, self.fitness_floor, nonfinite)
        return Evaluation(X, f[:, None], constraints, fit, raw, feasible, violation,
                          constraint_names=self.constraint_names)

    def _floor(self) -> float:
        """:data:`FLOOR_SPREADS` central spreads of ``-f`` below its low percentile, over the seeded box sample."""
        rng = np.random.default_rng(FLOOR_SEED)
        X = self.repair(self._xl + rng.random((FLOOR_SAMPLES, self.n_var)) * (self._xu - self._xl))
        f, _ = self._constraints(X)
        raw = -f[np.isfinite(f)]
        if raw.size == 0:
            raise ValueError(f"{self.name}: the objective is not finite at any of {FLOOR_SAMPLES} designs sampled over "
                             "the box, so no fitness floor can be placed; check the objective or give fitness_floor")
        low, high = np.percentile(raw, [FLOOR_TAIL_PCT, 100.0 - FLOOR_TAIL_PCT])
        return float(low - FLOOR_SPREADS * (high - low))

    def _check_optimum(self) -> tuple[str, ...]:
        """Notes on a published optimum that its own design does not reproduce."""
        if self.optimum_set is None:
            return ()
        try:
            ev = self.evaluate(self.optimum_set)
        except ValueError as e:
            return (f"the published optimal design cannot be evaluated: {e}",)
        notes = []
        if not ev.feasible.any():
            notes.append(f"the published optimal design is infeasible: violation {ev.violation.min():.3g}")
        if self.known_optimum is not None:
            f = float(ev.objectives[np.argmin(ev.violation), 0])
            gap = abs(f - self.known_optimum) / max(abs(self.known_optimum), np.finfo(float).tiny)
            if gap > REFERENCE_RTOL:
                notes.append(f"f = {f:.10g} at the published optimal design, not the published optimum "
                             f"{self.known_optimum:.10g} (relative gap {gap:.2g})")
        return tuple(notes)


def _version(problem: Any) -> str:
    """The version of the package that defines ``problem`` (pymoo's, for its own problems)."""
    return str(getattr(sys.modules.get(type(problem).__module__.partition(".")[0]), "__version__", "(version unknown)"))


def _names(given: Sequence[str] | None, n: int, prefix: str, field: str, who: str) -> tuple[str, ...]:
    if given is None:
        return tuple(f"{prefix}{j + 1}" for j in range(n))
    names = tuple(str(k) for k in given)
    if len(names) != n or len(set(names)) != n:
        raise ValueError(f"{who}: {field} must be {n} distinct names, got {list(names)}")
    return names


def _published(problem: Any, what: str, notes: list[str]) -> np.ndarray | None:
    """pymoo's ``problem.pareto_front()`` or ``pareto_set()`` as a float array, None where it has none."""
    fn = getattr(problem, what, None)
    if fn is None:
        return None
    try:
        value = fn()
    except Exception as e:  # noqa: BLE001 - a problem whose reference fails is still a problem: say why, go on
        notes.append(f"{what}() raised {type(e).__name__}: {e}")
        return None
    return None if value is None else np.asarray(value, dtype=float)


def _pymoo_vars(variables: dict[str, Any], who: str) -> tuple[tuple[str, ...], list[float], list[float],
                                                              tuple[str, ...], tuple[tuple[Any, ...] | None, ...],
                                                              tuple[type, ...]]:
    """A mixed-variable problem's ``vars`` as names, bounds, kinds, choice options and casts."""
    rows: list[tuple[str, float, float, str, tuple[Any, ...] | None, type]] = []
    for k, var in variables.items():
        kind, opts, b = type(var).__name__, getattr(var, "options", None), getattr(var, "bounds", None)
        if kind == "Choice" and opts is not None and len(opts):
            rows.append((str(k), 0.0, float(len(opts) - 1), CATEGORICAL, tuple(opts), object))
        elif kind == "Binary":
            rows.append((str(k), 0.0, 1.0, INTEGER, None, bool))
        elif kind in ("Real", "Integer"):
            if b is None or len(b) != 2 or b[0] is None or b[1] is None:
                raise ValueError(f"{who}: variable {k!r} ({kind}) has no bounds: bounds = {b!r}")
            real = kind == "Real"
            rows.append((str(k), float(b[0]), float(b[1]), CONTINUOUS if real else INTEGER, None, float if real else int))
        else:
            raise ValueError(f"{who}: variable {k!r} is a {kind}{' without options' if kind == 'Choice' else ''}; "
                             "ExternalProblem takes Real, Integer, Binary and Choice (with options) variables")
    names, lo, hi, kinds, options, casts = zip(*rows) if rows else ((),) * 6
    return tuple(names), list(lo), list(hi), tuple(kinds), tuple(options), tuple(casts)
