"""pygmo's algorithms: ``pygmo:sade``, ``pygmo:pso_gen``, ``pygmo:ihs``, ``pygmo:gaco``
(Biscani & Izzo, "A parallel global multiobjective framework for optimization: pagmo",
JOSS 5(53), 2020).

pygmo has no default population size: ``population`` is 20 for sade, pso_gen and ihs (the
size of pygmo's tutorials) and 63 for gaco (its kernel size ``ker`` 63, the lower limit of
its population). ``gen`` is set so that the generations cover the budget (ihs: one new
design per generation, ``budget - population``; the others ``population`` designs per
generation); the counter stops the last one at exactly the budget. Every other setting is
pygmo's default, except sade's stopping tolerances ``ftol`` and ``xtol`` (1e-6), set to 0 so
that it spends its budget as the other methods do. ``seed`` (algorithm and initial
population) is the run's library seed; pygmo's random streams are its own.

Evaluation: pso_gen and gaco evaluate whole generations through pygmo's batch fitness
evaluator (``bfe``, the UDP's ``batch_fitness``); sade and ihs call ``fitness`` one design
at a time, as pygmo does. The initial population is built through ``bfe`` too.

Material genes: ihs and gaco declare them as pygmo integer genes (``get_nix``, the last
genes, as in the problem's layout); sade and pso_gen are continuous solvers, which search
the box widened by half a category and are evaluated at the rounded value.

Constraints (option ``constraints``): ``"penalty"`` (default) minimises ``-fitness``;
``"native"``, for the algorithms that handle constraints (``NATIVE``: ihs and gaco; sade and
pso_gen refuse them), gives pygmo ``-fitness_raw`` and every constraint as an inequality
constraint (``get_nic``, pygmo's default tolerance ``c_tol`` 0), which ihs and gaco treat
their own way.
"""

from __future__ import annotations

import numpy as np
import pygmo as pg

from ..base import Stopwatch, bounds, register, resolve_options, seed_of
from . import Objective, constraint_option, finish, library_seed, widened_bounds

#: pygmo algorithm, population, whether it handles integer genes, whether it takes a bfe
ALGORITHMS = {"sade": (pg.sade, 20, False, False), "pso_gen": (pg.pso_gen, 20, False, True),
              "ihs": (pg.ihs, 20, True, False), "gaco": (pg.gaco, 63, True, True)}
#: the algorithms that take pygmo's inequality constraints
NATIVE = ("ihs", "gaco")


class UDP:
    """A pygmo user-defined problem over the objective: minimise ``-fitness``, or (``nic``
    constraints) ``-fitness_raw`` subject to the constraints."""

    def __init__(self, objective: Objective, lo, hi, nix: int, nic: int = 0):
        self.objective, self.lo, self.hi, self.nix, self.nic = objective, list(lo), list(hi), int(nix), int(nic)

    def _values(self, X) -> np.ndarray:
        """pygmo's fitness vectors of the rows of ``X``: ``[f]``, or ``[f, g_1, ..., g_nic]``."""
        if self.nic:
            f, g_ineq = self.objective.native(X)
            return np.column_stack([f, g_ineq])
        return self.objective.minimise(X)[:, None]

    def fitness(self, x):
        return self._values(np.asarray(x, float)[None, :])[0].tolist()

    def batch_fitness(self, dvs):
        return self._values(np.asarray(dvs, float).reshape(-1, len(self.lo))).ravel()

    def get_nic(self):
        return self.nic

    def get_bounds(self):
        return self.lo, self.hi

    def get_nix(self):
        return self.nix

    def get_name(self):
        return "mixopt problem"

    def __deepcopy__(self, memo):  # pygmo copies its problem; the counter must stay one
        return self


def _runner(name: str):
    algorithm_class, default_pop, integer, batched = ALGORITHMS[name]
    allowed = ("penalty", "native") if name in NATIVE else ("penalty",)

    def run_pygmo(problem, *, budget: int, rng=None, callback=None, **options):
        clock = Stopwatch()
        opts = resolve_options(f"pygmo:{name}", {"population": default_pop, "algorithm": {}, "constraints": "penalty"},
                               options)
        handling = constraint_option(f"pygmo:{name}", opts["constraints"], allowed)
        nic = len(problem.constraint_names) if handling == "native" else 0
        n_pop = int(opts["population"])
        xl, xu, integ = bounds(problem)
        if integer:
            lo, hi, nix = xl, xu, int(integ.sum())
            if nix and not integ[len(integ) - nix:].all():
                raise ValueError(f"pygmo:{name}: pygmo's integer genes come last; this problem's are at "
                                 f"{np.flatnonzero(integ).tolist()}")
        else:
            (lo, hi), nix = widened_bounds(problem), 0
        objective = Objective(problem, n_pop, callback)
        seed = library_seed(rng)
        gen = max(budget - n_pop, 1) if name == "ihs" else max(-(-(budget - n_pop) // n_pop), 1)
        settings = {"gen": gen, "seed": seed, **({"ftol": 0.0, "xtol": 0.0} if name == "sade" else {}),
                    **opts["algorithm"]}
        outcome = None
        try:
            algo = pg.algorithm(algorithm_class(**settings))
            prob = pg.problem(UDP(objective, lo, hi, nix, nic))
            if batched:
                algo.extract(algorithm_class).set_bfe(pg.bfe())
                pop = pg.population(prob, size=n_pop, b=pg.bfe(), seed=seed)
            else:
                pop = pg.population(prob, size=n_pop, seed=seed)
            algo.evolve(pop)
        except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
            outcome = e
        nit = 1 + (problem.nfev - n_pop if name == "ihs" else -(-(problem.nfev - n_pop) // n_pop))
        return finish(problem, f"pygmo:{name}", seed_of(rng), objective, clock, outcome=outcome, nit=max(nit, 1),
                      options={**opts, "settings": settings}, library="pygmo", constraint_handling=handling)

    run_pygmo.__name__ = run_pygmo.__qualname__ = f"run_pygmo_{name}"
    run_pygmo.__doc__ = f"pygmo's ``{name}`` with its defaults (see the module docstring); options ``population``, " \
                        "``algorithm`` (keyword arguments of the pygmo algorithm), ``constraints``."
    return register(f"pygmo:{name}")(run_pygmo)


for _name in ALGORITHMS:
    _runner(_name)
