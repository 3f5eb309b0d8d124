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
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..spec.checks import SpecError
from ..spec.metrics import facts, senses
from ..spec.problem import default_problem_spec
from .ahp import AHPResult, ahp, from_upper_triangle

#: the paper's four objectives (section 2.3.1), which its studies compare; the default problem
#: file names the same four
OBJECTIVES = ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct")
#: their senses, from the metric table (+1: larger is better; -1: smaller is better)
SENSES = senses(OBJECTIVES)
#: their AHP criteria, the metric table's short names
CRITERIA = tuple(facts(k).short for k in OBJECTIVES)
#: the range of every score: a full sample range either side of [0, 1] (see the module docstring)
SCORE_CLIP = (-1.0, 2.0)
NAN_VIOLATION = 1e6
#: constraint values (relative: most are ratios to their limit minus one) up to this count as met
FEASIBILITY_TOL = 1e-9
NORMALISATION_FILE = "normalisation.json"


@dataclass(frozen=True)
class Normalisation:
    """Per-objective min and max (plus the sample's mean and std, for reports).

    ``objectives`` and ``senses`` (+1 larger is better, -1 smaller) name what the columns
    are; a problem refuses a normalisation made for other objectives.
    """

    minimum: np.ndarray
    maximum: np.ndarray
    mean: np.ndarray
    std: np.ndarray
    provenance: dict
    objectives: tuple[str, ...] = OBJECTIVES
    senses: tuple[int, ...] = SENSES

    def __post_init__(self):
        if not (len(self.objectives) == len(self.senses) == np.shape(self.minimum)[-1] == np.shape(self.maximum)[-1]):
            raise SpecError(f"normalisation of objectives {list(self.objectives)!r} with senses {list(self.senses)!r} "
                            f"needs as many min/max entries, got {np.shape(self.minimum)} and {np.shape(self.maximum)}")

    def score(self, k: int, value, *, clip: bool = True):
        """Objective ``k``'s min-max score of ``value``: a number, a numpy array or a CasADi
        expression (the fitness and the gradient model share this one formula).

        ``clip``: the score clipped to :data:`SCORE_CLIP`, NaN to its bottom (numpy values
        only; the gradient model's graph takes ``clip=False``, see
        :func:`mixopt.problem.graph.parts`)."""
        f = (value - self.minimum[k]) / (self.maximum[k] - self.minimum[k])
        if self.senses[k] < 0:
            f = 1.0 - f
        if not clip:
            return f
        # NaN scores the bottom of the clip; +-inf clip to its ends (as nan_to_num then clip did)
        return np.clip(np.where(np.isnan(f), SCORE_CLIP[0], f), *SCORE_CLIP)

    def scores(self, objectives: np.ndarray) -> np.ndarray:
        """The clipped scores of objectives ``(..., n_obj)``, one column per objective."""
        o = np.asarray(objectives, float)
        return np.stack([self.score(k, o[..., k]) for k in range(o.shape[-1])], axis=-1)

    @classmethod
    def from_sample(cls, objectives: np.ndarray, provenance: dict, names: tuple[str, ...] = OBJECTIVES,
                    senses: tuple[int, ...] = SENSES) -> Normalisation:
        o = np.asarray(objectives, float)
        o = o[np.all(np.isfinite(o), axis=1)]
        return cls(o.min(0), o.max(0), o.mean(0), o.std(0, ddof=1), provenance, tuple(names), tuple(senses))

    def to_json(self) -> dict:
        out = {"objectives": list(self.objectives), "min": self.minimum.tolist(), "max": self.maximum.tolist(),
               "mean": self.mean.tolist(), "std": self.std.tolist(), "provenance": self.provenance}
        if tuple(self.senses) != SENSES or tuple(self.objectives) != OBJECTIVES:
            out["senses"] = list(self.senses)
        return out

    @classmethod
    def from_json(cls, d: dict, objectives: tuple[str, ...] = OBJECTIVES,
                  senses: tuple[int, ...] = SENSES) -> Normalisation:
        """The normalisation stored in ``d``, which must be one of ``objectives`` with ``senses``."""
        stored_senses = list(d.get("senses", SENSES if d.get("objectives") == list(OBJECTIVES) else []))
        if d.get("objectives") != list(objectives) or stored_senses != list(senses):
            raise SpecError(f"normalisation objectives must be {list(objectives)} with senses {list(senses)}, got "
                            f"{d.get('objectives')!r} with senses {stored_senses!r}")
        minimum, maximum, mean, std = (np.array(d[k], float) for k in ("min", "max", "mean", "std"))
        return cls(minimum, maximum, mean, std, d.get("provenance", {}), tuple(objectives), tuple(senses))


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
    """The default problem's AHP judgments and sample settings (its problem file, the one source)."""
    spec = default_problem_spec()
    return fitness_settings(spec.criteria, spec.ahp_upper_triangle, spec.normalisation_samples,
                            spec.normalisation_seed)


def settings_from_dict(d: dict, criteria: tuple[str, ...] = CRITERIA) -> FitnessSettings:
    crit = tuple(d["criteria"])
    if crit != tuple(criteria):
        raise SpecError(f"criteria must be {list(criteria)!r}, got {list(crit)!r}")
    norm = d["normalisation"]
    return fitness_settings(crit, d["upper_triangle"], norm["samples"], norm["seed"])


def fitness_settings(criteria, upper_triangle, samples: int, seed: int) -> FitnessSettings:
    """AHP weights of ``criteria`` from the upper triangle of their pairwise matrix; refused
    when inconsistent (Saaty's CR >= 0.10)."""
    if len(criteria) < 2:  # one objective: its weight is 1, there is nothing to compare
        A = np.ones((1, 1))
        return FitnessSettings(tuple(criteria), A, AHPResult(np.ones(1), 1.0, 0.0, 0.0), int(samples), int(seed))
    A = from_upper_triangle([list(r) for r in upper_triangle])
    if A.shape != (len(criteria), len(criteria)):
        raise SpecError(f"the AHP matrix must be {len(criteria)}x{len(criteria)} for criteria {list(criteria)!r}, "
                        f"got {A.shape}")
    res = ahp(A)
    if res.consistency_ratio >= 0.10:
        raise SpecError(f"pairwise matrix is inconsistent: CR = {res.consistency_ratio:.3f} >= 0.10")
    return FitnessSettings(tuple(criteria), A, res, int(samples), int(seed))


def stored_normalisation_path() -> Path:
    return Path(str(resources.files("mixopt.fitness.data").joinpath(NORMALISATION_FILE)))


def load_normalisation(path: str | Path | None = None, *, objectives: tuple[str, ...] = OBJECTIVES,
                       senses: tuple[int, ...] = SENSES, problem: str | None = None) -> Normalisation:
    """The stored sample at ``path`` (default: the shipped one of the default problem).

    ``problem``: the fingerprint of the problem that will use it; a sample made for another
    problem (its ``provenance.problem`` differs) is refused, never reused.
    """
    p = Path(path) if path else stored_normalisation_path()
    if not p.exists():
        raise FileNotFoundError(f"no normalisation sample at {p}; run `python3 tasks.py run sampling "
                                "--write-normalisation`")
    norm = Normalisation.from_json(json.loads(p.read_text()), objectives, senses)
    stored = norm.provenance.get("problem")
    if problem is not None and stored != problem:
        raise SpecError(f"{p}: the normalisation sample was made for problem {stored!r}, not for this problem "
                        f"{problem!r}; delete it or compute this problem's own")
    return norm


def violation(constraints: np.ndarray) -> np.ndarray:
    """Sum of the constraint values above ``FEASIBILITY_TOL`` (``g <= 0`` feasible); NaN counts
    as a large violation. The tolerance keeps a design on an active constraint (a solver's
    optimum, ``g = 1e-12`` from round-off) feasible instead of dropping it off a cliff."""
    g = np.asarray(constraints, float)
    return np.sum(np.where(np.isnan(g), NAN_VIOLATION, np.maximum(g - FEASIBILITY_TOL, 0.0)), axis=1)


def penalised(raw: np.ndarray, constraints: np.ndarray, floor: float,
              extra_violation: np.ndarray | float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(penalised, feasible, violation)``: every problem's one penalty rule.

    ``violation`` is :func:`violation` (one tolerance, NaN a large violation) plus
    ``extra_violation``; a feasible design keeps ``raw``, an infeasible one scores ``floor -
    violation``, below every feasible one when ``floor`` is below every feasible ``raw``."""
    v = violation(constraints) + extra_violation
    feasible = v == 0
    return np.where(feasible, raw, floor - v), feasible, v


def weighted_score(values, norm: Normalisation, weights, *, clip: bool = True):
    """``F = sum_k w_k f_k``, the scores of ``values`` (one entry per objective: numpy columns,
    numbers or CasADi expressions) weighted by ``weights``: the fitness and the gradient model
    share this one sum. ``clip`` as :meth:`Normalisation.score`."""
    # term by term, in objective order, not ``scores @ weights``: BLAS rounds a matrix-vector
    # product differently for 1 and for n rows, and a design's fitness must not depend on the
    # batch it was evaluated in (run records serve it from the evaluated population)
    F: Any = 0
    for k, v in enumerate(values):
        F = F + weights[k] * norm.score(k, v, clip=clip)
    return F


def fitness(objectives: np.ndarray, constraints: np.ndarray, norm: Normalisation, weights: np.ndarray):
    """``(raw F, penalised F, feasible, violation)`` for a population, never NaN."""
    o, w = np.asarray(objectives, float), np.asarray(weights, float)
    raw = weighted_score([o[:, k] for k in range(o.shape[1])], norm, w)
    bad = ~np.all(np.isfinite(objectives), axis=1)
    pen, feasible, v = penalised(raw, constraints, SCORE_CLIP[0], np.where(bad, NAN_VIOLATION, 0.0))
    return raw, pen, feasible, v
