"""Layer 6: optimisers as thin adapters over real libraries, behind one ``run`` interface."""

from .base import DEFAULT_BUDGET, History, RunRecord, methods, run

__all__ = ["DEFAULT_BUDGET", "History", "RunRecord", "methods", "run"]
