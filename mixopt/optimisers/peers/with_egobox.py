"""Efficient global optimisation (kriging-based Bayesian optimisation) of ``egobox``: ``egobox:Egor``
(Jones, Schonlau & Welch, "Efficient global optimization of expensive black-box functions",
J. Global Optim. 13, 1998; Lafage, "egobox, a Rust toolbox for efficient global optimization",
JOSS 7(78), 2022).

Why egobox and not SMT's ``EGO``: egobox's ``Egor`` is SMT's EGO (its authors' port to Rust),
with mixed variables and constraint surrogates. SMT 2.15's EGO was tried first; on this
2-core machine each of its iterations (kriging hyperparameters by TNC from 10 starts, the
infill criterion by SLSQP from 20 Latin-hypercube starts, all in Python) took 4-10 s, and 26
evaluations left the 5-D sphere 0.94 from its optimum; ``Egor`` reaches it to 1e-5 in 40
evaluations, at about 0.1 s per iteration.

``Egor(xspecs, n_doe, n_cstr, seed)``, everything else egobox's defaults (log-EI infill,
COBYLA on the infill criterion, one kriging model per output): ``XType.FLOAT`` per continuous
gene, ``XType.INT`` per ordered integer gene and ``XType.ENUM`` over the labels (the
material keys) per categorical gene. ``n_doe`` is egobox's own automatic size, ``max(n_var +
1, 5)`` Latin-hypercube designs (evaluated as one population), given explicitly so that
``max_iters = budget - n_doe`` spends the budget exactly: one design per iteration after it.

**Small budgets only.** Every iteration refits the kriging models on every point so far
(a Cholesky factorisation of an ``n x n`` matrix per likelihood evaluation, O(n^3)), so the
cost per iteration grows with the budget; EGO is meant for a few hundred evaluations of an
expensive function. A budget above :data:`MAX_BUDGET` is capped to it: the run spends
``MAX_BUDGET`` evaluations, its message says so and ``extra["budget_cap"]`` gives the cap and
this reason.

Constraints (option ``constraints``): ``"penalty"`` (default) minimises ``-fitness``;
``"native"`` gives egobox ``-fitness_raw`` and every constraint (``n_cstr``), each modelled by
its own kriging surrogate, feasible where below egobox's tolerance 1e-4 (the record's best
design is the counter's, so it is feasible in the problem's exact sense whenever any
evaluated design is).

The user's callback stopping the run raises inside the objective; egobox is run with
``stop_on_error=True``, so it returns at once (and logs the error), and the record says the
callback stopped it.
"""

from __future__ import annotations

import egobox as egx
import numpy as np

from ..base import Stopwatch, register, resolve_options, seed_of
from ..protocol import CATEGORICAL, CONTINUOUS, preserved_global_rng
from . import Objective, constraint_option, finish, library_seed

#: the largest budget egobox:Egor runs (see the module docstring); larger budgets are capped
MAX_BUDGET = 300
CAP_REASON = ("EGO refits its kriging models on every point at every iteration (O(n^3) in the points so far): "
              "it is meant for a few hundred evaluations")
DEFAULTS = dict(constraints="penalty", step=10, egor_options={})


def xspecs(problem) -> list:
    """One egobox ``XSpec`` per gene, from ``problem.kinds`` and ``problem.choices``."""
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    specs = []
    for i, kind in enumerate(problem.kinds):
        if kind == CONTINUOUS:
            specs.append(egx.XSpec(egx.XType.FLOAT, [float(xl[i]), float(xu[i])]))
        elif kind == CATEGORICAL:
            specs.append(egx.XSpec(egx.XType.ENUM, tags=list(problem.choices[i])))
        else:
            specs.append(egx.XSpec(egx.XType.INT, [int(xl[i]), int(xu[i])]))
    return specs


def genes(problem, X) -> np.ndarray:
    """egobox's rows -> gene vectors (an enumeration index k -> ``xl + k``)."""
    X = np.array(X, float)
    cat = np.array([k == CATEGORICAL for k in problem.kinds])
    X[:, cat] += np.asarray(problem.xl, float)[cat]
    return X


@register("egobox:Egor")
def run_egor(problem, *, budget: int, rng=None, callback=None, **options):
    """egobox's EGO (see the module docstring); options ``constraints``, ``step`` (evaluations
    per history entry), ``egor_options`` (more ``Egor`` arguments)."""
    clock = Stopwatch()
    opts = resolve_options("egobox:Egor", DEFAULTS, options)
    handling = constraint_option("egobox:Egor", opts["constraints"])
    seed = library_seed(rng)
    used = min(int(budget), MAX_BUDGET)
    n_doe = min(max(problem.n_var + 1, 5), used)
    objective = Objective(problem, opts["step"], callback)
    raised: list[BaseException] = []

    def fun(X):
        try:
            X = genes(problem, X)
            if handling == "native":
                f, g = objective.native(X)
                return np.column_stack([f, g])
            return -objective.fitness(X)[:, None]
        except BaseException as e:  # egobox stops on it (stop_on_error); the run's outcome
            raised.append(e)
            raise

    n_cstr = len(problem.constraint_names) if handling == "native" else 0
    outcome, nit = None, 0
    with preserved_global_rng():
        try:
            egor = egx.Egor(xspecs(problem), n_doe=n_doe, n_cstr=n_cstr, seed=seed, **opts["egor_options"])
            res = egor.minimize(fun, max_iters=used - n_doe, stop_on_error=True)
            nit = int(res.status.total_iters)
            if raised:
                outcome = raised[0]
        except Exception as e:  # noqa: BLE001 - a failing library is recorded
            outcome = raised[0] if raised else e
    extra = {"n_doe": n_doe}
    if used < budget:
        extra["budget_cap"] = {"max_budget": MAX_BUDGET, "why": CAP_REASON}
    rec = finish(problem, "egobox:Egor", seed_of(rng), objective, clock, outcome=outcome, nit=nit,
                 options={**opts, "library_seed": seed}, library="egobox", extra=extra,
                 constraint_handling=handling)
    if used < budget:
        rec.message = rec.message.replace("egobox stopped by its own termination criterion",
                                          f"spent its maximum budget of {MAX_BUDGET} evaluations")
        rec.message += f" (egobox:Egor runs at most {MAX_BUDGET}: {CAP_REASON})"
    return rec
