"""nevergrad's ``NGOpt`` meta-optimiser: ``nevergrad:NGOpt`` (Rapin & Teytaud, "Nevergrad - A
gradient-free optimization platform", 2018; Meunier et al., "Black-box optimization
revisited", IEEE TEVC 26(3), 2022).

The parametrisation follows the declared gene kinds: a bounded ``Scalar`` per continuous
gene, an integer-cast bounded ``Scalar`` per ordered integer gene and a ``Choice`` over the
labels (the material keys) per categorical gene, in one ``Tuple``; NGOpt picks its
algorithm from that (and the budget). ``budget`` the run's budget, ``num_workers`` 1 (the
default), so designs are asked, evaluated and told one at a time. The parametrisation's
``random_state`` is a ``numpy.random.RandomState`` seeded with the run's library seed (no
global seeding); the global states are restored after the run all the same, in case a
sub-optimiser draws from them.
"""

from __future__ import annotations

import warnings

import nevergrad as ng
import numpy as np

from ..base import Stopwatch, register, resolve_options, seed_of
from ..protocol import CATEGORICAL, CONTINUOUS, preserved_global_rng
from . import Objective, finish, library_seed

DEFAULTS = dict(step=100)


def parametrization(problem, seed: int) -> ng.p.Tuple:
    """One nevergrad parameter per gene, from ``problem.kinds`` and ``problem.choices``."""
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    params = []
    for i, kind in enumerate(problem.kinds):
        if kind == CONTINUOUS:
            params.append(ng.p.Scalar(lower=float(xl[i]), upper=float(xu[i])))
        elif kind == CATEGORICAL:
            params.append(ng.p.Choice(list(problem.choices[i])))
        else:
            params.append(ng.p.Scalar(lower=float(xl[i]), upper=float(xu[i])).set_integer_casting())
    p = ng.p.Tuple(*params)
    p.random_state = np.random.RandomState(seed)
    return p


def genes(problem, value) -> np.ndarray:
    """A parametrisation value -> the gene vector (a choice label -> its index from ``xl``)."""
    return np.array([problem.xl[i] + problem.choices[i].index(v) if k == CATEGORICAL else float(v)
                     for i, (k, v) in enumerate(zip(problem.kinds, value))], float)


@register("nevergrad:NGOpt")
def run_ngopt(problem, *, budget: int, rng=None, callback=None, **options):
    """nevergrad's NGOpt (see the module docstring); option ``step``: evaluations per history entry."""
    clock = Stopwatch()
    opts = resolve_options("nevergrad:NGOpt", DEFAULTS, options)
    seed = library_seed(rng)
    objective = Objective(problem, opts["step"], callback)
    outcome, chosen = None, ""
    with preserved_global_rng(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # nevergrad warns about its choices of sub-optimiser
        try:
            opt = ng.optimizers.NGOpt(parametrization=parametrization(problem, seed), budget=budget, num_workers=1)
            chosen = type(getattr(opt, "optim", opt)).__name__
            for _ in range(budget):
                cand = opt.ask()
                opt.tell(cand, float(objective.minimise(genes(problem, cand.value)[None, :])[0]))
        except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
            outcome = e
    return finish(problem, "nevergrad:NGOpt", seed_of(rng), objective, clock, outcome=outcome,
                  nit=problem.nfev, options={**opts, "num_workers": 1, "library_seed": seed}, library="nevergrad",
                  extra={"ngopt_choice": chosen})
