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

Constraints (option ``constraints``): ``"penalty"`` (default) tells ``-fitness``;
``"native"`` tells ``-fitness_raw`` with the constraint values as ``constraint_violation``
(``tell(candidate, loss, constraint_violation)``, positive values violated), which nevergrad
turns into its own penalty (its default ``penalty_style``, growing with the number of tells)
and keeps out of its archive of best points.
"""

from __future__ import annotations

import threading
import warnings

import nevergrad as ng
import numpy as np
from nevergrad.optimization.recaster import _MessagingThread

from ..base import Stopwatch, register, resolve_options, seed_of
from ..protocol import CATEGORICAL, CONTINUOUS, preserved_global_rng
from . import Objective, constraint_option, finish, library_seed

DEFAULTS = dict(step=100, constraints="penalty")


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


def stop_recast_threads(before: set[threading.Thread]) -> None:
    """Stop the threads of nevergrad's recast sub-optimisers (scipy's and pycma's, which NGOpt
    runs in a thread that waits for the next ``tell``) started since ``before``, and wait for
    them: a run ends by an exception (the budget), so nevergrad's own stop at garbage
    collection may come late or never, and a live one blocks the interpreter's exit."""
    for t in threading.enumerate():
        if t not in before and isinstance(t, _MessagingThread):  # nevergrad's class (private, no public handle)
            t.stop()
            t.join()


@register("nevergrad:NGOpt")
def run_ngopt(problem, *, budget: int, rng=None, callback=None, **options):
    """nevergrad's NGOpt (see the module docstring); options ``step`` (evaluations per history
    entry), ``constraints``."""
    clock = Stopwatch()
    opts = resolve_options("nevergrad:NGOpt", DEFAULTS, options)
    handling = constraint_option("nevergrad:NGOpt", opts["constraints"])
    seed = library_seed(rng)
    objective = Objective(problem, opts["step"], callback)
    outcome, chosen = None, ""
    before = set(threading.enumerate())
    with preserved_global_rng(), warnings.catch_warnings():
        warnings.simplefilter("ignore")  # nevergrad warns about its choices of sub-optimiser
        try:
            opt = ng.optimizers.NGOpt(parametrization=parametrization(problem, seed), budget=budget, num_workers=1)
            chosen = type(getattr(opt, "optim", opt)).__name__
            for _ in range(budget):
                cand = opt.ask()
                x = genes(problem, cand.value)[None, :]
                if handling == "native":
                    f, g_ineq = objective.native(x)
                    opt.tell(cand, float(f[0]), g_ineq[0].tolist())
                else:
                    opt.tell(cand, float(objective.minimise(x)[0]))
        except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
            outcome = e
        finally:
            stop_recast_threads(before)  # inside: a thread still running may draw from the global streams
    return finish(problem, "nevergrad:NGOpt", seed_of(rng), objective, clock, outcome=outcome,
                  nit=problem.nfev, options={**opts, "num_workers": 1, "library_seed": seed}, library="nevergrad",
                  extra={"ngopt_choice": chosen}, constraint_handling=handling)
