"""Layer 5: the design problem every optimiser sees.

``MixingArmProblem`` declares ``n_var, xl, xu, integrality, n_obj, n_constr`` and evaluates a
whole population ``X`` of shape ``(n_pop, n_var)`` in one compiled call (pymoo's convention,
with constraint values named ``constraints``, ``<= 0`` feasible). Gradient-based solvers get
the same model as a CasADi graph (:meth:`MixingArmProblem.casadi_model`), so their
derivatives are exact.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..evaluation.config import EvaluationConfig
from ..evaluation.evaluator import Evaluator, material_row
from ..evaluation.model import build_evaluation
from ..fitness.fitness import (OBJECTIVES, SCORE_CLIP, SENSES, FitnessSettings, Normalisation, default_settings,
                               fitness, load_normalisation)
from ..spec.config import reference_mixing_arm
from ..spec.mixing_arm import MixingArmSpec
from .design_space import DesignSpace


@dataclass(frozen=True)
class Evaluation:
    """What ``evaluate`` returns for a population of ``n_pop`` designs (rows)."""

    X: np.ndarray  # (n_pop, n_var) genes
    objectives: np.ndarray  # (n_pop, 4): mass_kg, stiffness_n_per_mm, strength_margin_mpa, efficiency_pct
    constraints: np.ndarray  # (n_pop, n_constr), <= 0 feasible
    fitness: np.ndarray  # (n_pop,) penalised: feasible designs always above infeasible ones
    fitness_raw: np.ndarray  # (n_pop,) the weighted sum F, whatever the constraints
    feasible: np.ndarray  # (n_pop,) bool
    violation: np.ndarray  # (n_pop,) sum of positive constraint values
    metrics: np.ndarray  # (n_pop, n_metrics) every metric of the evaluation model
    metric_names: tuple[str, ...]
    constraint_names: tuple[str, ...]

    def metric(self, name: str) -> np.ndarray:
        return self.metrics[:, self.metric_names.index(name)]

    def row(self, i: int) -> dict:
        d = {"fitness": float(self.fitness[i]), "fitness_raw": float(self.fitness_raw[i]),
             "feasible": bool(self.feasible[i]), "violation": float(self.violation[i])}
        d.update({k: float(v) for k, v in zip(self.metric_names, self.metrics[i])})
        d.update({f"g_{k}": float(v) for k, v in zip(self.constraint_names, self.constraints[i])})
        return d


class MixingArmProblem:
    """The structural design problem of the mixing arm (paper sections 2.3.1-2.3.2).

    Parameters
    ----------
    base : MixingArmSpec, optional - the baseline arm (default: the shipped reference arm)
    config : EvaluationConfig, optional - model constants (default: ``model.toml``)
    settings : FitnessSettings, optional - AHP matrix and sampling settings (``fitness.toml``)
    weights : array (4,), optional - override the AHP weights (mass, stiffness, strength, efficiency)
    normalisation : Normalisation, optional - default: the stored sample
    compiled : bool, optional - compiled C evaluation (default: if a C compiler is present)
    """

    objective_names = OBJECTIVES
    objective_senses = SENSES

    def __init__(self, base: MixingArmSpec | None = None, config: EvaluationConfig | None = None, *,
                 settings: FitnessSettings | None = None, weights=None, normalisation: Normalisation | None = None,
                 compiled: bool | None = None, condition=None):
        self.base = base or reference_mixing_arm()
        self.evaluator = Evaluator(config, self.base, compiled=compiled)
        self.space = DesignSpace(self.base)
        self.settings = settings or default_settings()
        w = self.settings.weights if weights is None else np.asarray(weights, float)
        if w.shape != (4,) or np.any(~np.isfinite(w)) or np.any(w < 0) or not np.isclose(w.sum(), 1.0):
            raise ValueError(f"weights must be 4 non-negative numbers summing to 1, got {weights!r}")
        self.weights = w
        self._normalisation = normalisation
        self.condition = None if condition is None else np.asarray(condition, float)

    # -- declaration ------------------------------------------------------------------------
    @property
    def normalisation(self) -> Normalisation:
        if self._normalisation is None:
            self._normalisation = load_normalisation()
        return self._normalisation

    @property
    def n_var(self) -> int:
        return self.space.n_var

    @property
    def xl(self) -> np.ndarray:
        return self.space.xl

    @property
    def xu(self) -> np.ndarray:
        return self.space.xu

    @property
    def integrality(self) -> np.ndarray:
        return self.space.integrality

    @property
    def var_names(self) -> tuple[str, ...]:
        return self.space.names

    @property
    def kinds(self) -> tuple[str, ...]:
        """Per gene: ``"continuous"`` or ``"categorical"`` (the material genes)."""
        return self.space.kinds

    @property
    def choices(self) -> tuple[tuple[str, ...] | None, ...]:
        """Per gene: the material keys of a categorical gene (value k is ``choices[i][k]``), else None."""
        return self.space.choices

    def repair(self, X) -> np.ndarray:
        """The nearest evaluable population: genes clipped to the bounds, material genes
        rounded to the nearest catalogue index. For adapters whose library proposes
        continuous values (see :mod:`mixopt.optimisers.protocol`)."""
        return self.space.repair(X)

    @property
    def n_obj(self) -> int:
        return len(OBJECTIVES)

    @property
    def constraint_names(self) -> tuple[str, ...]:
        return self.evaluator.constraint_names

    @property
    def n_constr(self) -> int:
        return len(self.constraint_names)

    def encode(self, arm: MixingArmSpec) -> np.ndarray:
        return self.space.encode(arm)

    def decode(self, x) -> MixingArmSpec:
        return self.space.decode(x)

    @property
    def baseline_x(self) -> np.ndarray:
        return self.encode(self.base)

    # -- evaluation -------------------------------------------------------------------------
    def evaluate_metrics(self, X, condition=None, *, checked: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Raw metrics and constraints, ``(n_pop, n_metrics)`` and ``(n_pop, n_constr)``;
        ``checked=True``: ``X`` has passed ``space.check`` already."""
        D = self.space.to_evaluation(X, checked=checked)
        cond = self.condition if condition is None else condition
        return self.evaluator.evaluate(D, cond)

    def evaluate(self, X, condition=None) -> Evaluation:
        """Evaluate a population ``X`` of shape ``(n_pop, n_var)``."""
        X = self.space.check(X)  # once per call: to_evaluation is told not to check again
        metrics, constraints = self.evaluate_metrics(X, condition, checked=True)
        names = self.evaluator.metric_names
        objectives = metrics[:, [names.index(k) for k in OBJECTIVES]]
        raw, pen, feas, viol = fitness(objectives, constraints, self.normalisation, self.weights)
        return Evaluation(X, objectives, constraints, pen, raw, feas, viol, metrics, names, self.constraint_names)

    # -- the same model as a CasADi graph -------------------------------------------------------
    def material_parameters(self, materials) -> np.ndarray:
        """The material-property vector of ``materials`` (one catalogue index per segment)."""
        S = self.space.n_seg
        materials = [int(m) for m in materials]
        if len(materials) != S:
            raise ValueError(f"materials must hold {S} indices, got {materials!r}")
        return np.concatenate([material_row(self.space.catalogue.by_index(m)) for m in materials])

    def casadi_model_parametric(self, *, smooth: float | None = 100.0, condition=None):
        """The model over the continuous genes with the material properties as a parameter.

        Returns ``(x, p, F, g)``: ``x`` an ``SX`` symbol of the ``n_continuous`` genes (units
        of the gene vector), ``p`` an ``SX`` symbol of the material properties (see
        :meth:`material_parameters`), ``F`` the raw weighted-sum fitness (unclipped, to
        maximise) and ``g`` the constraint vector (``<= 0`` feasible). ``smooth`` is the KS
        aggregation parameter of the peaks over the cycle (None: exact, non-smooth maxima).
        One solver built on this graph serves every material assignment.
        """
        S = self.space.n_seg
        fn = build_evaluation(S, self.evaluator.config.samples, smooth=smooth)
        x = ca.SX.sym("x", self.space.n_continuous)
        p = ca.SX.sym("materials", 5 * S)
        design = ca.vertcat(x[:3 * S] / 1e3, x[3 * S] * np.pi / 180, p)
        if condition is not None:
            cond = np.asarray(condition, float)
        elif self.condition is not None:
            cond = self.condition
        else:
            cond = self.evaluator.default_condition()
        metrics, g = fn(design, ca.DM(cond), ca.DM(self.evaluator.constants))
        names = self.evaluator.metric_names
        norm = self.normalisation
        F = 0
        for k, name in enumerate(OBJECTIVES):
            v = metrics[names.index(name)]
            s = (v - norm.minimum[k]) / (norm.maximum[k] - norm.minimum[k])
            F += self.weights[k] * (1 - s if SENSES[k] < 0 else s)
        return x, p, F, g

    def casadi_model(self, materials, *, smooth: float | None = 100.0, condition=None):
        """:meth:`casadi_model_parametric` with the materials fixed: returns ``(x, F, g)``."""
        pval = self.material_parameters(materials)
        x, p, F, g = self.casadi_model_parametric(smooth=smooth, condition=condition)
        F, g = ca.substitute([F, g], [p], [ca.DM(pval)])
        return x, F, g


__all__ = ["Evaluation", "MixingArmProblem", "SCORE_CLIP"]
