"""Adapters to other optimiser libraries, one module per library, registered as ``"lib:Name"``.

=========================  =========================================================  ==================  ========================
method                     library algorithm (its defaults unless said)               constraints         material genes
=========================  =========================================================  ==================  ========================
``pymoo:GA``               ``pymoo.algorithms.soo.nonconvex.ga.GA``                   penalty, native     rounded (box +-0.5)
``pymoo:DE``               ``pymoo.algorithms.soo.nonconvex.de.DE``                   penalty, native     rounded (box +-0.5)
``pymoo:PSO``              ``pymoo.algorithms.soo.nonconvex.pso.PSO``                 penalty, native     rounded (box +-0.5)
``pymoo:MixedVariableGA``  ``pymoo.core.mixed.MixedVariableGA``                       penalty, native     ``Choice`` / ``Integer``
``pymoo:CMAES``            ``pymoo.algorithms.soo.nonconvex.cmaes.CMAES``             penalty, native     rounded (box +-0.5)
``pygmo:sade``             ``pygmo.sade`` (jDE), tolerances off                       penalty             rounded (box +-0.5)
``pygmo:pso_gen``          ``pygmo.pso_gen``                                          penalty             rounded (box +-0.5)
``pygmo:ihs``              ``pygmo.ihs`` (improved harmony search)                    penalty, native     integer (``get_nix``)
``pygmo:gaco``             ``pygmo.gaco`` (extended ant colony)                       penalty, native     integer (``get_nix``)
``cma:bipop``              ``cma.fmin2(..., restarts=9, bipop=True)``                 penalty, native     ``integer_variables``
``nevergrad:NGOpt``        ``nevergrad.optimizers.NGOpt``                             penalty, native     ``Choice`` / integer
``optuna:TPE``             ``optuna.samplers.TPESampler``                             penalty, native     ``suggest_categorical``
``optuna:CmaEs``           ``optuna.samplers.CmaEsSampler`` (needs ``cmaes``)         penalty             ``suggest_categorical``
``optuna:NSGAII``          ``optuna.samplers.NSGAIISampler``                          penalty, native     ``suggest_categorical``
``nlopt:ISRES``            ``nlopt.GN_ISRES``                                         penalty, native     rounded (box +-0.5)
``nlopt:COBYLA``           ``nlopt.LN_COBYLA`` per assignment, multistart             penalty, native     enumerated
``nlopt:MMA``              ``nlopt.LD_MMA`` per assignment, CasADi or FD gradients    exact (FD: native)  enumerated
``nlopt:SLSQP``            ``nlopt.LD_SLSQP`` per assignment, CasADi or FD gradients  exact (FD: native)  enumerated
``egobox:Egor``            ``egobox.Egor`` (EGO, kriging)                             penalty, native     ``XType.ENUM`` / INT
=========================  =========================================================  ==================  ========================

**Constraint handling** is declared in every record, ``extra["constraint_handling"]``, one of
:data:`CONSTRAINT_HANDLING`: ``"penalty"`` (the library minimises ``-fitness``, the protocol's
penalised scalar), ``"native"`` (the library gets the unpenalised ``-fitness_raw`` and the
constraints ``g <= 0`` and treats them its own way) or ``"exact"`` (a gradient method that
imposes the constraints of the problem's CasADi model, with its exact derivatives). Every
adapter whose library handles constraints itself takes ``constraints="penalty"`` (the
default, as every adapter before) or ``constraints="native"`` (:data:`NATIVE_METHODS`):
pymoo's algorithms (``n_ieq_constr``, ``out["G"]``), pygmo's ihs and gaco (``get_nic``),
cma's BIPOP (``cma.ConstrainedFitnessAL``), nevergrad (``tell``'s ``constraint_violation``),
optuna's TPE and NSGA-II (``Trial.set_constraint``, which replaces ``constraints_func`` in
optuna 5), NLopt's ISRES and COBYLA (``add_inequality_mconstraint``) and egobox (its
constraint surrogates). The others (pygmo's sade and pso_gen, optuna's CMA-ES: their
libraries refuse or ignore constraints) take ``"penalty"`` only, and a ``"native"`` raises.
The NLopt gradient methods always pass the constraints to NLopt (``"exact"`` on the CasADi
model, ``"native"`` on finite differences).

The protocol's penalty (a feasible design keeps its fitness, an infeasible one scores a
floor minus its violation) orders designs as Deb's feasibility rules do, so a library whose
own handling is those rules (pymoo's GA, DE, PSO and mixed-variable GA: feasibility first,
then the objective, then the violation) makes the same choices under both, up to the
protocol's feasibility tolerance.

Every adapter does the same few things (this module):

* the library sees an objective that repairs (:meth:`Problem.repair`) and evaluates through
  the run's :class:`~mixopt.optimisers.protocol.BudgetedProblem`: whole populations in one
  call where the library hands over populations, one design at a time where it does not
  (pygmo's sade and ihs, nevergrad);
* the budget is the counter's: the library's own limit is set to it (or above it), and the
  counter stops the library, by :class:`BudgetExhausted`, at exactly ``budget``
  evaluations; a library that stops earlier by its own convergence test is recorded as such
  (``"used n of the budget"`` in the message);
* the best design is the counter's best evaluated design (whatever the library reports), so
  every record is measured the same way;
* the history gets one entry per ``population`` evaluations (best so far, mean of those
  evaluations), and the user's callback is called after each (True stops the run);
* the seed goes to the library's own seed; the global ``random`` and ``numpy.random``
  states are restored afterwards (pymoo and cma seed the global numpy stream).

Material genes are unordered categories. Where a library has choice variables (pymoo's
mixed-variable GA, nevergrad) they are choices over the material keys; integer variables
(pygmo's ihs and gaco, cma) impose an order; the others search the box widened by half a
category on each side (a hair inside) and are evaluated at the rounded value, as scipy's
DE does.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

import numpy as np

from ..base import STATUS_ERROR, STATUS_STOPPED, STATUS_SUCCESS, History, Stopwatch, best_record, bounds, jsonable_options
from ..protocol import BudgetedProblem, BudgetExhausted

__all__ = ["CONSTRAINT_HANDLING", "NATIVE_METHODS", "Objective", "StopRun", "constraint_option", "finish", "library_seed",
           "widened_bounds"]

#: how a method treats the constraints (``extra["constraint_handling"]`` of its record)
CONSTRAINT_HANDLING = ("penalty", "native", "exact")

#: the adapters that take ``constraints="native"`` (the library's own constraint handling)
NATIVE_METHODS = ("pymoo:GA", "pymoo:DE", "pymoo:PSO", "pymoo:MixedVariableGA", "pymoo:CMAES", "pygmo:ihs",
                  "pygmo:gaco", "cma:bipop", "nevergrad:NGOpt", "optuna:TPE", "optuna:NSGAII", "nlopt:ISRES",
                  "nlopt:COBYLA", "egobox:Egor")

_EDGE = 0.5 - 1e-9  # half-width of a category's interval, a hair inside


class StopRun(Exception):
    """Raised inside the objective when the user's callback asks to stop."""


def constraint_option(method: str, value, allowed=("penalty", "native")) -> str:
    """The ``constraints`` option checked: one of ``allowed`` (a ValueError names the others)."""
    if value not in allowed:
        raise ValueError(f"{method}: option 'constraints' must be one of {allowed}, got {value!r} (see "
                         "mixopt.optimisers.peers: 'penalty' is the protocol's penalised fitness, 'native' the "
                         "library's own constraint handling)")
    return str(value)


def library_seed(rng) -> int:
    """An int seed for a library (< 2**31, for every library's seed type) from the run's ``rng``."""
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    return int(gen.integers(2**31 - 1))


def widened_bounds(problem) -> tuple[np.ndarray, np.ndarray]:
    """The box with every integer or categorical gene widened by half a category each side."""
    xl, xu, integ = bounds(problem)
    return xl - _EDGE * integ, xu + _EDGE * integ


class Objective:
    """What the library calls: repair, evaluate through the counter, keep the history.

    ``fitness(X)`` returns the penalised fitness (maximised) of ``X`` ``(n, n_var)``,
    ``native(X)`` the unpenalised ``-fitness_raw`` (minimised) and the constraints ``(n,
    n_constr)`` (``<= 0`` feasible), ``evaluate(X)`` the whole evaluation record; every
    ``step`` evaluations one history entry is recorded and ``callback(history)`` called. A
    population larger than what is left of the budget is cut to it (so a strict counter is
    spent exactly too) and :class:`BudgetExhausted` raised after its evaluation.
    """

    def __init__(self, problem: BudgetedProblem, step: int, callback=None):
        self.problem = problem
        self.step = max(int(step), 1)
        self.callback = callback
        self.history = History()
        self.stopped = False
        self._sum, self._n = 0.0, 0  # fitness sum and count since the last history entry

    def evaluate(self, X):
        """The evaluation record of ``X`` (repaired), counted and kept in the history."""
        if self.stopped:
            raise StopRun("stopped by the callback")
        X = self.problem.repair(np.atleast_2d(np.asarray(X, float)))
        left = self.problem.remaining
        try:
            ev = self.problem.evaluate(X[:max(left, 0)] if 0 < left < len(X) else X)
        except BudgetExhausted as e:
            if e.evaluation is not None:
                self._account(np.asarray(e.evaluation.fitness, float))
            self.flush()
            raise
        self._account(np.asarray(ev.fitness, float))
        if len(ev.fitness) < len(X):
            self.flush()
            raise BudgetExhausted(f"budget of {self.problem.budget} evaluations spent: evaluated {len(ev.fitness)} "
                                  f"of a population of {len(X)}", ev)
        return ev

    def fitness(self, X) -> np.ndarray:
        return np.asarray(self.evaluate(X).fitness, float)

    def native(self, X) -> tuple[np.ndarray, np.ndarray]:
        """``(-fitness_raw, constraints)`` of ``X``: what a library with its own constraint handling minimises."""
        ev = self.evaluate(X)
        return -np.asarray(ev.fitness_raw, float), np.atleast_2d(np.asarray(ev.constraints, float)).reshape(
            len(ev.fitness), -1)

    def minimise(self, X) -> np.ndarray:
        """``-fitness``: what a minimising library wants."""
        return -self.fitness(X)

    def _account(self, f: np.ndarray) -> None:
        for v in f:  # per design, so that entries fall at multiples of step
            self._sum += float(v)
            self._n += 1
            if self._n >= self.step:
                self._record()
        if self.stopped:
            raise StopRun("stopped by the callback")

    def _record(self) -> None:
        h = self.history
        h.record(len(h.gen), (h.nfev[-1] if h.nfev else 0) + self._n, self.problem.best_fitness, self._sum / self._n)
        self._sum, self._n = 0.0, 0
        if self.callback is not None and not self.stopped and self.callback(h):
            self.stopped = True

    def flush(self) -> None:
        """Record the evaluations since the last entry (at the end of a run)."""
        if self._n:
            self._record()


def finish(problem: BudgetedProblem, method: str, seed, objective: Objective, clock: Stopwatch, *, outcome,
           nit: int, options: dict, library: str, extra: dict | None = None, constraint_handling: str = "penalty",
           nfev: int | None = None, njev: int = 0):
    """The run record: the counter's best design; ``outcome`` is what ended the run (None:
    the library returned, a :class:`BudgetExhausted`, a :class:`StopRun` or another exception).

    ``constraint_handling``: one of :data:`CONSTRAINT_HANDLING`, kept in ``extra``. ``nfev``
    and ``njev``: a gradient method's counts of model evaluations and Jacobians (its
    ``problem.evaluate`` calls then go to ``extra["n_evaluate"]``); by default the counter's."""
    objective.flush()
    if constraint_handling not in CONSTRAINT_HANDLING:
        raise ValueError(f"{method}: constraint_handling must be one of {CONSTRAINT_HANDLING}, got "
                         f"{constraint_handling!r}")
    try:
        lib_version = version(library)
    except PackageNotFoundError:
        lib_version = "unknown"
    extra = {"library": library, "library_version": lib_version, "constraint_handling": constraint_handling,
             **(extra or {})}
    if isinstance(outcome, BudgetExhausted) or (outcome is None and problem.exhausted):
        status, message = STATUS_SUCCESS, f"spent the budget of {problem.budget} evaluations"
    elif isinstance(outcome, StopRun):
        status, message = STATUS_STOPPED, f"stopped by the callback after {problem.nfev} evaluations"
    elif outcome is None:
        status, message = STATUS_SUCCESS, f"{library} stopped by its own termination criterion"
    else:
        status, message = STATUS_ERROR, f"{type(outcome).__name__}: {outcome}"
    if problem.best_x is None:  # nothing was evaluated: a record of the failure, without a design
        x = problem.repair(np.asarray(problem.xl, float)[None, :])[0]
        status = STATUS_ERROR
        message += "; no design was evaluated"
    else:
        x = problem.best_x
    return best_record(problem, method, seed, x, objective.history, nfev=problem.nfev if nfev is None else nfev,
                       njev=njev, nit=nit,
                       wall=clock.elapsed, status=status, message=message,
                       options={**jsonable_options(options), "budget": problem.budget}, extra=extra)
