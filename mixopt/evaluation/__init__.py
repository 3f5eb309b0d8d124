"""Layer 3: the mixing cycle, structural metrics, energy, constraints (one batched call)."""

from .config import EvaluationConfig, default_config, load_config
from .evaluator import Evaluator

__all__ = ["EvaluationConfig", "Evaluator", "default_config", "load_config"]
