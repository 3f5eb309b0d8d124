"""Differential evolution: ``scipy.optimize.differential_evolution``, vectorised, with integrality.

The adapter only translates: scipy minimises, so the objective is ``-fitness`` (the
problem's penalised fitness, whose feasibility rule needs no scipy ``constraints``); scipy's
vectorised mode hands the objective a population of shape ``(n_var, S)``, transposed here to
the project's ``(S, n_var)`` and evaluated in one ``problem.evaluate`` call; material genes
are integer via ``integrality=problem.integrality`` (scipy rounds them; :func:`repair` clips
and rounds once more as a guard).

Choices (each an option):

* **Population and budget.** ``population`` 100 members, given to scipy as an explicit
  ``init`` array (a Latin hypercube drawn from the run's generator, scipy's default kind of
  initialisation) so the size is exactly that of the GA and PSO rather than scipy's
  ``popsize * n_var``; ``maxiter = budget // population - 1`` generations after the initial
  one, so ``nfev = population * (maxiter + 1)`` (15,000 = 100 x 150 at the defaults) and
  never above the budget. ``updating="deferred"`` (needed by ``vectorized=True``).
  ``nfev`` is counted by wrapping the objective (in vectorised mode scipy counts calls).
* **Strategy.** scipy's defaults: ``best1bin``, dithered ``mutation`` in (0.5, 1),
  ``recombination`` 0.7.
* **Stopping.** ``tol = atol = 0`` by default, so a run uses its budget as the GA and PSO do
  (scipy's relative tolerance would stop early once the energies bunch up); ``polish=False``
  (polishing spends evaluations outside the budget and cannot move integer genes).
* **Randomness.** ``rng=`` the run's ``numpy.random.Generator``.

History: generation 0 is recorded from the initial population, the others from scipy's
``callback(intermediate_result)``; the user's callback is called after each (True stops;
stopped at generation 0, the objective returns ``inf`` without evaluating until scipy
reaches its callback). ``nit`` counts generations with the initial one, as the GA does
(scipy's ``nit`` + 1).

References: Storn & Price, "Differential evolution - a simple and efficient heuristic for
global optimization over continuous spaces", J. Global Optim. 11 (1997); Lampinen &
Zelinka (1999) for integer variables by rounding; Virtanen et al., "SciPy 1.0", Nature
Methods 17 (2020).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import differential_evolution
from scipy.stats import qmc

from . import base

DEFAULTS = dict(population=100, strategy="best1bin", mutation=(0.5, 1.0), recombination=0.7, tol=0.0, atol=0.0,
                init="latinhypercube")


def initial_population(problem, n: int, gen: np.random.Generator, kind: str = "latinhypercube") -> np.ndarray:
    """``n`` starting members: a Latin hypercube or uniform sample; integer genes by rounding
    over ``[xl - 0.5, xu + 0.5]`` (scipy's own widened limits), so every value is equally likely."""
    xl, xu, integ = base.bounds(problem)
    if kind == "latinhypercube":
        u = qmc.LatinHypercube(d=len(xl), rng=gen).random(n)
    elif kind == "random":
        u = gen.random((n, len(xl)))
    else:
        raise ValueError(f"de: option 'init' must be 'latinhypercube' or 'random', got {kind!r}")
    lo, hi = xl - 0.5 * integ, xu + 0.5 * integ
    return base.repair(problem, lo + u * (hi - lo))


@base.register("de")
def run_de(problem, *, budget: int, rng=None, callback=None, **options):
    """Run scipy's differential evolution (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = base.resolve_options("de", DEFAULTS, options)
    S = opts["population"] = base.check_positive_int("de", "population", opts["population"], 5)
    if budget < S:
        raise ValueError(f"de: the budget {budget} is smaller than one population of {S}")
    base.check_probability("de", "recombination", opts["recombination"])
    maxiter = budget // S - 1
    gen, _ = base.generators(rng)
    xl, xu, integ = base.bounds(problem)
    hist = base.History()
    state = {"nfev": 0, "stopped": False}

    def objective(xT):
        X = np.atleast_2d(np.asarray(xT, float).T)
        if state["stopped"]:  # the callback stopped the run at generation 0: spend nothing more
            return np.full(len(X), np.inf)
        fit = base.evaluate_population(problem, base.repair(problem, X)).fitness
        state["nfev"] += len(X)
        if not hist.gen:  # the initial population, generation 0
            hist.record(0, state["nfev"], fit.max(), fit.mean())
            state["stopped"] = callback is not None and bool(callback(hist))
        return -fit

    def on_generation(intermediate_result):
        if state["stopped"]:
            return True
        e = intermediate_result.population_energies
        hist.record(intermediate_result.nit, state["nfev"], -intermediate_result.fun, -np.mean(e))
        if callback is not None and callback(hist):
            state["stopped"] = True
        return state["stopped"]

    init = initial_population(problem, S, gen, opts["init"])
    try:
        res = differential_evolution(objective, list(zip(xl, xu)), strategy=opts["strategy"], maxiter=maxiter,
                                     mutation=opts["mutation"], recombination=opts["recombination"], tol=opts["tol"],
                                     atol=opts["atol"], init=init, polish=False, rng=gen, integrality=integ,
                                     vectorized=True, updating="deferred", callback=on_generation)
        x_best, nit = base.repair(problem, res.x), len(hist.gen)
        if state["stopped"]:
            status, message = base.STATUS_STOPPED, f"stopped by the callback after generation {nit - 1}"
        else:
            status, message = base.STATUS_SUCCESS, f"completed {nit} generations (scipy: {res.message})"
    except Exception as e:  # noqa: BLE001 - a run record, never an exception
        x_best, nit, message, status = init[0], len(hist.gen), f"{type(e).__name__}: {e}", base.STATUS_ERROR
    used = {**base.jsonable_options(opts), "budget": budget, "maxiter": maxiter, "updating": "deferred",
            "vectorized": True, "polish": False}
    return base.best_record(problem, "de", base.seed_of(rng), x_best, hist, nfev=state["nfev"], njev=0, nit=nit,
                            wall=clock.elapsed, status=status, message=message, options=used)
