"""A fingerprint of everything that determines the evaluation model's numbers.

Stored samples (the normalisation sample, committed results) carry it, so a test or a
study can tell when they were made by another version of the model. The source files are
found by following the imports of the evaluator, the design space and the fitness
(:func:`mixopt.spec.provenance.source_hash`); the data files are named here because the
normalisation file, which stores this fingerprint, must not be among them.
"""

from __future__ import annotations

from ..spec.provenance import source_hash

#: the modules whose numbers a design's evaluation is (their imports are followed)
MODEL_MODULES = ("mixopt.evaluation.evaluator", "mixopt.problem.design_space", "mixopt.fitness.fitness")
#: the data they read (not fitness/data/normalisation.json: it stores this fingerprint)
MODEL_DATA = ("evaluation/data/model.toml", "spec/data/materials.toml", "spec/data/reference_arm.toml",
              "spec/data/mixing_arm_problem.toml", "spec/data/metrics.toml")


def model_fingerprint() -> str:
    return source_hash(MODEL_MODULES, MODEL_DATA)


__all__ = ["MODEL_DATA", "MODEL_MODULES", "model_fingerprint"]
