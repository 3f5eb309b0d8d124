"""A fingerprint of everything that determines the evaluation model's numbers.

Stored samples (the normalisation sample, committed results) carry it, so a test or a
study can tell when they were made by another version of the model.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parents[1]
_FILES = ("evaluation/model.py", "evaluation/mechanics.py", "evaluation/envelope.py", "evaluation/cycle.py", "evaluation/structure.py", "evaluation/evaluator.py",
          "evaluation/data/model.toml", "model/symbolic.py", "spec/data/materials.toml",
          "spec/data/reference_arm.toml", "spec/mixing_arm.py", "problem/design_space.py", "fitness/fitness.py",
          "fitness/data/fitness.toml")


def model_fingerprint() -> str:
    h = hashlib.sha256()
    for rel in _FILES:
        h.update(rel.encode())
        h.update((_PACKAGE / rel).read_bytes())
    return h.hexdigest()[:16]


__all__ = ["model_fingerprint"]
