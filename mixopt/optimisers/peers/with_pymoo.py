"""pymoo's single-objective algorithms: ``pymoo:GA``, ``pymoo:DE``, ``pymoo:PSO``,
``pymoo:MixedVariableGA``, ``pymoo:CMAES`` (Blank & Deb, "pymoo: Multi-Objective
Optimization in Python", IEEE Access 8, 2020).

Each runs with pymoo's defaults (population sizes GA 100, DE 100, PSO 25, mixed-variable
GA 50; CMA-ES from a random start, pymoo's ``sigma`` 0.1 of the normalised box) through
``pymoo.optimize.minimize`` with ``termination=("n_eval", budget)``, ``seed`` the run's
library seed, and a vectorised problem (``elementwise=False``: a whole population per
``_evaluate`` call). Options other than ``constraints`` are passed to the algorithm's constructor unchanged.

Material genes: the mixed-variable GA declares them as ``Choice`` variables over the
material keys (ordered integer genes as ``Integer``); the real-coded algorithms search the
box widened by half a category each side and are evaluated at the rounded value.
CMA-ES stops by its own tolerances (``tolfun``/``tolx`` 1e-11) when it converges before the
budget; its record then says how much was used.

Constraints (option ``constraints``): ``"penalty"`` (default) gives pymoo ``F = -fitness``
and no constraints; ``"native"`` gives it ``F = -fitness_raw`` and every constraint value as
an inequality constraint (``n_ieq_constr``, pymoo's ``out["G"]``, ``<= 0`` feasible), which
each algorithm treats its own way (pymoo's feasibility-first comparisons: the GA's and DE's
selection and survival, PSO's personal bests; CMA-ES sets an infeasible design's ``F`` to
infinity).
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
from . import Objective, constraint_option, finish, library_seed, widened_bounds

ALGORITHMS = {"GA": GA, "DE": DE, "PSO": PSO, "MixedVariableGA": MixedVariableGA, "CMAES": CMAES}


def fill(objective: Objective, native: bool, X: np.ndarray, out: dict) -> None:
    """pymoo's outputs of the gene vectors ``X``: ``F`` (and, for ``native``, the constraints as ``G``)."""
    if native:
        f, g_ineq = objective.native(X)
        out["F"], out["G"] = f[:, None], g_ineq
    else:
        out["F"] = objective.minimise(X)[:, None]


class BoxProblem(PymooProblem):
    """The problem as pymoo sees it: real genes in a box, minimise ``-fitness`` (``native``:
    ``-fitness_raw`` subject to ``n_constr`` inequality constraints)."""

    def __init__(self, objective: Objective, lo, hi, n_constr: int = 0):
        super().__init__(n_var=len(lo), n_obj=1, n_ieq_constr=n_constr, xl=lo, xu=hi, elementwise=False)
        self.objective = objective

    def _evaluate(self, X, out, *args, **kwargs):
        fill(self.objective, self.n_ieq_constr > 0, np.asarray(X, float), out)

    def __deepcopy__(self, memo):  # pymoo copies problems; the counter must stay one
        return self


class MixedProblem(PymooProblem):
    """The problem with pymoo variables: ``Real``, ``Integer`` or ``Choice`` over the labels."""

    def __init__(self, objective: Objective, problem, n_constr: int = 0):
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
        super().__init__(vars=vars_, n_obj=1, n_ieq_constr=n_constr, elementwise=False)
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
        fill(self.objective, self.n_ieq_constr > 0, self.genes(X), out)

    def __deepcopy__(self, memo):
        return self


def _runner(name: str):
    algorithm_class = ALGORITHMS[name]

    def run_pymoo(problem, *, budget: int, rng=None, callback=None, constraints="penalty", **options):
        clock = Stopwatch()
        handling = constraint_option(f"pymoo:{name}", constraints)
        n_constr = len(problem.constraint_names) if handling == "native" else 0
        algorithm = algorithm_class(**options)  # pymoo names an unknown option itself
        # one history entry per generation: pymoo's population size (CMA-ES: pycma's default)
        step = getattr(algorithm, "pop_size", None) or 4 + int(3 * np.log(problem.n_var))
        objective = Objective(problem, step, callback)
        pp = (MixedProblem(objective, problem, n_constr) if name == "MixedVariableGA" else
              BoxProblem(objective, *widened_bounds(problem), n_constr))
        seed = library_seed(rng)
        outcome, nit = None, 0
        with preserved_global_rng():
            try:
                res = minimize(pp, algorithm, ("n_eval", budget), seed=seed, verbose=False, copy_algorithm=False)
                nit = int(res.algorithm.n_gen or 0)
            except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
                outcome, nit = e, int(algorithm.n_gen or 0)
        return finish(problem, f"pymoo:{name}", seed_of(rng), objective, clock, outcome=outcome, nit=nit,
                      options={**options, "constraints": handling, "library_seed": seed}, library="pymoo",
                      constraint_handling=handling)

    run_pymoo.__name__ = run_pymoo.__qualname__ = f"run_pymoo_{name}"
    run_pymoo.__doc__ = (f"pymoo's ``{algorithm_class.__name__}`` with its defaults (see the module docstring); "
                         "``constraints`` 'penalty' or 'native'.")
    return register(f"pymoo:{name}")(run_pymoo)


for _name in ALGORITHMS:
    _runner(_name)
