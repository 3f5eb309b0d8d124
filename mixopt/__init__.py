"""mixopt: structural design of concrete-mixing manipulators (and other serial machines).

Public API (see README)::

    arm = mixopt.reference_arm()          # ArmSpec of the baseline mixing arm
    arm = mixopt.load_arm("arm.toml")     # any serial D-H arm
    dyn = arm.dynamics()                  # compiled, cached
    dyn.M(q); dyn.C(q, qd); dyn.G(q); dyn.inverse_dynamics(q, qd, qdd, f_ext=None)
    dyn.forward_kinematics(q); arm.to_urdf("arm.urdf")
    problem = mixopt.MixingArmProblem()   # the default design problem (its problem file ships)
    problem = mixopt.load_problem("p.toml")  # your own machine and design space
    problem.evaluate(X)                   # X: (n_pop, n_var) -> objectives, constraints, fitness
"""

from typing import Any

from .spec import ArmSpec, SpecError, load_arm, reference_arm, reference_mixing_arm

__version__ = "0.1.0"
__all__ = ["ArmSpec", "MixingArmProblem", "SpecError", "__version__", "load_arm", "load_problem", "reference_arm",
           "reference_mixing_arm"]


# lazy: importing mixopt should not build the evaluation model. Any: the class MixingArmProblem or the
# function load_problem; naming them, even in a type-only import, would put the problem layer into every
# source hash that follows this __init__ (mixopt.spec.provenance reads type-only imports too)
def __getattr__(name: str) -> Any:
    if name == "MixingArmProblem":
        from .problem import MixingArmProblem

        return MixingArmProblem
    if name == "load_problem":
        from .problem import load_problem

        return load_problem
    raise AttributeError(f"module 'mixopt' has no attribute {name!r}")
