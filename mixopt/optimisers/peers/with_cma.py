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

pycma seeds and draws from the global ``numpy.random`` stream; the caller's state is
restored after the run. A run ends at the budget (the counter stops it) or after its last
restart's own termination criteria, whichever comes first.
"""

from __future__ import annotations

import cma
import numpy as np

from ..base import Stopwatch, bounds, register, resolve_options, seed_of
from ..protocol import preserved_global_rng
from . import Objective, finish, library_seed, widened_bounds

DEFAULTS = dict(sigma0=0.25, restarts=9, cma_options={})


@register("cma:bipop")
def run_cma_bipop(problem, *, budget: int, rng=None, callback=None, **options):
    """BIPOP-CMA-ES (see the module docstring); options ``sigma0``, ``restarts``,
    ``cma_options`` (more pycma options)."""
    clock = Stopwatch()
    opts = resolve_options("cma:bipop", DEFAULTS, options)
    _, _, integ = bounds(problem)
    lo, hi = widened_bounds(problem)
    seed = library_seed(rng)
    starts = np.random.default_rng(seed)
    n = len(lo)
    objective = Objective(problem, 4 + int(3 * np.log(n)), callback)  # pycma's default population
    cma_opts = {"bounds": [lo.tolist(), hi.tolist()], "CMA_stds": (hi - lo).tolist(),
                "integer_variables": np.flatnonzero(integ).tolist(), "maxfevals": budget, "seed": seed,
                "verbose": -9, **opts["cma_options"]}
    outcome, nit = None, 0
    with preserved_global_rng():
        try:
            _, es = cma.fmin2(None, lambda: lo + starts.random(n) * (hi - lo), opts["sigma0"], cma_opts,
                              restarts=opts["restarts"], bipop=True,
                              parallel_objective=lambda xs: objective.minimise(np.array(xs, float)).tolist())
            nit = int(es.countiter)
        except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
            outcome = e
    return finish(problem, "cma:bipop", seed_of(rng), objective, clock, outcome=outcome,
                  nit=nit or len(objective.history.gen),
                  options={**opts, "cma_options": {k: v for k, v in cma_opts.items() if k != "bounds"},
                           "library_seed": seed}, library="cma")
