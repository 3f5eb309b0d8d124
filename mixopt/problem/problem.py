"""Layer 5: the design problem every optimiser sees.

``MixingArmProblem`` declares ``n_var, xl, xu, integrality, n_obj, n_constr`` and evaluates a
whole population ``X`` of shape ``(n_pop, n_var)`` in one compiled call (pymoo's convention,
with constraint values named ``constraints``, ``<= 0`` feasible). Gradient-based solvers get
the same model as a CasADi graph (:meth:`MixingArmProblem.casadi_model`), so their
derivatives are exact.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..evaluation.config import EvaluationConfig
from ..evaluation.envelope import Envelope, constraint_scope, weighted_mean
from ..evaluation.evaluator import Evaluator, material_row
from ..evaluation.mechanics import Ops
from ..evaluation.model import build_condition, build_sizing
from ..fitness.fitness import (
    FEASIBILITY_TOL,
    OBJECTIVES,
    SCORE_CLIP,
    SENSES,
    FitnessSettings,
    Normalisation,
    default_settings,
    fitness,
    load_normalisation,
)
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
        return self.metrics[..., self.metric_names.index(name)]

    def row(self, i: int) -> dict[str, float | bool]:
        d: dict[str, float | bool] = {"fitness": float(self.fitness[i]), "fitness_raw": float(self.fitness_raw[i]),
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
                 settings: FitnessSettings | None = None, weights: ArrayLike | None = None,
                 normalisation: Normalisation | None = None, compiled: bool | None = None,
                 condition: ArrayLike | None = None) -> None:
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

    def repair(self, X: ArrayLike) -> np.ndarray:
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

    def decode(self, x: ArrayLike) -> MixingArmSpec:
        return self.space.decode(x)

    @property
    def baseline_x(self) -> np.ndarray:
        return self.encode(self.base)

    # -- evaluation -------------------------------------------------------------------------
    @property
    def envelope(self) -> Envelope:
        """The working envelope (:class:`~mixopt.evaluation.envelope.Envelope`) every design must serve."""
        return self.evaluator.envelope

    def evaluate_metrics(self, X: ArrayLike, condition: ArrayLike | None = None, *, rated: ArrayLike | None = None,
                         checked: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """Raw metrics and constraints, ``(n_pop, n_metrics)`` and ``(n_pop, n_constr)``:
        over the envelope, or as built at ``condition`` (see :meth:`evaluate`); ``checked=True``:
        ``X`` has passed ``space.check`` already."""
        D = self.space.to_evaluation(np.asarray(X, float), checked=checked)
        cond = self.condition if condition is None else condition
        if cond is None:
            if rated is not None:
                raise ValueError("rated (drives as built) needs a condition: over the envelope the drives are sized")
            return self.evaluator.evaluate(D)
        return self.evaluator.evaluate_conditions(D, cond, rated=rated)

    def record(self, X: np.ndarray, metrics: np.ndarray, constraints: np.ndarray) -> Evaluation:
        names = self.evaluator.metric_names
        objectives = metrics[..., [names.index(k) for k in OBJECTIVES]]
        shape = objectives.shape[:-1]
        raw, pen, feas, viol = fitness(objectives.reshape(-1, len(OBJECTIVES)),
                                       constraints.reshape(-1, constraints.shape[-1]), self.normalisation,
                                       self.weights)
        return Evaluation(X, objectives, constraints, pen.reshape(shape), raw.reshape(shape), feas.reshape(shape),
                          viol.reshape(shape), metrics, names, self.constraint_names)

    def evaluate(self, X: ArrayLike, condition: ArrayLike | None = None, *, rated: ArrayLike | None = None) -> Evaluation:
        """Evaluate a population ``X`` of shape ``(n_pop, n_var)``.

        Without ``condition`` (the design problem): over the working envelope, objectives
        aggregated (``model.toml`` ``[envelope]``), every constraint at every condition of its
        grid. With ``condition`` ``(resistance N, concrete weight N, boom angle rad)``, ``(3,)``
        or ``(n_pop, 3)``: the designs as built (drives sized over the envelope) at that one
        condition; ``rated`` (rated torque per joint, ``(n_joints,)`` or ``(n_pop, n_joints)``)
        gives the drives instead.
        """
        X = self.space.check(X)  # once per call: to_evaluation is told not to check again
        metrics, constraints = self.evaluate_metrics(X, condition, rated=rated, checked=True)
        return self.record(X, metrics, constraints)

    def evaluate_grid(self, X: ArrayLike, loads_n: ArrayLike, angles_rad: ArrayLike, *,
                      rated: ArrayLike | None = None) -> Evaluation:
        """The designs as built at every condition of ``angles_rad x loads_n``: every array of
        the record has shape ``(n_pop, n_angles, n_loads, ...)``. ``rated`` (drives) defaults
        to the ones sized over the envelope."""
        X = self.space.check(X)
        m, g = self.evaluator.evaluate_grid(self.space.to_evaluation(X, checked=True), loads_n, angles_rad, rated=rated)
        return self.record(X, m, g)

    def envelope_check(self, X: ArrayLike, density: int = 4) -> list[dict[str, Any]]:
        """Check designs on a grid ``density`` times denser than the optimisation grid, per axis.

        Returns one dict per design: ``feasible`` (every constraint met at every condition),
        the grid size, the worst constraint and where it occurs, and the failing conditions.
        """
        env = self.envelope
        if isinstance(density, bool) or int(density) != density or density < 1:
            raise ValueError(f"density must be an integer >= 1, got {density!r}")
        n_a, n_l = env.shape
        fine = self.evaluator.config.envelope(load_points=density * (n_l - 1) + 1,
                                              angle_points=density * (n_a - 1) + 1)
        ev = self.evaluate_grid(X, fine.loads_n, fine.angles_rad)
        out = []
        for i in range(ev.constraints.shape[0]):
            g = ev.constraints[i]
            a, l, c = np.unravel_index(np.argmax(g), g.shape)
            fails = np.argwhere(g.max(-1) > FEASIBILITY_TOL)
            out.append({"feasible": bool(len(fails) == 0), "conditions": int(g.shape[0] * g.shape[1]),
                        "angles_deg": [float(np.degrees(v)) for v in fine.angles_rad], "loads_n": list(fine.loads_n),
                        "worst_constraint": self.constraint_names[c], "worst_value": float(g[a, l, c]),
                        "worst_at": {"boom_angle_deg": float(np.degrees(fine.angles_rad[a])),
                                     "mixing_resistance_n": float(fine.loads_n[l])},
                        "failing": [{"boom_angle_deg": float(np.degrees(fine.angles_rad[j])),
                                     "mixing_resistance_n": float(fine.loads_n[k]),
                                     "violated": [self.constraint_names[q] for q in np.flatnonzero(g[j, k] > FEASIBILITY_TOL)]}
                                    for j, k in fails]})
        return out

    # -- the same model as a CasADi graph -------------------------------------------------------
    def material_parameters(self, materials: Iterable[int]) -> np.ndarray:
        """The material-property vector of ``materials`` (one catalogue index per segment)."""
        S = self.space.n_seg
        materials = [int(m) for m in materials]
        if len(materials) != S:
            raise ValueError(f"materials must hold {S} indices, got {materials!r}")
        return np.concatenate([material_row(self.space.catalogue.by_index(m)) for m in materials])

    def casadi_model_parametric(self, *, smooth: float | None = 100.0,
                                condition: ArrayLike | None = None) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """The model over the continuous genes with the material properties as a parameter.

        Returns ``(x, p, F, g)``: ``x`` an ``SX`` symbol of the ``n_continuous`` genes (units
        of the gene vector), ``p`` an ``SX`` symbol of the material properties (see
        :meth:`material_parameters`), ``F`` the raw weighted-sum fitness (unclipped, to
        maximise) and ``g`` the constraint vector (``<= 0`` feasible): over the envelope, each
        constraint at every condition it depends on (design-only ones once, pose ones per
        boom angle, load-dependent ones per condition), so the solver sees the worst case
        exactly. ``smooth`` is the KS aggregation parameter of the peaks over the cycle (None:
        exact, non-smooth maxima); the worst-case objective aggregate uses it over the
        conditions too. ``condition`` gives the as-built model at one condition instead. One
        solver built on this graph serves every material assignment.
        """
        S = self.space.n_seg
        ev = self.evaluator
        samples = ev.config.samples
        x = ca.SX.sym("x", self.space.n_continuous)
        p = ca.SX.sym("materials", 5 * S)
        design = ca.vertcat(x[:3 * S] / 1e3, x[3 * S] * np.pi / 180, p)
        consts = ca.DM(ev.constants)
        env = ev.envelope
        cond = condition if condition is not None else self.condition
        lo, hi = env.load_range_n
        sizing = ca.DM([*env.angles_rad, env.concrete_weight_n, lo, hi])
        rated = build_sizing(S, samples, len(env.angles_rad), smooth=smooth)(design, sizing, consts)
        fc = build_condition(S, samples, ev.n_loads, smooth=smooth)
        n_m, n_c = len(ev.metric_names), len(self.constraint_names)
        obj_idx = [ev.metric_names.index(k) for k in OBJECTIVES]
        norm = self.normalisation

        def score(objs: list[Any]) -> Any:  # SX or float terms
            F = 0
            for k in range(len(OBJECTIVES)):
                s = (objs[k] - norm.minimum[k]) / (norm.maximum[k] - norm.minimum[k])
                F += self.weights[k] * (1 - s if SENSES[k] < 0 else s)
            return F

        if cond is not None:
            c = np.asarray(cond, float).ravel()
            m, g = fc(design, rated, ca.DM([c[2], c[1]] + [c[0]] * ev.n_loads), consts)
            return x, p, score([m[i] for i in obj_idx]), g[:n_c]
        per_obj: list[list[Any]] = [[] for _ in OBJECTIVES]
        per_angle = []
        for angle in env.angles_rad:
            m, g = fc(design, rated, ca.DM([angle, env.concrete_weight_n, *env.loads_n]), consts)
            per_angle.append(g)
            for l in range(ev.n_loads):
                for k, i in enumerate(obj_idx):
                    per_obj[k].append(m[l * n_m + i])
        g_rows = [per_angle[a][l * n_c + j] for j, a, l in self.gradient_constraint_rows()]
        w = env.weights.ravel()
        if env.aggregate == "mean":
            objs = [weighted_mean(v, w) for v in per_obj]
        else:
            ops = Ops(smooth)
            objs = [ops.max(v, 1.0) if SENSES[k] < 0 else ops.min(v, 1.0) for k, v in enumerate(per_obj)]
        return x, p, score(objs), ca.vertcat(*g_rows)

    def gradient_constraint_rows(self) -> list[tuple[int, int, int]]:
        """``(constraint index, angle index, load index)`` of each row of the gradient model's
        ``g`` over the envelope: design-only constraints once, pose constraints per boom angle,
        load-dependent ones per condition (an identical repeated row would make the constraint
        Jacobian rank-deficient). The drive-overload constraints are left out: over the
        envelope they hold by construction (each drive is sized over these very conditions,
        with the sizing margin), so they carry no information for the solver."""
        n_a, n_l = self.envelope.shape
        rows = []
        for a in range(n_a):
            for l in range(n_l):
                for j, name in enumerate(self.constraint_names):
                    if name.startswith("overload_"):
                        continue
                    scope = constraint_scope(name)
                    if scope == "condition" or (scope == "angle" and l == 0) or (scope == "design" and a == l == 0):
                        rows.append((j, a, l))
        return rows

    def casadi_model(self, materials: Iterable[int], *, smooth: float | None = 100.0,
                     condition: ArrayLike | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
        """:meth:`casadi_model_parametric` with the materials fixed: returns ``(x, F, g)``."""
        pval = self.material_parameters(materials)
        x, p, F, g = self.casadi_model_parametric(smooth=smooth, condition=condition)
        F, g = ca.substitute([F, g], [p], [ca.DM(pval)])
        return x, F, g


__all__ = ["Evaluation", "MixingArmProblem", "SCORE_CLIP"]
