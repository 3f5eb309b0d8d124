"""Layer 4: AHP weights, min-max normalisation, weighted-sum fitness, constraint handling."""

from .ahp import AHPResult, ahp, from_upper_triangle
from .fitness import OBJECTIVES, SENSES, Normalisation, default_settings, fitness, load_normalisation, violation

__all__ = ["OBJECTIVES", "SENSES", "AHPResult", "Normalisation", "ahp", "default_settings", "fitness",
           "from_upper_triangle", "load_normalisation", "violation"]
