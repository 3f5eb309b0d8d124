"""Optuna's samplers: ``optuna:TPE``, ``optuna:CmaEs``, ``optuna:NSGAII`` (Akiba et al., "Optuna:
A next-generation hyperparameter optimization framework", KDD 2019; Watanabe, "Tree-structured
Parzen estimator: understanding its algorithm components", 2023; Hansen, "The CMA evolution
strategy: a tutorial", 2016, through CyberAgent's ``cmaes`` package).

Each sampler runs with optuna's defaults and ``seed`` the run's library seed, in an in-memory
study (``direction="minimize"``) driven by ask-and-tell: ``budget`` trials, one design each
(optuna's samplers propose one trial at a time), evaluated through the counter as it is
asked. The genes are declared from ``problem.kinds``: ``suggest_float`` for continuous genes,
``suggest_int`` for ordered integers, ``suggest_categorical`` over the labels (the material
keys) for categorical genes. CMA-ES samples the continuous and integer genes jointly and a
categorical gene with its independent sampler (optuna's random sampler), as optuna documents.

Constraints (option ``constraints``): ``"penalty"`` (default) tells each trial ``-fitness``;
``"native"`` tells ``-fitness_raw`` and sets every constraint value with
``Trial.set_constraint`` (optuna 5 replaced the samplers' ``constraints_func`` by it; a
trial is feasible when every value is <= 0), which TPE (c-TPE's feasibility split) and
NSGA-II (constrained domination) use. CMA-ES has no constraint handling in optuna, so it is
penalty only.

optuna's log level is raised to WARNING for the run and restored afterwards; its warnings
(experimental features, independent sampling) are silenced for the run. Options other than
``constraints`` and ``step`` go to the sampler's constructor.
"""

from __future__ import annotations

import warnings

import numpy as np
import optuna

from ..base import Stopwatch, register, seed_of
from ..protocol import CATEGORICAL, CONTINUOUS, preserved_global_rng
from . import Objective, constraint_option, finish, library_seed

SAMPLERS = {"TPE": optuna.samplers.TPESampler, "CmaEs": optuna.samplers.CmaEsSampler,
            "NSGAII": optuna.samplers.NSGAIISampler}
#: the samplers that read the trials' constraints
NATIVE = ("TPE", "NSGAII")
#: evaluations per history entry (optuna has no generations; NSGA-II's population is 50)
STEP = 50


def suggest(problem, trial) -> np.ndarray:
    """One gene vector from ``trial``: a float, an int or a categorical label per gene."""
    xl, xu = np.asarray(problem.xl, float), np.asarray(problem.xu, float)
    x = np.empty(len(xl))
    for i, kind in enumerate(problem.kinds):
        name = f"{i:03d}_{problem.var_names[i]}"  # unique, in gene order
        if kind == CONTINUOUS:
            x[i] = trial.suggest_float(name, float(xl[i]), float(xu[i]))
        elif kind == CATEGORICAL:
            labels = list(problem.choices[i])
            x[i] = xl[i] + labels.index(trial.suggest_categorical(name, labels))
        else:
            x[i] = trial.suggest_int(name, int(xl[i]), int(xu[i]))
    return x


def _runner(name: str):
    sampler_class = SAMPLERS[name]
    allowed = ("penalty", "native") if name in NATIVE else ("penalty",)

    def run_optuna(problem, *, budget: int, rng=None, callback=None, constraints="penalty", step=STEP,
                   **options):
        clock = Stopwatch()
        handling = constraint_option(f"optuna:{name}", constraints, allowed)
        seed = library_seed(rng)
        objective = Objective(problem, step, callback)
        keys = [f"g{k}_{c}" for k, c in enumerate(problem.constraint_names)]  # unique keys, in order
        outcome, told = None, 0
        level = optuna.logging.get_verbosity()
        with preserved_global_rng(), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # experimental arguments, independent sampling
            optuna.logging.set_verbosity(optuna.logging.WARNING)
            try:
                study = optuna.create_study(sampler=sampler_class(seed=seed, **options), direction="minimize")
                for _ in range(budget):
                    trial = study.ask()
                    x = suggest(problem, trial)[None, :]
                    if handling == "native":
                        f, g = objective.native(x)
                        for key, v in zip(keys, g[0]):
                            trial.set_constraint(key, float(v))
                        study.tell(trial, float(f[0]))
                    else:
                        study.tell(trial, float(-objective.fitness(x)[0]))
                    told += 1
            except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
                outcome = e
            finally:
                optuna.logging.set_verbosity(level)
        return finish(problem, f"optuna:{name}", seed_of(rng), objective, clock, outcome=outcome, nit=told,
                      options={**options, "constraints": handling, "step": step, "library_seed": seed},
                      library="optuna", constraint_handling=handling)

    run_optuna.__name__ = run_optuna.__qualname__ = f"run_optuna_{name}"
    run_optuna.__doc__ = (f"optuna's ``{sampler_class.__name__}`` with its defaults (see the module docstring); "
                          f"``constraints`` one of {allowed}.")
    return register(f"optuna:{name}")(run_optuna)


for _name in SAMPLERS:
    _runner(_name)
