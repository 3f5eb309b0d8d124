"""Layer 5: the design problem every optimiser sees.

``MixingArmProblem`` declares ``n_var, xl, xu, integrality, n_obj, n_constr`` and evaluates a
whole population ``X`` of shape ``(n_pop, n_var)`` in one compiled call (pymoo's convention,
with constraint values named ``constraints``, ``<= 0`` feasible). Gradient-based solvers get
the same model as a CasADi graph (:meth:`MixingArmProblem.casadi_model`), so their
derivatives are exact.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..evaluation.config import EvaluationConfig, default_config, load_config, with_overrides
from ..evaluation.envelope import Envelope
from ..evaluation.evaluator import Evaluator, material_row
from ..fitness.fitness import (
    FEASIBILITY_TOL,
    OBJECTIVES,
    SCORE_CLIP,
    SENSES,
    FitnessSettings,
    Normalisation,
    fitness,
    fitness_settings,
    penalised,
)
from ..spec.checks import SpecError
from ..spec.mixing_arm import MixingArmSpec
from ..spec.problem import ProblemSpec, default_problem_spec, load_problem_spec
from . import graph
from .design_space import DesignSpace
from .normalisation import normalisation_for, problem_fingerprint

#: the per-design arrays of an :class:`Evaluation` (what ``take`` and ``concat`` index and join)
_ROWS = ("X", "objectives", "constraints", "fitness", "fitness_raw", "feasible", "violation", "metrics")


@dataclass(frozen=True)
class Evaluation:
    """What ``evaluate`` returns for a population of ``n_pop`` designs (rows): the one record
    of every problem in the package (the mixing arm, the sizing sub-problem, the textbook test
    problems). ``metrics`` and the names are the mixing arm's extra (None / empty elsewhere);
    :meth:`scored` computes the penalty, the one rule of :func:`mixopt.fitness.fitness.penalised`."""

    X: np.ndarray  # (n_pop, n_var) genes
    objectives: np.ndarray  # (n_pop, n_obj): the problem's objectives (default: mass, stiffness, strength, efficiency)
    constraints: np.ndarray  # (n_pop, n_constr), <= 0 feasible
    fitness: np.ndarray  # (n_pop,) penalised: feasible designs always above infeasible ones
    fitness_raw: np.ndarray  # (n_pop,) the weighted sum F, whatever the constraints
    feasible: np.ndarray  # (n_pop,) bool
    violation: np.ndarray  # (n_pop,) sum of positive constraint values
    metrics: np.ndarray | None = None  # (n_pop, n_metrics) every metric of the evaluation model
    metric_names: tuple[str, ...] = ()
    constraint_names: tuple[str, ...] = ()

    @classmethod
    def scored(cls, X: np.ndarray, objectives: np.ndarray, constraints: np.ndarray, raw: np.ndarray,
               floor: float) -> Evaluation:
        """The record of designs whose unpenalised fitness is ``raw``, penalised below ``floor``."""
        pen, feasible, viol = penalised(raw, constraints, floor)
        return cls(X, objectives, constraints, pen, raw, feasible, viol)

    @classmethod
    def of(cls, ev: Any, *, metrics: bool = True) -> Evaluation:
        """Any record carrying the optimiser protocol's six arrays (``EvaluationLike``: a
        plug-in problem's own type) as an :class:`Evaluation` of numpy arrays; ``X`` is empty
        (zero columns) when the record has none, and ``metrics=False`` drops the metrics (what
        a budget counter keeps per design)."""
        if isinstance(ev, cls) and (metrics or ev.metrics is None):
            return ev
        a = {k: np.asarray(getattr(ev, k)) for k in _ROWS[1:-1]}
        X = getattr(ev, "X", None)
        m = getattr(ev, "metrics", None) if metrics else None
        return cls(np.empty((len(a["fitness"]), 0)) if X is None else np.asarray(X), a["objectives"], a["constraints"],
                   a["fitness"], a["fitness_raw"], a["feasible"], a["violation"],
                   None if m is None else np.asarray(m), tuple(getattr(ev, "metric_names", ())) if m is not None else (),
                   tuple(getattr(ev, "constraint_names", ())))

    def take(self, idx: slice | np.ndarray) -> Evaluation:
        """The designs (rows) ``idx``: every per-design array indexed alike."""
        rows: dict[str, Any] = {k: getattr(self, k)[idx] for k in _ROWS if getattr(self, k) is not None}
        return replace(self, **rows)

    @classmethod
    def concat(cls, parts: Iterable[Evaluation]) -> Evaluation:
        """The designs of ``parts``, in order, as one record (the names are the first part's;
        metrics are kept only when every part has them)."""
        parts = list(parts)
        if not parts:
            raise ValueError("Evaluation.concat needs at least one part, got none")
        rows: dict[str, Any] = {k: np.concatenate([getattr(p, k) for p in parts]) for k in _ROWS
                                if all(getattr(p, k) is not None for p in parts)}
        if "metrics" not in rows:
            rows.update(metrics=None, metric_names=())
        return replace(parts[0], **rows)

    def metric(self, name: str) -> np.ndarray:
        if self.metrics is None:
            raise KeyError(f"this evaluation carries no metrics, so none named {name!r}")
        return self.metrics[..., self.metric_names.index(name)]

    def row(self, i: int) -> dict[str, float | bool]:
        d: dict[str, float | bool] = {"fitness": float(self.fitness[i]), "fitness_raw": float(self.fitness_raw[i]),
             "feasible": bool(self.feasible[i]), "violation": float(self.violation[i])}
        if self.metrics is not None:
            d.update({k: float(v) for k, v in zip(self.metric_names, self.metrics[i])})
        d.update({f"g_{k}": float(v) for k, v in zip(self.constraint_names, self.constraints[i])})
        return d


class MixingArmProblem:
    """The structural design problem of the mixing arm (paper sections 2.3.1-2.3.2).

    Parameters
    ----------
    base : MixingArmSpec, optional - the baseline arm (default: the problem file's)
    config : EvaluationConfig, optional - model constants (default: the problem file's model
        file, ``model.toml``, with its overrides)
    settings : FitnessSettings, optional - AHP matrix and sampling settings (default: the problem file's)
    weights : array (n_obj,), optional - override the AHP weights (default problem: mass,
        stiffness, strength, efficiency)
    normalisation : Normalisation, optional - default: the problem's own sample
        (``mixopt.problem.normalisation.normalisation_for``)
    compiled : bool, optional - compiled C evaluation (default: if a C compiler is present)
    spec : ProblemSpec, optional - the problem file (default: the shipped
        ``mixopt/spec/data/mixing_arm_problem.toml``); see :func:`load_problem`
    """

    objective_names: tuple[str, ...] = OBJECTIVES
    objective_senses: tuple[int, ...] = SENSES

    def __init__(self, base: MixingArmSpec | None = None, config: EvaluationConfig | None = None, *,
                 settings: FitnessSettings | None = None, weights: ArrayLike | None = None,
                 normalisation: Normalisation | None = None, compiled: bool | None = None,
                 condition: ArrayLike | None = None, spec: ProblemSpec | None = None):
        self.spec = spec = spec or default_problem_spec()
        self.base = base or spec.arm
        self.evaluator = Evaluator(config or spec_config(spec), self.base, compiled=compiled)
        bounds = tuple((s.length_mm, s.outer_diameter_mm, s.wall_thickness_mm) for s in spec.segments)
        all_keys = tuple(self.base.catalogue.keys)
        mats = tuple(s.materials for s in spec.segments)
        if len(bounds) != len(self.base.segments):
            raise SpecError(f"{spec.source}: the design space has {len(bounds)} segments, the arm "
                            f"{len(self.base.segments)}")
        self.space = DesignSpace(self.base, bounds, spec.joint_range_deg,
                                 None if all(m == all_keys for m in mats) else mats, spec.fixed_genes)
        metric_names = self.evaluator.metric_names
        unknown = [k for k in spec.objective_names if k not in metric_names]
        if unknown:
            raise SpecError(f"{spec.source}: objective metrics {unknown!r} are not metrics of the evaluation; "
                            f"known: {list(metric_names)!r}")
        self.objective_names, self.objective_senses = spec.objective_names, spec.senses
        if settings is None:
            try:
                settings = fitness_settings(spec.criteria, spec.ahp_upper_triangle, spec.normalisation_samples,
                                            spec.normalisation_seed)
            except SpecError as e:
                raise SpecError(f"{spec.source}: {e}") from None
        self.settings = settings
        n_obj = len(self.objective_names)
        w = self.settings.weights if weights is None else np.asarray(weights, float)
        if w.shape != (n_obj,) or np.any(~np.isfinite(w)) or np.any(w < 0) or not np.isclose(w.sum(), 1.0):
            raise ValueError(f"weights must be {n_obj} non-negative numbers summing to 1 (one per objective "
                             f"{list(self.objective_names)}), got {weights!r}")
        self.weights = w
        if normalisation is not None and (tuple(normalisation.objectives) != tuple(self.objective_names)
                                          or tuple(normalisation.senses) != tuple(self.objective_senses)):
            raise SpecError(f"normalisation is of objectives {list(normalisation.objectives)} with senses "
                            f"{list(normalisation.senses)}, the problem's are {list(self.objective_names)} with "
                            f"{list(self.objective_senses)}")
        self._normalisation = normalisation
        self.condition = None if condition is None else np.asarray(condition, float)
        # the constraint families the problem keeps (None: all, the columns pass unchanged)
        names = self.evaluator.constraint_names
        keep = [j for j, k in enumerate(names) if constraint_family(k) in spec.constraint_families]
        self._constraint_idx = None if len(keep) == len(names) else np.array(keep)

    @property
    def kept_constraints(self) -> np.ndarray | None:
        """The evaluator's constraint indices the problem keeps (None: all of them)."""
        return self._constraint_idx

    # -- declaration ------------------------------------------------------------------------
    @property
    def normalisation(self) -> Normalisation:
        if self._normalisation is None:
            self._normalisation = normalisation_for(self, default_fingerprint=default_fingerprint())
        return self._normalisation

    def fingerprint(self) -> str:
        """What the problem's normalisation sample is keyed by (``problem_fingerprint``)."""
        return problem_fingerprint(self)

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
        return len(self.objective_names)

    @property
    def constraint_names(self) -> tuple[str, ...]:
        names = self.evaluator.constraint_names
        return names if self._constraint_idx is None else tuple(names[j] for j in self._constraint_idx)

    def _kept(self, constraints: np.ndarray) -> np.ndarray:
        return constraints if self._constraint_idx is None else constraints[..., self._constraint_idx]

    @property
    def n_constr(self) -> int:
        return len(self.constraint_names)

    def encode(self, arm: MixingArmSpec) -> np.ndarray:
        return self.space.encode(arm)

    def decode(self, x: ArrayLike) -> MixingArmSpec:
        return self.space.decode(x)

    def describe(self, x: ArrayLike) -> dict[str, Any]:
        """Design ``x`` in words: each segment's tube and material, and the joint range (JSON-friendly)."""
        arm = self.decode(x)
        return {"segments": [{"name": t.label, "length_mm": t.length_m * 1e3,
                              "outer_diameter_mm": t.section.outer_diameter_m * 1e3,
                              "wall_thickness_mm": t.section.wall_thickness_m * 1e3, "material": t.material.key}
                             for t in arm.segments],
                "joint_range_deg": float(np.degrees(arm.working_range_rad))}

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
            metrics, constraints = self.evaluator.evaluate(D)
        else:
            metrics, constraints = self.evaluator.evaluate_conditions(D, cond, rated=rated)
        return metrics, self._kept(constraints)

    def record(self, X: np.ndarray, metrics: np.ndarray, constraints: np.ndarray) -> Evaluation:
        names = self.evaluator.metric_names
        objectives = metrics[..., [names.index(k) for k in self.objective_names]]
        shape = objectives.shape[:-1]
        raw, pen, feas, viol = fitness(objectives.reshape(-1, self.n_obj),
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
        return self.record(X, m, self._kept(g))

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
        return np.concatenate([material_row(self.space.material(s, m)) for s, m in enumerate(materials)])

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
        return graph.parametric_graph(self, smooth, condition)

    def casadi_model_key(self, smooth: float | None = 100.0) -> str | None:
        """Digest of every number :meth:`casadi_model_parametric` puts in its graph, and of the model
        code: the disk-cache key of its compiled derivatives (None if not ``compiled``)."""
        return graph.model_key(self, smooth)

    def gradient_constraint_rows(self) -> list[tuple[int, int, int]]:
        """``(constraint index, angle index, load index)`` of each row of the gradient model's
        ``g`` over the envelope (the index into the evaluator's constraints; the problem's
        constraint set only): design-only constraints once, pose constraints per boom angle,
        load-dependent ones per condition (an identical repeated row would make the constraint
        Jacobian rank-deficient). The drive-overload constraints are left out: over the
        envelope they hold by construction (each drive is sized over these very conditions,
        with the sizing margin), so they carry no information for the solver."""
        return graph.constraint_rows(self)

    def casadi_model(self, materials: Iterable[int], *, smooth: float | None = 100.0,
                     condition: ArrayLike | None = None) -> tuple[ca.SX, ca.SX, ca.SX]:
        """:meth:`casadi_model_parametric` with the materials fixed: returns ``(x, F, g)``."""
        pval = self.material_parameters(materials)
        x, p, F, g = self.casadi_model_parametric(smooth=smooth, condition=condition)
        F, g = ca.substitute([F, g], [p], [ca.DM(pval)])
        return x, F, g


def constraint_family(name: str) -> str:
    """The family of a constraint column (``torque_limit_2`` -> ``torque_limit``)."""
    head, _, tail = name.rpartition("_")
    return head if tail.isdigit() else name


def spec_config(spec: ProblemSpec) -> EvaluationConfig:
    """The evaluation-model constants of a problem file: its model file, with its overrides."""
    config = load_config(spec.model_path) if spec.model_path else default_config()
    if not spec.model_overrides:
        return config
    return with_overrides(config, {sec: dict(kv) for sec, kv in spec.model_overrides}, spec.source)


@cache
def default_fingerprint() -> str:
    """The fingerprint of the default problem (the one whose sample ships in the package)."""
    return problem_fingerprint(MixingArmProblem(normalisation=_PLACEHOLDER))


def load_problem(path: str | Path, **kwargs: Any) -> MixingArmProblem:
    """The design problem of a problem file (see ``mixopt.spec.problem``); keyword
    arguments as :class:`MixingArmProblem`. Every check of the file runs here, at load time."""
    return MixingArmProblem(spec=load_problem_spec(path), **kwargs)


#: stands in for the sample while the default problem is built only to be fingerprinted
_PLACEHOLDER = Normalisation(np.zeros(len(OBJECTIVES)), np.ones(len(OBJECTIVES)), np.zeros(len(OBJECTIVES)),
                             np.ones(len(OBJECTIVES)), {})

__all__ = ["Evaluation", "MixingArmProblem", "SCORE_CLIP", "constraint_family", "load_problem", "spec_config"]
