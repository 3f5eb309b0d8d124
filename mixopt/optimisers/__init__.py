"""Layer 6: optimisers as thin adapters over real libraries, behind one ``run`` interface.

The problem protocol and the optimiser signature: :mod:`mixopt.optimisers.protocol`.
"""

from .base import DEFAULT_BUDGET, PEER_METHODS, History, RunRecord, methods, register, resolve, run
from .protocol import (
    CATEGORICAL,
    CONTINUOUS,
    INTEGER,
    BudgetedProblem,
    BudgetExhausted,
    EvaluationLike,
    Problem,
    check_problem,
    repair_box,
)

__all__ = ["CATEGORICAL", "CONTINUOUS", "DEFAULT_BUDGET", "INTEGER", "PEER_METHODS", "BudgetExhausted",
           "BudgetedProblem", "EvaluationLike", "History", "Problem", "RunRecord", "check_problem", "methods",
           "register", "repair_box", "resolve", "run"]
