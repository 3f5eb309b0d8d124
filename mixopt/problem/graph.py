"""The mixing-arm problem as CasADi expressions: what the gradient solvers see.

:func:`parts` cuts the model into the pieces every route to it shares: the design vector as
an affine function of the genes and the material properties, the drive-sizing input, one
column per call of the per-condition graph, and the aggregation of those calls' metrics and
constraints into the raw fitness ``F`` and the constraint vector ``g``. :func:`parametric_graph`
inlines the graphs into one SX expression (CasADi's virtual machine, or a solver deriving its
own exact Hessian); :mod:`mixopt.optimisers.tangent_model` calls the compiled graphs column by
column and applies the same aggregation.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..evaluation.envelope import aggregation, condition_columns, constraint_scope, grid_columns, weighted_mean
from ..evaluation.mechanics import Ops
from ..evaluation.model import build_condition, build_sizing
from ..fitness.fitness import weighted_score
from ..fitness.provenance import model_fingerprint

__all__ = ["Parts", "constraint_rows", "model_key", "parametric_graph", "parts"]


@dataclass(frozen=True)
class Parts:
    """The pieces of the gradient model (see the module docstring).

    ``x``, ``p``: SX symbols of the continuous genes and the material properties; ``design``:
    the design vector (SX, affine in both); ``sizing``: the drive-sizing graph's input;
    ``columns``: ``(n_cols, 5)``, each row the condition input of one per-condition call;
    ``aggregate(ms, gs)``: ``(F, g)`` from the calls' metrics and constraints (lists of
    ``n_cols`` vectors, SX or numbers)."""

    x: ca.SX
    p: ca.SX
    design: ca.SX
    sizing: np.ndarray
    constants: np.ndarray
    columns: np.ndarray
    aggregate: Callable[[Sequence[Any], Sequence[Any]], tuple[Any, Any]]


def parts(problem, smooth: float | None, condition: ArrayLike | None = None) -> Parts:
    """The pieces of ``problem``'s gradient model at KS parameter ``smooth`` (None: exact
    maxima), over the envelope, or as built at ``condition`` (default: the problem's)."""
    space, ev = problem.space, problem.evaluator
    S = space.n_seg
    x = ca.SX.sym("x", space.n_continuous)
    p = ca.SX.sym("materials", 5 * S)
    xs = ca.vertcat(*space.full_continuous(ca.vertsplit(x))) if space.fixed else x  # + fixed genes
    # DesignSpace.to_evaluation in CasADi. Its joint range is x * pi / 180, numpy's np.radians
    # x * (pi / 180): the two differ by one ulp in about a quarter of the ranges. Kept so, as
    # either change would move the last bits of every committed gradient run; the rest of the
    # mapping agrees bit for bit (tests/test_score_mappings.py checks both).
    design = ca.vertcat(xs[:3 * S] / 1e3, xs[3 * S] * np.pi / 180, p)
    env = ev.envelope
    cond = condition if condition is not None else problem.condition
    lo, hi = env.load_range_n
    sizing = np.array([*env.angles_rad, env.concrete_weight_n, lo, hi])
    n_m, n_c = len(ev.metric_names), len(ev.constraint_names)
    obj_idx = [ev.metric_names.index(k) for k in problem.objective_names]
    norm = problem.normalisation

    def score(objs: list[Any]) -> Any:  # SX or float terms
        # the fitness's own weighted sum, unclipped: SCORE_CLIP's flat ends would give a
        # gradient solver a zero gradient (and a kink) where a score leaves [-1, 2], a full
        # sample range beyond the normalisation's extremes; inside, the two agree exactly
        # (tests/test_score_mappings.py), and every run's reported fitness is the numpy one
        return weighted_score(objs, norm, problem.weights, clip=False)

    if cond is not None:
        columns = condition_columns(np.asarray(cond, float).reshape(1, 3), ev.n_loads)
        kept = range(n_c) if problem.kept_constraints is None else problem.kept_constraints

        def aggregate(ms, gs):
            return score([ms[0][i] for i in obj_idx]), ca.vertcat(*[gs[0][int(j)] for j in kept])
    else:
        columns = np.array(grid_columns(env.loads_n, env.angles_rad, env.concrete_weight_n, ev.n_loads))
        rows = constraint_rows(problem)
        w = env.weights.ravel()
        # each objective aggregates as its metric does in the numpy envelope (the metric table)
        how = [aggregation(k, env.aggregate) for k in problem.objective_names]
        ops = Ops(smooth)

        def aggregate(ms, gs):
            per_obj: list[list[Any]] = [[ms[a][l * n_m + i] for a in range(len(ms)) for l in range(ev.n_loads)]
                                        for i in obj_idx]
            g_rows = [gs[a][l * n_c + j] for j, a, l in rows]
            objs = [weighted_mean(v, w) if h == "mean" else ops.max(v, 1.0) if h == "max" else ops.min(v, 1.0)
                    for h, v in zip(how, per_obj)]
            return score(objs), ca.vertcat(*g_rows)

    return Parts(x, p, design, sizing, np.asarray(ev.constants, float), columns, aggregate)


def parametric_graph(problem, smooth: float | None, condition: ArrayLike | None = None):
    """``(x, p, F, g)`` as one SX graph (see
    :meth:`~mixopt.problem.problem.MixingArmProblem.casadi_model_parametric`)."""
    ev = problem.evaluator
    S, samples = problem.space.n_seg, ev.config.samples
    pt = parts(problem, smooth, condition)
    consts = ca.DM(pt.constants)
    rated = build_sizing(S, samples, len(ev.envelope.angles_rad), smooth=smooth, layout=ev.layout)(
        pt.design, ca.DM(pt.sizing), consts)
    fc = build_condition(S, samples, ev.n_loads, smooth=smooth, layout=ev.layout)
    ms, gs = [], []
    for col in pt.columns:
        m, g = fc(pt.design, rated, ca.DM(col), consts)
        ms.append(m)
        gs.append(g)
    F, g = pt.aggregate(ms, gs)
    return pt.x, pt.p, F, g


def model_key(problem, smooth: float | None = 100.0) -> str | None:
    """Digest of every number :func:`parametric_graph` puts in its graph, and of the model code
    (None if the problem's evaluator is not compiled)."""
    if not problem.evaluator.compiled:
        return None
    norm, idx = problem.normalisation, problem.kept_constraints
    data = [problem.fingerprint(), model_fingerprint(), smooth, problem.evaluator.constants.tolist(),
            problem.weights.tolist(), norm.minimum.tolist(), norm.maximum.tolist(), None if idx is None else idx.tolist(),
            None if problem.condition is None else problem.condition.tolist()]
    return hashlib.sha256(json.dumps(data).encode()).hexdigest()[:16]


def constraint_rows(problem) -> list[tuple[int, int, int]]:
    """See :meth:`~mixopt.problem.problem.MixingArmProblem.gradient_constraint_rows`."""
    n_a, n_l = problem.envelope.shape
    rows = []
    names = problem.evaluator.constraint_names
    idx = problem.kept_constraints
    kept = set(range(len(names)) if idx is None else idx.tolist())
    for a in range(n_a):
        for l in range(n_l):
            for j, name in enumerate(names):
                if j not in kept or name.startswith("overload_"):
                    continue
                scope = constraint_scope(name)
                if scope == "condition" or (scope == "angle" and l == 0) or (scope == "design" and a == l == 0):
                    rows.append((j, a, l))
    return rows
