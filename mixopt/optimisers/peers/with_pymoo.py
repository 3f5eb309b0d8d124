"""pymoo's single-objective algorithms: ``pymoo:GA``, ``pymoo:DE``, ``pymoo:PSO``,
``pymoo:MixedVariableGA``, ``pymoo:CMAES`` (Blank & Deb, "pymoo: Multi-Objective
Optimization in Python", IEEE Access 8, 2020).

Each runs with pymoo's defaults (population sizes GA 100, DE 100, PSO 25, mixed-variable
GA 50; CMA-ES from a random start, pymoo's ``sigma`` 0.1 of the normalised box) through
``pymoo.optimize.minimize`` with ``termination=("n_eval", budget)``, ``seed`` the run's
library seed, and a vectorised problem (``elementwise=False``: a whole population per
``_evaluate`` call). Options are passed to the algorithm's constructor unchanged.

Material genes: the mixed-variable GA declares them as ``Choice`` variables over the
material keys (ordered integer genes as ``Integer``); the real-coded algorithms search the
box widened by half a category each side and are evaluated at the rounded value.
CMA-ES stops by its own tolerances (``tolfun``/``tolx`` 1e-11) when it converges before the
budget; its record then says how much was used.
"""

from __future__ import annotations

import numpy as np
from pymoo.algorithms.soo.nonconvex.cmaes import CMAES
from pymoo.algorithms.soo.nonconvex.de import DE
from pymoo.algorithms.soo.nonconvex.ga import GA
from pymoo.algorithms.soo.nonconvex.pso import PSO
from pymoo.core.mixed import MixedVariableGA
from pymoo.core.problem import Problem as PymooProblem
from pymoo.core.variable import Choice, Integer, Real
from pymoo.optimize import minimize

from ..base import Stopwatch, register, seed_of
from ..protocol import CATEGORICAL, CONTINUOUS, preserved_global_rng
from . import Objective, finish, library_seed, widened_bounds

ALGORITHMS = {"GA": GA, "DE": DE, "PSO": PSO, "MixedVariableGA": MixedVariableGA, "CMAES": CMAES}


class BoxProblem(PymooProblem):
    """The problem as pymoo sees it: real genes in a box, minimise ``-fitness``."""

    def __init__(self, objective: Objective, lo, hi):
        super().__init__(n_var=len(lo), n_obj=1, xl=lo, xu=hi, elementwise=False)
        self.objective = objective

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = self.objective.minimise(np.asarray(X, float))[:, None]

    def __deepcopy__(self, memo):  # pymoo copies problems; the counter must stay one
        return self


class MixedProblem(PymooProblem):
    """The problem with pymoo variables: ``Real``, ``Integer`` or ``Choice`` over the labels."""

    def __init__(self, objective: Objective, problem):
        xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
        self.names = [f"x{i:03d}" for i in range(len(xl))]
        self.labels = list(problem.choices)
        vars_ = {}
        for i, (name, kind) in enumerate(zip(self.names, problem.kinds)):
            if kind == CONTINUOUS:
                vars_[name] = Real(bounds=(xl[i], xu[i]))
            elif kind == CATEGORICAL:
                vars_[name] = Choice(options=list(self.labels[i]))
            else:
                vars_[name] = Integer(bounds=(int(xl[i]), int(xu[i])))
        super().__init__(vars=vars_, n_obj=1, elementwise=False)
        self.xl_genes = xl
        self.objective = objective

    def genes(self, X) -> np.ndarray:
        """pymoo's rows (dicts) -> gene vectors (a choice label -> its index from ``xl``)."""
        rows = []
        for d in X:
            rows.append([self.xl_genes[i] + self.labels[i].index(d[n]) if self.labels[i] is not None else float(d[n])
                         for i, n in enumerate(self.names)])
        return np.array(rows, float)

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = self.objective.minimise(self.genes(X))[:, None]

    def __deepcopy__(self, memo):
        return self


def _runner(name: str):
    algorithm_class = ALGORITHMS[name]

    def run_pymoo(problem, *, budget: int, rng=None, callback=None, **options):
        clock = Stopwatch()
        algorithm = algorithm_class(**options)  # pymoo names an unknown option itself
        # one history entry per generation: pymoo's population size (CMA-ES: pycma's default)
        step = getattr(algorithm, "pop_size", None) or 4 + int(3 * np.log(problem.n_var))
        objective = Objective(problem, step, callback)
        pp = MixedProblem(objective, problem) if name == "MixedVariableGA" else BoxProblem(objective,
                                                                                            *widened_bounds(problem))
        seed = library_seed(rng)
        outcome, nit = None, 0
        with preserved_global_rng():
            try:
                res = minimize(pp, algorithm, ("n_eval", budget), seed=seed, verbose=False, copy_algorithm=False)
                nit = int(res.algorithm.n_gen or 0)
            except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
                outcome, nit = e, int(algorithm.n_gen or 0)
        return finish(problem, f"pymoo:{name}", seed_of(rng), objective, clock, outcome=outcome, nit=nit,
                      options={**options, "library_seed": seed}, library="pymoo")

    run_pymoo.__name__ = run_pymoo.__qualname__ = f"run_pymoo_{name}"
    run_pymoo.__doc__ = f"pymoo's ``{algorithm_class.__name__}`` with its defaults (see the module docstring)."
    return register(f"pymoo:{name}")(run_pymoo)


for _name in ALGORITHMS:
    _runner(_name)
