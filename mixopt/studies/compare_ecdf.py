"""The comparison's target ECDF (COCO style): the fraction of (run, target) pairs each method
has reached after a number of evaluations, with targets relative to the best-known optimum."""

from __future__ import annotations

import numpy as np

from ..harness import statistics as S
from ..harness.records import ok

__all__ = ["ecdf_section", "ecdf_sentence", "fitness_targets", "refresh_ecdf"]


def ecdf_section(curves: dict[str, np.ndarray], grid: np.ndarray, finals: dict[str, np.ndarray],
          f_ref: float | None) -> dict:
    """The ``ecdf`` section: the fraction of (run, target) pairs reached on ``grid``."""
    targets = fitness_targets(finals, f_ref)
    out = {"nfev": grid.tolist(), "targets": targets.tolist(),
           "fraction": {m: S.ecdf_of_targets(c, targets).tolist() if len(c) else [] for m, c in curves.items()},
           "target_kind": "reference" if f_ref is not None else "pooled"}
    if f_ref is not None:
        out["target_gaps_pct"] = [100 * float(g) for g in S.gap_targets(f_ref)[0]]
    return out


def refresh_ecdf(doc: dict) -> dict:
    """``doc`` with its ECDF recomputed from its own runs under the current targets: a
    comparison analysed before the targets changed redraws from its JSON without a rerun."""
    f_ref = (doc.get("reference") or {}).get("fitness")
    grid = np.asarray(doc["ecdf"]["nfev"], float)
    recs = {m: [r for r in doc["runs"] if r["method"] == m and ok(r)] for m in doc["settings"]["methods"]}
    curves = {m: np.array([S.step_curve(r["history"]["nfev"], r["history"]["best"], grid) for r in rs])
              if rs else np.zeros((0, len(grid))) for m, rs in recs.items()}
    finals = {m: np.array([r["fitness"] for r in rs]) for m, rs in recs.items()}
    return {**doc, "ecdf": ecdf_section(curves, grid, finals, f_ref)}


def fitness_targets(finals: dict[str, np.ndarray], f_ref: float | None = None) -> np.ndarray:
    """Fitness targets for the ECDF: with a reference, ``F_ref - g |F_ref|`` (below ``F_ref``
    whatever its sign) for the 13 gaps ``g`` log-spaced from 30 % to 0.01 % of
    :func:`mixopt.harness.statistics.gap_targets` (COCO style: every run here ends 10-13 %
    short of F_ref, so targets of 5 % and tighter alone leave the ECDF empty); without one,
    10 levels from the worst to the best final fitness seen."""
    if f_ref is not None:
        return S.gap_targets(f_ref)[1]
    arrays = [v for v in finals.values() if len(v)]
    pooled = np.concatenate(arrays) if arrays else np.zeros(0)
    if len(pooled) == 0:
        return np.zeros(0)
    return np.linspace(np.percentile(pooled, 5), pooled.max(), 10)


def ecdf_sentence(e: dict) -> str:
    t, g = e["targets"], e.get("target_gaps_pct")
    if g:
        return (f"ECDF targets (`compare_ecdf.png`): F_ref - g |F_ref| for {len(g)} gaps g log-spaced from {g[0]:g} % "
                f"to {g[-1]:g} % (fitness {t[0]:.4f} to {t[-1]:.4f}).")
    return "ECDF targets (`compare_ecdf.png`): " + ", ".join(f"{v:.5f}" for v in t) + "."
