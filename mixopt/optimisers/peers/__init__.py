"""Adapters to other optimiser libraries, one module per library, registered as ``"lib:Name"``.

=========================  ===========================================================  =====================
method                     library algorithm (its defaults unless said)                 material genes
=========================  ===========================================================  =====================
``pymoo:GA``               ``pymoo.algorithms.soo.nonconvex.ga.GA``                     rounded (box +-0.5)
``pymoo:DE``               ``pymoo.algorithms.soo.nonconvex.de.DE``                     rounded (box +-0.5)
``pymoo:PSO``              ``pymoo.algorithms.soo.nonconvex.pso.PSO``                   rounded (box +-0.5)
``pymoo:MixedVariableGA``  ``pymoo.core.mixed.MixedVariableGA``                         ``Choice`` / ``Integer``
``pymoo:CMAES``            ``pymoo.algorithms.soo.nonconvex.cmaes.CMAES``               rounded (box +-0.5)
``pygmo:sade``             ``pygmo.sade`` (jDE), tolerances off                         rounded (box +-0.5)
``pygmo:pso_gen``          ``pygmo.pso_gen``                                            rounded (box +-0.5)
``pygmo:ihs``              ``pygmo.ihs`` (improved harmony search)                      integer (``get_nix``)
``pygmo:gaco``             ``pygmo.gaco`` (extended ant colony)                         integer (``get_nix``)
``cma:bipop``              ``cma.fmin2(..., restarts=9, bipop=True)``                   ``integer_variables``
``nevergrad:NGOpt``        ``nevergrad.optimizers.NGOpt``                               ``Choice`` / integer
=========================  ===========================================================  =====================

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

__all__ = ["Objective", "StopRun", "finish", "library_seed", "widened_bounds"]

_EDGE = 0.5 - 1e-9  # half-width of a category's interval, a hair inside


class StopRun(Exception):
    """Raised inside the objective when the user's callback asks to stop."""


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

    ``fitness(X)`` returns the penalised fitness (maximised) of ``X`` ``(n, n_var)``; every
    ``step`` evaluations one history entry is recorded and ``callback(history)`` called.
    """

    def __init__(self, problem: BudgetedProblem, step: int, callback=None):
        self.problem = problem
        self.step = max(int(step), 1)
        self.callback = callback
        self.history = History()
        self.stopped = False
        self._sum, self._n = 0.0, 0  # fitness sum and count since the last history entry

    def fitness(self, X) -> np.ndarray:
        if self.stopped:
            raise StopRun("stopped by the callback")
        X = self.problem.repair(np.atleast_2d(np.asarray(X, float)))
        try:
            f = np.asarray(self.problem.evaluate(X).fitness, float)
        except BudgetExhausted as e:
            if e.evaluation is not None:
                self._account(np.asarray(e.evaluation.fitness, float))
            self.flush()
            raise
        self._account(f)
        return f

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
           nit: int, options: dict, library: str, extra: dict | None = None):
    """The run record: the counter's best design; ``outcome`` is what ended the run (None:
    the library returned, a :class:`BudgetExhausted`, a :class:`StopRun` or another exception)."""
    objective.flush()
    try:
        lib_version = version(library)
    except PackageNotFoundError:
        lib_version = "unknown"
    extra = {"library": library, "library_version": lib_version, **(extra or {})}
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
    return best_record(problem, method, seed, x, objective.history, nfev=problem.nfev, njev=0, nit=nit,
                       wall=clock.elapsed, status=status, message=message,
                       options={**jsonable_options(options), "budget": problem.budget}, extra=extra)
