"""The polynomial response surface of the working-condition study (paper Figure 5): fit and error."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

#: basis of the response surface: powers (i, j) of the scaled load u and angle v, u^i v^j
BASES = {
    "linear": ((0, 0), (1, 0), (0, 1)),
    "quadratic": ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)),
    "cubic": ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3)),
}

@dataclass(frozen=True)
class ResponseSurface:
    """Least-squares polynomial ``F(L, beta) = sum_k c_k u^i_k v^j_k`` in the scaled variables
    ``u = 2 (L - L_lo) / (L_hi - L_lo) - 1`` and ``v`` likewise for the angle (both in [-1, 1]
    over the grid's domain, which keeps the normal equations well conditioned)."""

    basis: str
    powers: tuple
    coef: tuple
    load_range: tuple
    angle_range: tuple

    def matrix(self, load, angle) -> np.ndarray:
        return design_matrix(load, angle, self.powers, self.load_range, self.angle_range)

    def __call__(self, load, angle) -> np.ndarray:
        return self.matrix(load, angle) @ np.asarray(self.coef)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["terms"] = [f"u^{i} v^{j}" for i, j in self.powers]
        return d


def _scale(x, rng):
    lo, hi = rng
    return 2 * (np.asarray(x, float) - lo) / (hi - lo) - 1


def design_matrix(load, angle, powers, load_range, angle_range) -> np.ndarray:
    u = _scale(np.ravel(load), load_range)
    v = _scale(np.ravel(angle), angle_range)
    return np.column_stack([u**i * v**j for i, j in powers])


def fit_surface(load, angle, values, basis: str = "cubic", load_range=None, angle_range=None) -> ResponseSurface:
    """Ordinary least squares of ``values`` on the polynomial ``basis`` (see :data:`BASES`)."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {sorted(BASES)}, got {basis!r}")
    L, A, y = (np.ravel(np.asarray(a, float)) for a in (load, angle, values))
    ok = np.isfinite(y)
    lr = tuple(map(float, load_range or (L.min(), L.max())))
    ar = tuple(map(float, angle_range or (A.min(), A.max())))
    powers = BASES[basis]
    if ok.sum() < len(powers):
        raise ValueError(f"{ok.sum()} finite points cannot fit the {len(powers)} terms of a {basis} surface")
    X = design_matrix(L[ok], A[ok], powers, lr, ar)
    coef, *_ = np.linalg.lstsq(X, y[ok], rcond=None)
    return ResponseSurface(basis, powers, tuple(map(float, coef)), lr, ar)


def error_stats(observed, predicted) -> dict:
    """RMSE, mean and max absolute error, mean and max error relative to ``|predicted|`` (%), R^2."""
    y, p = np.ravel(np.asarray(observed, float)), np.ravel(np.asarray(predicted, float))
    ok = np.isfinite(y) & np.isfinite(p)
    y, p = y[ok], p[ok]
    if len(y) == 0:
        return {"n": 0}
    e = y - p
    rel = 100 * np.abs(e) / np.maximum(np.abs(p), 1e-12)
    ss = float(((y - y.mean()) ** 2).sum())
    return {"n": int(len(y)), "rmse": float(np.sqrt((e**2).mean())), "mean_abs": float(np.abs(e).mean()),
            "max_abs": float(np.abs(e).max()), "bias": float(e.mean()), "mean_rel_pct": float(rel.mean()),
            "max_rel_pct": float(rel.max()), "r2": float(1 - (e**2).sum() / ss) if ss > 0 else None}
