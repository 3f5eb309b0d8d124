"""Layer 2: symbolic Lagrangian dynamics in CasADi, compiled and cached."""

from .dynamics import FUNCTION_NAMES, ArmDynamics, TopologyFunctions, topology_functions
from .symbolic import build_functions

__all__ = ["FUNCTION_NAMES", "ArmDynamics", "TopologyFunctions", "build_functions", "topology_functions"]
