"""Layer 5: the design problem every optimiser uses."""

from .design_space import DesignSpace
from .problem import Evaluation, MixingArmProblem, load_problem

__all__ = ["DesignSpace", "Evaluation", "MixingArmProblem", "load_problem"]
