"""Layer 6 contract: one run record, one history, one entry point, helpers for the adapters.

The problem protocol and the optimiser signature are in :mod:`mixopt.optimisers.protocol`.
:func:`run` checks the problem against the protocol, wraps it in a
:class:`~mixopt.optimisers.protocol.BudgetedProblem` (every evaluation counted, never beyond
the budget, the time inside ``evaluate`` measured) and calls the method. A method is named

* as registered with :func:`register` (the built-in ``ga``, ``pso``, ``de``, ``sqp``,
  ``nsga2``; the adapters ``pymoo:GA`` ... of :data:`PEER_METHODS`), or
* ``"package.module:function"``: the module is imported when the method is first used, in
  whichever process runs it (a process pool or a Dask worker receives only the name), and
  either registers that name on import or holds ``function``, an optimiser with the
  protocol's signature.

Every run returns a :class:`RunRecord` whose field names follow ``scipy.optimize`` where one
exists (``x``, ``fun``, ``success``, ``status``, ``message``, ``nfev``, ``njev``, ``nit``).
"""

from __future__ import annotations

import importlib
import json
import random
import time
import types
import weakref
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, TypeVar

import numpy as np
from numpy.typing import ArrayLike

from ..problem.problem import Evaluation
from .protocol import BudgetedProblem, Describable, EvaluationLike, Problem, check_problem, preserved_global_rng

#: what ``rng`` may be: an int seed, a Generator, or None (fresh entropy)
Seed = int | np.random.Generator | None
_F = TypeVar("_F", bound=Callable[..., Any])

#: Default budget of every stochastic optimiser: population 100 x 150 generations (paper).
DEFAULT_BUDGET = 15_000

STATUS_SUCCESS = 0  # finished its budget or converged
STATUS_MAX_ITER = 1  # a solver's iteration limit was hit before convergence
STATUS_FAILED = 2  # solver reported failure (e.g. infeasible, restoration failed)
STATUS_ERROR = 3  # an exception was raised; ``message`` holds it
STATUS_STOPPED = 4  # the callback asked to stop


@dataclass
class History:
    """Per-generation (or per-iteration) history, one entry per generation."""

    gen: list[int] = field(default_factory=list)
    nfev: list[int] = field(default_factory=list)  # evaluations used so far
    best: list[float] = field(default_factory=list)  # best-so-far penalised fitness
    mean: list[float] = field(default_factory=list)  # mean penalised fitness of the population
    extra: dict[str, list[float]] = field(default_factory=dict)  # method-specific columns

    def record(self, gen: int, nfev: int, best: float, mean: float, **extra: float) -> None:
        self.gen.append(int(gen))
        self.nfev.append(int(nfev))
        self.best.append(float(best))
        self.mean.append(float(mean))
        for k, v in extra.items():
            self.extra.setdefault(k, []).append(float(v))


@dataclass
class RunRecord:
    """The result of one optimiser run (scipy-like names, JSON-serialisable)."""

    method: str
    seed: int | None
    x: list[float]  # best gene vector
    fitness: float  # penalised fitness of x (maximised)
    fitness_raw: float  # weighted-sum fitness of x
    feasible: bool
    violation: float
    objectives: dict[str, float]
    constraints: dict[str, float]
    design: dict[str, Any]  # decoded design (human-readable), when the problem can decode
    history: History
    nfev: int  # function (population-member) evaluations
    njev: int  # gradient evaluations (0 for derivative-free methods)
    nit: int  # generations / iterations
    wall_time_s: float
    status: int
    success: bool
    message: str
    options: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)  # method-specific results (e.g. a Pareto front)
    eval_time_s: float = float("nan")  # time spent inside problem.evaluate (of wall_time_s)

    #: fields that depend on the machine's speed, not on the seed
    TIMING_FIELDS = ("wall_time_s", "eval_time_s")

    @property
    def fun(self) -> float:
        """scipy convention: the minimised value (= -fitness)."""
        return -self.fitness

    def to_json(self) -> dict[str, Any]:
        d = asdict(self)
        out: dict[str, Any] = json.loads(json.dumps(d, default=_jsonable))
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> RunRecord:
        d = dict(d)
        d["history"] = History(**d["history"])
        return cls(**d)


def _jsonable(v: object) -> object:
    if isinstance(v, (np.floating, np.integer)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, np.bool_):
        return bool(v)
    raise TypeError(f"not JSON-serialisable: {type(v).__name__}")


def generators(rng: int | np.random.Generator | None) -> tuple[np.random.Generator, random.Random]:
    """A numpy Generator and a ``random.Random`` drawn from it (for libraries that need one)."""
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    return gen, random.Random(int(gen.integers(2**63 - 1)))


def best_record(problem: Problem, method: str, seed: int | None, x_best: ArrayLike, history: History, *, nfev: int,
                njev: int, nit: int, wall: float, status: int, message: str, options: dict[str, Any],
                extra: dict[str, Any] | None = None) -> RunRecord:
    """Fill a :class:`RunRecord` for ``x_best``.

    On a :class:`~mixopt.optimisers.protocol.BudgetedProblem` (what :func:`run` hands every method) the evaluation of
    ``x_best`` comes from the counter's cache when the method evaluated it (always, for the
    built-in methods and the adapters), and is counted otherwise; ``nfev`` and
    ``eval_time_s`` are the counter's. A record whose ``nfev`` is below the budget says so
    in its ``message``. ``nfev`` given by a gradient method counts its solver's calls of the
    CasADi graph and is kept (its ``problem.evaluate`` calls are in ``extra["n_evaluate"]``).
    """
    x_best = np.asarray(x_best, float)
    extra = dict(extra or {})
    ev: EvaluationLike | None = problem.lookup(x_best) if isinstance(problem, BudgetedProblem) else None
    if ev is None:
        ev = problem.evaluate(x_best[None, :])
    eval_time = float("nan")
    if isinstance(problem, BudgetedProblem):
        eval_time = problem.eval_time_s
        if njev == 0:  # derivative-free: every design the method evaluated, the counter's count
            nfev = problem.nfev
        else:
            extra["n_evaluate"] = problem.nfev
        if nfev < problem.budget and status == STATUS_SUCCESS:
            message = f"{message}; used {nfev} of the budget of {problem.budget} evaluations"
    design: dict[str, Any] = problem.describe(x_best) if isinstance(problem, Describable) else {}
    return RunRecord(method, None if seed is None else int(seed), [float(v) for v in x_best],
                     float(ev.fitness[0]), float(ev.fitness_raw[0]), bool(ev.feasible[0]), float(ev.violation[0]),
                     {k: float(v) for k, v in zip(problem.objective_names, np.atleast_2d(ev.objectives)[0])},
                     {k: float(v) for k, v in zip(problem.constraint_names, np.atleast_2d(ev.constraints)[0])},
                     design, history, int(nfev), int(njev), int(nit), float(wall), int(status),
                     status in (STATUS_SUCCESS,), message, options, extra, eval_time)


class ProblemCache:
    """Objects built for a problem (CasADi functions, solvers), the last ``size`` per problem.

    ``get(problem, key, build)`` returns the cached value or ``build()``'s, least recently used
    first out. Keyed weakly by the problem (the one a :class:`~mixopt.optimisers.protocol.BudgetedProblem` wraps, so that
    every run on one problem shares them): a problem that goes away takes its solvers along.
    Each method keeps its own cache, so one method's solvers never evict another's.
    """

    def __init__(self, size: int):
        self.size = int(size)
        # the values are whatever each method builds (CasADi functions, solvers, tuples of them): Any
        self._by_problem: weakref.WeakKeyDictionary[object, OrderedDict[Hashable, Any]] = weakref.WeakKeyDictionary()

    def get(self, problem: object, key: Hashable, build: Callable[[], Any]) -> Any:
        while isinstance(problem, BudgetedProblem):  # run() wraps the problem anew for every run
            problem = problem.problem
        cache = self._by_problem.setdefault(problem, OrderedDict())
        if key in cache:
            cache.move_to_end(key)
            return cache[key]
        cache[key] = value = build()
        while len(cache) > self.size:
            cache.popitem(last=False)
        return value


# -- helpers shared by the adapters -------------------------------------------------------------
def seed_of(rng: object) -> int | None:
    """The seed to put in a run record: the int given, or None for a Generator / None."""
    if rng is None or isinstance(rng, np.random.Generator):
        return None
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return int(rng)
    raise TypeError(f"rng must be an int seed, a numpy.random.Generator or None, got {type(rng).__name__}")


def resolve_options(method: str, defaults: dict[str, Any], given: Mapping[str, Any]) -> dict[str, Any]:
    """``defaults`` updated with ``given``; an unknown option raises TypeError naming it."""
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise TypeError(f"{method}: unknown option(s) {unknown}; valid options: {sorted(defaults)}")
    return {**defaults, **given}


def check_positive_int(method: str, name: str, value: Any, minimum: int = 1) -> int:
    if isinstance(value, bool) or int(value) != value or value < minimum:
        raise ValueError(f"{method}: option {name!r} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def check_probability(method: str, name: str, value: Any) -> float:
    if not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{method}: option {name!r} must be a probability in [0, 1], got {value!r}")
    return float(value)


def jsonable_options(opts: Mapping[str, Any]) -> dict[str, Any]:
    """Options as recorded in a run record: callables (a ``map``) by name, arrays as lists."""
    out: dict[str, Any] = {}
    for k, v in opts.items():
        if callable(v):
            v = f"{getattr(v, '__module__', '')}.{getattr(v, '__qualname__', type(v).__name__)}".lstrip(".")
        elif isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out


def bounds(problem: Problem) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(xl, xu, integrality)`` as float, float and bool arrays, checked."""
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    integ = np.asarray(problem.integrality, bool)
    if xl.shape != xu.shape or xl.shape != integ.shape or np.any(xl > xu):
        raise ValueError(f"problem bounds must be two arrays of the same length with xl <= xu "
                         f"(did you swap the lower and upper bounds?), got xl={xl!r}, xu={xu!r}")
    return xl, xu, integ


def repair(problem: Problem, X: ArrayLike) -> np.ndarray:
    """``problem.repair(X)``: clip to the bounds and round the integer and categorical genes
    (``evaluate`` raises on out-of-bound or non-integral ones)."""
    return problem.repair(X)


def uniform_population(problem: Problem, n: int, gen: np.random.Generator) -> np.ndarray:
    """``n`` designs drawn uniformly: continuous genes in ``[xl, xu]``, integer genes uniform
    over their values."""
    xl, xu, integ = bounds(problem)
    X: np.ndarray = xl + gen.random((n, len(xl))) * (xu - xl)
    if integ.any():
        X[:, integ] = gen.integers(xl[integ].astype(int), xu[integ].astype(int) + 1, size=(n, int(integ.sum())))
    return X


def evaluate_population(problem: Problem, X: ArrayLike, map_fn: Callable[..., Iterable[EvaluationLike]] | None = None,
                        chunks: int = 1) -> Evaluation:
    """Evaluate a population. Default: one ``problem.evaluate`` call for all of ``X``.

    ``map_fn`` (``map``, ``multiprocessing.Pool.map``, a Dask client's map...) is the hook for
    parallel evaluation: ``X`` is split into ``chunks`` blocks and ``map_fn(problem.evaluate,
    blocks)`` evaluates them. The evaluation is a pure function of the genes, so results are
    identical, bit for bit, serial or parallel. Whatever record the problem returns, the
    result is the problem layer's :class:`~mixopt.problem.problem.Evaluation`.
    """
    X = np.asarray(X, float)
    if map_fn is None or chunks <= 1 or len(X) <= 1:
        return Evaluation.of(problem.evaluate(X))
    if isinstance(problem, BudgetedProblem):  # count here; the wrapped problem goes to the workers
        return Evaluation.concat(Evaluation.of(ev) for ev in problem.evaluate_blocks(X, map_fn, chunks))
    blocks = [b for b in np.array_split(X, min(int(chunks), len(X))) if len(b)]
    return Evaluation.concat(Evaluation.of(ev) for ev in map_fn(problem.evaluate, blocks))


def with_random(fn: types.FunctionType, rnd: random.Random) -> types.FunctionType:
    """A copy of a library function (a DEAP operator) that draws from ``rnd``.

    DEAP's operators call the module-level ``random`` functions. Rather than seeding that
    global stream, the copy gets its own globals in which ``random`` is the run's
    ``random.Random``: the library's code runs unchanged, nothing global is touched, and two
    runs with the same seed (in threads or processes) draw the same numbers.
    """
    g = dict(fn.__globals__)
    g["random"] = rnd
    out = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    out.__kwdefaults__ = fn.__kwdefaults__
    out.__doc__ = fn.__doc__
    return out


class Stopwatch:
    """Wall time of a run (``time.perf_counter``)."""

    def __init__(self) -> None:
        self._clock = time.perf_counter
        self.t0 = self._clock()

    @property
    def elapsed(self) -> float:
        return self._clock() - self.t0


_METHODS: dict[str, Callable[..., RunRecord]] = {}


def register(name: str) -> Callable[[_F], _F]:
    """Decorator: register an optimiser (the signature of :mod:`~mixopt.optimisers.protocol`)
    under ``name``. For a method that must run in other processes too, name it
    ``"package.module:anything"`` after the module that registers it, or pass
    ``"package.module:function"`` without registering (see :func:`resolve`)."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"register: the method name must be a non-empty string, got {name!r}")

    def deco(fn: _F) -> _F:
        _METHODS[name] = fn
        return fn
    return deco


#: modules that register the built-in methods (imported on first use, so that importing
#: mixopt does not import DEAP or build solver graphs)
BUILTIN_MODULES = ("ga", "pso", "de", "sqp", "nsga2", "ipopt_enum", "minlp", "memetic")

#: library prefix of an adapter name -> the module that registers its adapters
PEER_MODULES = {"pymoo": "peers.with_pymoo", "pygmo": "peers.with_pygmo", "cma": "peers.with_cma",
                "nevergrad": "peers.with_nevergrad", "optuna": "peers.with_optuna", "nlopt": "peers.with_nlopt",
                "egobox": "peers.with_egobox"}

#: the adapters to other libraries (install with ``pip install 'mixopt[peers]'``)
PEER_METHODS = ("pymoo:GA", "pymoo:DE", "pymoo:PSO", "pymoo:MixedVariableGA", "pymoo:CMAES", "pygmo:sade",
                "pygmo:pso_gen", "pygmo:ihs", "pygmo:gaco", "cma:bipop", "nevergrad:NGOpt", "optuna:TPE",
                "optuna:CmaEs", "optuna:NSGAII", "nlopt:ISRES", "nlopt:COBYLA", "nlopt:MMA", "nlopt:SLSQP",
                "egobox:Egor")


def _load_builtins() -> None:
    # By name, not by an import statement that tests/test_architecture.py could see: every
    # built-in module imports this one (``register``, the run-record kit), so importing them
    # here, at module level or in this function, would be an import circle, and at module
    # level it would load DEAP and the solvers on ``import mixopt.optimisers``. The edge is
    # declared instead, in BUILTIN_MODULES, which mixopt.harness.code_versions reads from this
    # file's source (REGISTRY_TABLES) to hash each method's own module.
    for mod in BUILTIN_MODULES:
        try:
            importlib.import_module(f"{__package__}.{mod}")
        except ModuleNotFoundError as e:
            if e.name != f"{__package__}.{mod}":
                raise


def methods() -> tuple[str, ...]:
    """The built-in methods, the adapters (:data:`PEER_METHODS`) and every registered name."""
    _load_builtins()
    return tuple(sorted(set(_METHODS) | set(PEER_METHODS)))


def resolve(method: str) -> Callable[..., RunRecord]:
    """The optimiser function named ``method`` (importing its module first if need be).

    ``"lib:Name"`` with ``lib`` in :data:`PEER_MODULES` imports that adapter module;
    ``"package.module:function"`` imports ``package.module`` (which may register the name)
    and otherwise takes its attribute ``function``. Raises ValueError for an unknown name.
    """
    if not isinstance(method, str):
        raise ValueError(f"method must be a string, got {type(method).__name__}")
    _load_builtins()
    if method in _METHODS:
        return _METHODS[method]
    if ":" in method:
        prefix, _, attr = method.partition(":")
        target = f"{__package__}.{PEER_MODULES[prefix]}" if prefix in PEER_MODULES else prefix
        try:
            with preserved_global_rng():  # some libraries draw from or seed the global streams on import
                module = importlib.import_module(target)
        except ModuleNotFoundError as e:
            hint = " (pip install 'mixopt[peers]')" if prefix in PEER_MODULES else ""
            raise ValueError(f"method {method!r}: cannot import {e.name!r}{hint}") from e
        if method in _METHODS:
            return _METHODS[method]
        fn = vars(module).get(attr)
        if isinstance(fn, types.FunctionType) or (callable(fn) and not isinstance(fn, type)):
            return fn
        raise ValueError(f"method {method!r}: module {target!r} neither registers {method!r} nor defines a "
                         f"function {attr!r}")
    raise ValueError(f"unknown method {method!r}; available: {list(methods())}, or 'package.module:function'")


def run(problem: Problem, method: str, *, budget: int = DEFAULT_BUDGET, seconds: float | None = None,
        rng: Seed = None, callback: Callable[[History], bool] | None = None, **options: Any) -> RunRecord:
    """Run ``method`` on ``problem`` with an evaluation ``budget`` and randomness from ``rng``.

    ``problem``: follows :class:`~mixopt.optimisers.protocol.Problem` (checked).
    ``method``: a registered name or ``"package.module:function"`` (see :func:`resolve`).
    ``budget``: evaluations, or evaluation-equivalents for the gradient methods given a
    ``cost_ratio``.
    ``seconds``: a wall-time budget as well (None: none). The run ends at the first check after
    it runs out: the callback point of every method (once per generation or solve) and, for the
    gradient methods, each model evaluation inside a solve. Such a run ends with the status of
    a spent budget, and ``extra["wall_budget"]`` says the clock ended it.
    ``rng``: an int seed or a ``numpy.random.Generator`` (no global seeding anywhere).
    ``callback(history) -> bool``: called once per generation; returning True stops the run.
    ``options``: method settings (see each method's docstring); unknown ones raise.

    The record is checked against the counter (:func:`check_record`): a record whose fitness or
    ``nfev`` is not what the counter saw raises :class:`RecordMismatch`.
    """
    fn = resolve(method)
    if isinstance(budget, bool) or int(budget) != budget or budget < 1:
        raise ValueError(f"budget must be a positive integer, got {budget!r}")
    if seconds is not None and not (isinstance(seconds, (int, float)) and not isinstance(seconds, bool)
                                    and np.isfinite(seconds) and seconds > 0):
        raise ValueError(f"seconds must be a positive number of wall seconds or None, got {seconds!r}")
    counted = BudgetedProblem(check_problem(problem), int(budget))
    if seconds is None:
        return declared(method, check_record(counted, fn(counted, budget=int(budget), rng=rng, callback=callback,
                                                         **options)))
    counted.deadline = time.perf_counter() + float(seconds)
    asked = [False]

    def timed(history: History) -> bool:
        asked[0] = asked[0] or bool(callback is not None and callback(history))
        return asked[0] or counted.out_of_time

    rec = fn(counted, budget=int(budget), rng=rng, callback=timed, **options)
    if counted.out_of_time and not asked[0]:
        rec.extra["wall_budget"] = {"seconds": float(seconds), "spent": True}
        if rec.status == STATUS_STOPPED:  # stopped by the clock: a spent budget, not a user's stop
            rec.status = STATUS_SUCCESS if rec.feasible else STATUS_FAILED
            rec.success = rec.status == STATUS_SUCCESS
        rec.message = f"{rec.message}; wall budget of {seconds:g} s spent"
    return declared(method, check_record(counted, rec))


#: how each built-in method treats the constraints: ``penalty`` (it maximises the protocol's
#: penalised fitness), ``native`` (its own rule: NSGA-II's constrained domination, or a
#: library's handling), ``exact`` (a gradient method: the constraint functions and their
#: derivatives); the library adapters declare theirs in their records (``peers.finish``)
CONSTRAINT_HANDLING = {"ga": "penalty", "pso": "penalty", "de": "penalty", "nsga2": "native", "sqp": "exact",
                       "ipopt-enum": "exact", "minlp": "exact", "memetic": "penalty+exact"}


def declared(method: str, rec: RunRecord) -> RunRecord:
    """``rec`` with ``extra["constraint_handling"]``: the method's own declaration, else
    :data:`CONSTRAINT_HANDLING`'s, else ``"undeclared"`` (a plug-in that says nothing)."""
    rec.extra.setdefault("constraint_handling", CONSTRAINT_HANDLING.get(method, "undeclared"))
    return rec


class RecordMismatch(ValueError):
    """A method's run record disagrees with what its counter saw (:func:`check_record`)."""


def check_record(counted: BudgetedProblem, rec: RunRecord) -> RunRecord:
    """``rec`` if it agrees with the counter the method ran against, else :class:`RecordMismatch`.

    The record's design ``x`` is re-evaluated (served from the counter's cache when the method
    evaluated it, as :func:`best_record` ensures; otherwise evaluated outside the budget) and
    must have the fitness the record claims (a finite one); its ``nfev`` (a gradient method's:
    ``extra["n_evaluate"]``, since its ``nfev`` counts solver calls) must be the number of
    designs the counter evaluated. A record built by hand that claims what was never
    evaluated is refused, whatever method wrote it."""
    if not isinstance(rec, RunRecord):
        raise RecordMismatch(f"a method returns a RunRecord (mixopt.optimisers.base.best_record), got "
                             f"{type(rec).__name__}")
    who = f"method {rec.method!r}"
    x = np.asarray(rec.x, float)
    if x.shape != (counted.n_var,):
        raise RecordMismatch(f"{who}: the record's x has shape {x.shape}, the problem has {counted.n_var} genes")
    ev: EvaluationLike | None = counted.lookup(x)
    if ev is None:
        try:
            ev = counted.problem.evaluate(x[None, :])
        except Exception as e:  # noqa: BLE001 - any failure to evaluate the claim is the record's fault
            raise RecordMismatch(f"{who}: the record's x cannot be evaluated ({type(e).__name__}: {e})") from None
    f = float(np.ravel(ev.fitness)[0])
    if not np.isfinite(rec.fitness) or not np.isfinite(f):
        raise RecordMismatch(f"{who}: fitness {rec.fitness!r} of the record (its x evaluates to {f!r}); a run's "
                             "fitness must be finite")
    if not np.isclose(rec.fitness, f, rtol=1e-9, atol=1e-12):
        raise RecordMismatch(f"{who}: the record claims fitness {rec.fitness!r}, but its x evaluates to {f!r}")
    claimed = rec.nfev if rec.njev == 0 else rec.extra.get("n_evaluate")
    if claimed != counted.nfev:
        what = "nfev" if rec.njev == 0 else 'extra["n_evaluate"]'
        raise RecordMismatch(f"{who}: the record claims {what} = {claimed!r}, but the counter saw {counted.nfev} "
                             "evaluated designs")
    return rec
