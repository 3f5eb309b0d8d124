"""Layer 4: normalised objectives, the AHP-weighted fitness and constraint handling.

Objectives (paper section 2.3.1), each min-max normalised over a stored Latin hypercube
sample of the design space: mass (minimised, so its score is inverted), stiffness, strength
(the stress margin ``min over tubes (yield - peak von Mises)`` in MPa, the quantity the
paper's Table 6 reports in MPa) and energy efficiency (maximised):

    f_k = (x_k - min_k) / (max_k - min_k)      (mass: (max - x) / (max - min))
    F   = sum_k w_k f_k

The sample's extremes anchor the scale; a design beyond them scores outside [0, 1]. Scores
are clipped to [-1, 2] (a full sample range either side), so F lies in [-1, 2] and the
penalised fitness of an infeasible design, ``-1 - sum_i max(0, g_i)``, is below that of
every feasible one (Deb's feasibility rule in scalar form). Nothing here returns NaN: a
NaN metric counts as a violation of 1e6.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np

from ..spec._checks import SpecError
from .ahp import AHPResult, ahp, from_upper_triangle

OBJECTIVES = ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct")
#: +1: larger is better; -1: smaller is better
SENSES = (-1, 1, 1, 1)
SCORE_CLIP = (-1.0, 2.0)
NAN_VIOLATION = 1e6
#: constraint values (relative: most are ratios to their limit minus one) up to this count as met
FEASIBILITY_TOL = 1e-9
NORMALISATION_FILE = "normalisation.json"


@dataclass(frozen=True)
class Normalisation:
    """Per-objective min and max (plus the sample's mean and std, for reports)."""

    minimum: np.ndarray
    maximum: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    provenance: dict

    def scores(self, objectives: np.ndarray) -> np.ndarray:
        span = self.maximum - self.minimum
        raw = (objectives - self.minimum) / span
        raw = np.where(np.array(SENSES) < 0, 1.0 - raw, raw)
        return np.clip(np.nan_to_num(raw, nan=SCORE_CLIP[0]), *SCORE_CLIP)

    @classmethod
    def from_sample(cls, objectives: np.ndarray, provenance: dict) -> Normalisation:
        o = np.asarray(objectives, float)
        o = o[np.all(np.isfinite(o), axis=1)]
        return cls(o.min(0), o.max(0), o.mean(0), o.std(0, ddof=1), provenance)

    def to_json(self) -> dict:
        return {"objectives": list(OBJECTIVES), "min": self.minimum.tolist(), "max": self.maximum.tolist(),
                "mean": self.mean.tolist(), "std": self.std.tolist(), "provenance": self.provenance}

    @classmethod
    def from_json(cls, d: dict) -> Normalisation:
        if d.get("objectives") != list(OBJECTIVES):
            raise SpecError(f"normalisation objectives must be {list(OBJECTIVES)}, got {d.get('objectives')!r}")
        return cls(np.array(d["min"], float), np.array(d["max"], float), np.array(d["mean"], float),
                   np.array(d["std"], float), d.get("provenance", {}))


@dataclass(frozen=True)
class FitnessSettings:
    criteria: tuple[str, ...]
    pairwise: np.ndarray
    ahp: AHPResult
    samples: int
    seed: int

    @property
    def weights(self) -> np.ndarray:
        return self.ahp.weights


@cache
def default_settings() -> FitnessSettings:
    text = resources.files("mixopt.fitness.data").joinpath("fitness.toml").read_text()
    return settings_from_dict(tomllib.loads(text))


def settings_from_dict(d: dict) -> FitnessSettings:
    crit = tuple(d["criteria"])
    if crit != ("mass", "stiffness", "strength", "efficiency"):
        raise SpecError(f"criteria must be ['mass', 'stiffness', 'strength', 'efficiency'], got {list(crit)!r}")
    A = from_upper_triangle(d["upper_triangle"])
    res = ahp(A)
    if res.consistency_ratio >= 0.10:
        raise SpecError(f"pairwise matrix is inconsistent: CR = {res.consistency_ratio:.3f} >= 0.10")
    norm = d["normalisation"]
    return FitnessSettings(crit, A, res, int(norm["samples"]), int(norm["seed"]))


def stored_normalisation_path() -> Path:
    return Path(str(resources.files("mixopt.fitness.data").joinpath(NORMALISATION_FILE)))


def load_normalisation(path: str | Path | None = None) -> Normalisation:
    p = Path(path) if path else stored_normalisation_path()
    if not p.exists():
        raise FileNotFoundError(f"no normalisation sample at {p}; run `python -m benchmarks.sampling "
                                "--write-normalisation`")
    return Normalisation.from_json(json.loads(p.read_text()))


def violation(constraints: np.ndarray) -> np.ndarray:
    """Sum of the constraint values above ``FEASIBILITY_TOL`` (``g <= 0`` feasible); NaN counts
    as a large violation. The tolerance keeps a design on an active constraint (a solver's
    optimum, ``g = 1e-12`` from round-off) feasible instead of dropping it off a cliff."""
    g = np.asarray(constraints, float)
    return np.sum(np.where(np.isnan(g), NAN_VIOLATION, np.maximum(g - FEASIBILITY_TOL, 0.0)), axis=1)


def fitness(objectives: np.ndarray, constraints: np.ndarray, norm: Normalisation, weights: np.ndarray):
    """``(raw F, penalised F, feasible, violation)`` for a population, never NaN."""
    # an elementwise weighted sum, not ``scores @ weights``: BLAS rounds a matrix-vector
    # product differently for 1 and for n rows, and a design's fitness must not depend on
    # the batch it was evaluated in (run records serve it from the evaluated population)
    s, w = norm.scores(objectives), np.asarray(weights, float)
    raw = sum(s[:, k] * w[k] for k in range(s.shape[1]))
    v = violation(constraints)
    bad = ~np.all(np.isfinite(objectives), axis=1)
    v = v + np.where(bad, NAN_VIOLATION, 0.0)
    feasible = v == 0
    penalised = np.where(feasible, raw, SCORE_CLIP[0] - v)
    return raw, penalised, feasible, v
