"""Analytic Hierarchy Process (Saaty 1977, 1980): weights from a pairwise comparison matrix.

The weights are the principal right eigenvector of the reciprocal matrix ``A`` (normalised
to sum 1); consistency index ``CI = (lambda_max - n) / (n - 1)`` and ratio ``CR = CI / RI(n)``
with Saaty's random indices. ``CR < 0.10`` is the usual acceptance threshold.

References: T. L. Saaty, "A scaling method for priorities in hierarchical structures",
J. Math. Psychology 15 (1977) 234-281; T. L. Saaty, *The Analytic Hierarchy Process*,
McGraw-Hill, 1980 (random index table).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..spec.checks import SpecError
from ..spec.constants import AHP_MAX_RATIO as MAX_RATIO

#: Saaty's random consistency index for n = 1..10 (1980).
RANDOM_INDEX = (0.0, 0.0, 0.58, 0.90, 1.12, 1.24, 1.32, 1.41, 1.45, 1.49)


@dataclass(frozen=True)
class AHPResult:
    weights: np.ndarray
    lambda_max: float
    consistency_index: float
    consistency_ratio: float


def from_upper_triangle(upper) -> np.ndarray:
    """Full reciprocal matrix from its strict upper triangle (row i: entries i+1..n-1)."""
    n = len(upper) + 1
    A = np.eye(n)
    for i, row in enumerate(upper):
        if len(row) != n - 1 - i:
            raise SpecError(f"upper_triangle row {i} must have {n - 1 - i} entries, got {row!r}")
        for k, v in enumerate(row):
            j = i + 1 + k
            v = float(v)
            if not np.isfinite(v) or v <= 0:
                raise SpecError(f"pairwise judgment [{i}][{j}] must be a positive number, got {v!r}")
            if not 1 / MAX_RATIO <= v <= MAX_RATIO:
                raise SpecError(f"pairwise judgment [{i}][{j}] must be an importance ratio within "
                                f"[{1 / MAX_RATIO:g}, {MAX_RATIO:g}] (Saaty's scale: 1/9 to 9), got {v!r}")
            A[i, j], A[j, i] = v, 1.0 / v
    return A


def ahp(A) -> AHPResult:
    """Weights, lambda_max, CI and CR of the reciprocal pairwise matrix ``A`` (n x n)."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if A.ndim != 2 or A.shape != (n, n) or n < 1:
        raise SpecError(f"pairwise matrix must be square, got shape {A.shape}")
    if not np.all(np.isfinite(A)) or np.any(A <= 0):
        raise SpecError(f"pairwise matrix entries must be positive and finite, got {A.tolist()!r}")
    if not np.allclose(A * A.T, 1.0, rtol=1e-9):
        raise SpecError(f"pairwise matrix must be reciprocal (a_ji = 1 / a_ij), got {A.tolist()!r}")
    vals, vecs = np.linalg.eig(A)
    i = int(np.argmax(vals.real))
    w = np.abs(vecs[:, i].real)
    w = w / w.sum()
    lam = float(vals[i].real)
    ci = (lam - n) / (n - 1) if n > 1 else 0.0
    ri = RANDOM_INDEX[n - 1] if n <= len(RANDOM_INDEX) else RANDOM_INDEX[-1]
    cr = ci / ri if ri > 0 else 0.0
    # a positive reciprocal matrix has lambda_max >= n (Perron-Frobenius) and positive weights:
    # anything else is a computation that lost its precision, never a result to use
    if not (np.isfinite(lam) and lam >= n * (1 - 1e-9) and np.all(np.isfinite(w)) and np.all(w > 0)):
        raise SpecError(f"pairwise matrix gives no usable weights (lambda_max = {lam!r} for n = {n}, weights "
                        f"{w.tolist()!r}): are its entries within [{1 / MAX_RATIO:g}, {MAX_RATIO:g}]? got {A.tolist()!r}")
    return AHPResult(w, lam, ci, cr)
