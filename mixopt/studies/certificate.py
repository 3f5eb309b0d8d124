"""A first-order (KKT) certificate of a design on the exact model, materials fixed.

The gradient model's exact form (``smooth=None``: true maxima over the cycle's samples and the
envelope's conditions, :func:`mixopt.optimisers.gradient_model.model_functions`) is piecewise
smooth. At a local optimum of the continuous genes ``z = (x - xl) / (xu - xl)`` with the
material assignment fixed, ``max F(z) s.t. g(z) <= 0, 0 <= z <= 1``, the KKT conditions read

.. math::

    \\nabla F = \\sum_{i \\in A} \\lambda_i \\nabla g_i + \\sum_{j \\in U} \\mu_j e_j
    - \\sum_{j \\in L} \\nu_j e_j, \\qquad \\lambda, \\mu, \\nu \\ge 0,

over the active constraints ``A`` (``g_i >= -active_tol``) and the genes at their upper (``U``)
and lower (``L``) bounds. :func:`kkt_certificate` solves for the multipliers by non-negative
least squares (``scipy.optimize.nnls``), independently of the solver that found the point,
and reports the stationarity residual relative to ``|grad F|``.

The derivatives are CasADi's exact first derivatives of that graph, which are the true ones
where every maximum is attained by one sample (or by samples of equal gradient). The
certificate checks this itself: it compares them with central differences of the problem's
own compiled evaluation (``problem.evaluate``, a different code path), so a point on a kink
shows as a disagreement rather than as a false certificate.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from scipy.optimize import nnls

from ..optimisers.gradient_model import continuous_bounds, model_functions

__all__ = ["ACTIVE_TOL", "BOUND_TOL", "FD_STEP", "kkt_certificate", "row_names", "summary"]

#: a constraint within this of zero is active (the reference's solves stop at ``g <= 0`` to
#: IPOPT's tolerance, about 1e-8; inactive constraints of this problem are further than 1e-4)
ACTIVE_TOL = 1e-6
#: a scaled gene within this of 0 or 1 is at its bound
BOUND_TOL = 1e-7
#: central-difference step in the scaled genes (truncation ~ step^2, rounding ~ 1e-16 / step)
FD_STEP = 1e-5


def row_names(problem, n_rows: int) -> list[str]:
    """A name for each row of the gradient model's ``g``: ``name@a<angle>l<load>`` over the
    envelope (:meth:`~mixopt.problem.problem.MixingArmProblem.gradient_constraint_rows`), the
    problem's constraint names at one condition, ``g[i]`` for another problem."""
    names = list(getattr(problem, "constraint_names", ()))
    if getattr(problem, "condition", None) is None and hasattr(problem, "gradient_constraint_rows"):
        every = problem.evaluator.constraint_names
        out = [f"{every[j]}@a{a}l{l}" for j, a, l in problem.gradient_constraint_rows()]
        if len(out) == n_rows:
            return out
    return names if len(names) == n_rows else [f"g[{i}]" for i in range(n_rows)]


def _split(problem, x) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    integ = np.asarray(problem.integrality, bool)
    x = np.asarray(x, float)
    lo, hi = continuous_bounds(problem)
    z = (x[~integ] - lo) / (hi - lo)
    return z, np.asarray(problem.material_parameters(np.rint(x[integ]).astype(int)), float), integ


def _exact_fd(problem, x, integ, step: float) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of ``(fitness_raw, constraints)`` of ``problem.evaluate`` in the
    scaled genes (one-sided at a bound: the design space refuses a gene outside it)."""
    lo, hi = continuous_bounds(problem)
    cols = np.flatnonzero(~integ)
    x = np.asarray(x, float)
    X = np.tile(x, (2 * len(cols), 1))
    for k, c in enumerate(cols):
        X[2 * k, c] = min(x[c] + step * (hi[k] - lo[k]), hi[k])
        X[2 * k + 1, c] = max(x[c] - step * (hi[k] - lo[k]), lo[k])
    dz = (X[0::2, cols] - X[1::2, cols]).diagonal() / (hi - lo)
    ev = problem.evaluate(X)
    f, g = np.asarray(ev.fitness_raw, float), np.asarray(ev.constraints, float)
    return (f[0::2] - f[1::2]) / dz, ((g[0::2] - g[1::2]) / dz[:, None]).T


def kkt_certificate(problem, x, *, active_tol: float = ACTIVE_TOL, bound_tol: float = BOUND_TOL,
                    fd_step: float = FD_STEP) -> dict[str, Any]:
    """The certificate of design ``x`` (a full gene vector) on ``problem``'s exact model.

    Returns a JSON-ready dict: ``kkt_residual`` (``|grad F - A lambda| / max(|grad F|, 1e-12)``),
    the active constraints with their values and multipliers, the genes at a bound with
    theirs, and ``derivative_check``: the largest difference between the graph's derivatives
    and central differences of ``problem.evaluate``, relative to the largest derivative of that
    row (``rows_compared`` over ``F`` and the active constraints).
    """
    z, p, integ = _split(problem, x)
    fn, jac = model_functions(problem, None)
    F, g = (np.asarray(v, float).ravel() for v in fn(z, p))
    dF, dg = (np.asarray(v, float) for v in jac(z, p))
    dF = dF.ravel()
    names = row_names(problem, len(g))
    active = np.flatnonzero(g >= -active_tol)
    upper, lower = np.flatnonzero(z >= 1 - bound_tol), np.flatnonzero(z <= bound_tol)
    n = len(z)
    cols = [dg[i] for i in active] + [np.eye(n)[j] for j in upper] + [-np.eye(n)[j] for j in lower]
    A = np.array(cols).T if cols else np.zeros((n, 0))
    mult, _ = nnls(A, dF) if cols else (np.zeros(0), 0.0)
    resid = dF - A @ mult
    scale = max(float(np.linalg.norm(dF)), 1e-12)
    na = len(active)

    fd_F, fd_g = _exact_fd(problem, x, integ, fd_step)
    ev_names = list(problem.constraint_names)
    # the exact model's constraint rows map to problem.evaluate's columns by name where they
    # match (an envelope problem aggregates its rows by condition: compared through F only)
    rows = [("F", dF, fd_F)]
    for i in active:
        base = names[i].split("@")[0]
        if base in ev_names:
            rows.append((names[i], dg[i], fd_g[ev_names.index(base)]))
    check: list[dict[str, Any]] = []
    worst = 0.0
    for nm, ad, fd in rows:
        denom = max(float(np.max(np.abs(ad))), float(np.max(np.abs(fd))), 1e-12)
        diff = float(np.max(np.abs(ad - fd)) / denom)
        check.append({"row": nm, "max_rel_difference": diff})
        worst = max(worst, diff)
    return {
        "space": "scaled continuous genes z = (x - xl) / (xu - xl); maximise F s.t. g <= 0, 0 <= z <= 1",
        "model": "exact (smooth=None): true maxima, CasADi's first derivatives",
        "fitness_raw": float(F[0]),
        "kkt_residual": float(np.linalg.norm(resid) / scale),
        "grad_norm": float(np.linalg.norm(dF)),
        "max_constraint": float(np.max(g)) if len(g) else None,
        "active_tol": active_tol, "bound_tol": bound_tol,
        "active_constraints": [{"name": names[i], "value": float(g[i]), "multiplier": float(mult[k])}
                               for k, i in enumerate(active)],
        "genes_at_upper_bound": [{"gene": int(j), "multiplier": float(mult[na + k])} for k, j in enumerate(upper)],
        "genes_at_lower_bound": [{"gene": int(j), "multiplier": float(mult[na + len(upper) + k])}
                                 for k, j in enumerate(lower)],
        "degrees_of_freedom": int(n - np.linalg.matrix_rank(A)) if cols else n,
        "derivative_check": {"fd_step": fd_step, "rows": check,
                             "max_rel_difference": worst},
    }


def summary(cert: dict[str, Any]) -> dict[str, Any]:
    """The few numbers of a certificate that a table shows (per material assignment)."""
    return {"kkt_residual": cert["kkt_residual"], "max_constraint": cert["max_constraint"],
            "active": [a["name"] for a in cert["active_constraints"]],
            "at_bounds": len(cert["genes_at_upper_bound"]) + len(cert["genes_at_lower_bound"]),
            "min_multiplier": min((a["multiplier"] for a in cert["active_constraints"]), default=None),
            "derivative_check": cert["derivative_check"]["max_rel_difference"]}
