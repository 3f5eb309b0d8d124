"""BIPOP-CMA-ES of the ``cma`` package: ``cma:bipop`` (Hansen, "Benchmarking a BI-population
CMA-ES on the BBOB-2009 function testbed", GECCO 2009; Hansen, Akimoto & Baudis, pycma).

``cma.fmin2(None, x0, sigma0, options, restarts=9, bipop=True, parallel_objective=...)`` as
pycma's documentation recommends for multimodal problems: up to 9 restarts alternating
between increasing and small populations, each from a new random start (``x0`` a callable
that draws uniformly in the box from the run's generator). Every population is evaluated
in one call (``parallel_objective``).

Settings (everything else is pycma's default):

* ``sigma0`` 0.25 with ``CMA_stds`` the box widths, so the initial step is a quarter of each
  gene's range (pycma: about a quarter to a sixth of the search domain);
* ``bounds`` the box (pycma's ``BoundTransform``), widened by half a category each side for
  the material genes;
* ``integer_variables``: the material genes' indices, pycma's integer handling (a lower
  bound on their standard deviation and integer centering); they are evaluated at the
  rounded value, so categories are ordered by index;
* ``maxfevals`` the budget, ``seed`` the run's library seed, ``verbose`` -9.

Constraints (option ``constraints``): ``"penalty"`` (default) minimises ``-fitness``;
``"native"`` minimises pycma's ``ConstrainedFitnessAL`` (its augmented Lagrangian) of
``-fitness_raw`` and the constraints (``<= 0`` feasible), its coefficients updated after
every iteration (``callback=ConstrainedFitnessAL.update``) and ``tolstagnation`` 0, as
``cma.fmin_con2`` does, with one instance across the restarts as there (a problem without
constraints gets ``-fitness_raw`` itself). Each population is still evaluated in one call:
its values are kept and handed to ``ConstrainedFitnessAL`` design by design.

pycma seeds and draws from the global ``numpy.random`` stream; the caller's state is
restored after the run. A run ends at the budget (the counter stops it) or after its last
restart's own termination criteria, whichever comes first.
"""

from __future__ import annotations

import warnings

import cma
import numpy as np

from ..base import Stopwatch, bounds, register, resolve_options, seed_of
from ..protocol import preserved_global_rng
from . import Objective, constraint_option, finish, library_seed, widened_bounds

DEFAULTS = dict(sigma0=0.25, restarts=9, cma_options={}, constraints="penalty")


class Augmented:
    """pycma's ``ConstrainedFitnessAL`` over whole populations: ``population(xs)`` evaluates
    ``xs`` through the objective at once and returns the augmented-Lagrangian fitness of each."""

    def __init__(self, objective: Objective, n_var: int, logging: bool | None):
        self.objective = objective
        self._values: dict[bytes, tuple[float, list[float]]] = {}
        self.al = cma.ConstrainedFitnessAL(self._f, self._g, dimension=n_var, logging=logging)
        if logging is False:
            # pycma's AugmentedLagrangian builds its loggers, and their folder outcmaes/ in the
            # working directory, when it is made, before the logging value is applied; its
            # source names the switch (constraints_handler._Logger = cma.logger.LoggerDummy),
            # set here while it is made and restored at once
            handler = cma.constraints_handler
            real, handler._Logger = handler._Logger, cma.logger.LoggerDummy
            try:
                _ = self.al.al
            finally:
                handler._Logger = real

    def _f(self, x) -> float:
        return self._values[np.asarray(x, float).tobytes()][0]

    def _g(self, x) -> list[float]:
        return self._values[np.asarray(x, float).tobytes()][1]

    def population(self, xs) -> list[float]:
        f, g_ineq = self.objective.native(np.array(xs, float))
        self._values = {np.asarray(x, float).tobytes(): (float(fi), gi.tolist()) for x, fi, gi in zip(xs, f, g_ineq)}
        return [float(self.al(x)) for x in xs]


def population_objective(objective: Objective, handling: str, n_constr: int, verbose: int):
    """What pycma's ``parallel_objective`` calls, and the callback that goes with it (None, or
    ``ConstrainedFitnessAL.update`` for native handling of ``n_constr`` > 0 constraints; its
    log files off for ``verbose <= -3``, as ``cma.fmin_con2`` decides)."""
    if handling == "native" and n_constr:
        augmented = Augmented(objective, objective.problem.n_var, False if verbose <= -3 else None)
        return augmented.population, augmented.al.update

    def values(xs) -> list[float]:
        X = np.array(xs, float)
        return (objective.native(X)[0] if handling == "native" else objective.minimise(X)).tolist()

    return values, None


@register("cma:bipop")
def run_cma_bipop(problem, *, budget: int, rng=None, callback=None, **options):
    """BIPOP-CMA-ES (see the module docstring); options ``sigma0``, ``restarts``,
    ``cma_options`` (more pycma options), ``constraints``."""
    clock = Stopwatch()
    opts = resolve_options("cma:bipop", DEFAULTS, options)
    handling = constraint_option("cma:bipop", opts["constraints"])
    _, _, integ = bounds(problem)
    lo, hi = widened_bounds(problem)
    seed = library_seed(rng)
    starts = np.random.default_rng(seed)
    n = len(lo)
    objective = Objective(problem, 4 + int(3 * np.log(n)), callback)  # pycma's default population
    cma_opts = {"bounds": [lo.tolist(), hi.tolist()], "CMA_stds": (hi - lo).tolist(),
                "integer_variables": np.flatnonzero(integ).tolist(), "maxfevals": budget, "seed": seed,
                "verbose": -9, **({"tolstagnation": 0} if handling == "native" else {}), **opts["cma_options"]}
    outcome, nit = None, 0
    with preserved_global_rng(), warnings.catch_warnings():
        # ConstrainedFitnessAL's archives (bookkeeping only) warn that moarchiving is missing
        warnings.filterwarnings("ignore", message=".*moarchiving")
        try:
            evaluate, update = population_objective(objective, handling, len(problem.constraint_names),
                                                    int(cma_opts["verbose"]))
            _, es = cma.fmin2(None, lambda: lo + starts.random(n) * (hi - lo), opts["sigma0"], cma_opts,
                              restarts=opts["restarts"], bipop=True, parallel_objective=evaluate, callback=update)
            nit = int(es.countiter)
        except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
            outcome = e
    return finish(problem, "cma:bipop", seed_of(rng), objective, clock, outcome=outcome,
                  nit=nit or len(objective.history.gen),
                  options={**opts, "cma_options": {k: v for k, v in cma_opts.items() if k != "bounds"},
                           "library_seed": seed}, library="cma", constraint_handling=handling)
