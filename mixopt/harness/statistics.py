"""Statistics for optimiser comparisons (as COCO, IOHprofiler and Nevergrad report them).

* Mann-Whitney U, two-sided (scipy), between every pair of methods, with Holm's step-down
  correction for the family of pairs (Holm 1979);
* Vargha-Delaney A12 effect size: P(X > Y) + 0.5 P(X = Y) (Vargha & Delaney 2000), with
  their thresholds 0.56 / 0.64 / 0.71 for small / medium / large;
* anytime curves on a common evaluation grid and the COCO-style ECDF of (run, target) pairs
  reached within a number of evaluations (Hansen et al., COCO, 2021).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from scipy.stats import mannwhitneyu


def a12(x, y) -> float:
    """Vargha-Delaney A12: probability that a draw from x beats one from y (ties count half)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    gt = (x[:, None] > y[None, :]).sum()
    eq = (x[:, None] == y[None, :]).sum()
    return float((gt + 0.5 * eq) / (len(x) * len(y)))


def a12_magnitude(a: float) -> str:
    d = abs(a - 0.5) + 0.5
    return "negligible" if d < 0.56 else "small" if d < 0.64 else "medium" if d < 0.71 else "large"


def holm(pvalues: list[float]) -> list[float]:
    """Holm-adjusted p-values (monotone, capped at 1)."""
    p = np.asarray(pvalues, float)
    order = np.argsort(p)
    m = len(p)
    adj = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, (m - rank) * p[i])
        adj[i] = min(1.0, running)
    return adj.tolist()


def pairwise(samples: dict[str, np.ndarray]) -> list[dict]:
    """Two-sided Mann-Whitney U and A12 for every pair, Holm-corrected."""
    pairs = list(itertools.combinations(sorted(samples), 2))
    rows: list[dict[str, Any]] = []
    raw: list[float] = []
    for a, b in pairs:
        x, y = np.asarray(samples[a], float), np.asarray(samples[b], float)
        if len(x) == 0 or len(y) == 0:
            p, u = 1.0, float("nan")
        elif np.all(x == x[0]) and np.all(y == y[0]) and x[0] == y[0]:
            p, u = 1.0, len(x) * len(y) / 2
        else:
            res = mannwhitneyu(x, y, alternative="two-sided")
            p, u = float(res.pvalue), float(res.statistic)
        raw.append(p)
        rows.append({"a": a, "b": b, "U": u, "p": p, "A12": a12(x, y) if len(x) and len(y) else float("nan")})
    for r, p_adj in zip(rows, holm(raw) if raw else []):
        r["p_holm"] = p_adj
        r["magnitude"] = a12_magnitude(r["A12"])
        r["better"] = (r["a"] if r["A12"] > 0.5 else r["b"]) if r["A12"] != 0.5 else None
    return rows


def ranking(samples: dict[str, np.ndarray], rows: list[dict], alpha: float) -> list[dict]:
    """Methods ordered by median; each with the methods it beats significantly (``p_holm < alpha``)."""
    order = sorted(samples, key=lambda m: -np.median(samples[m]) if len(samples[m]) else np.inf)
    out = []
    for m in order:
        beats = [r["b"] if r["a"] == m else r["a"] for r in rows
                 if r["better"] == m and r["p_holm"] < alpha]
        out.append({"method": m, "median": float(np.median(samples[m])) if len(samples[m]) else float("nan"),
                    "beats": sorted(beats)})
    return out


def step_curve(nfev: list[int], best: list[float], grid: np.ndarray) -> np.ndarray:
    """Best-so-far fitness as a step function of evaluations, on ``grid`` (NaN before the first)."""
    n, b = np.asarray(nfev, float), np.maximum.accumulate(np.asarray(best, float))
    idx = np.searchsorted(n, grid, side="right") - 1
    return np.where(idx >= 0, b[np.clip(idx, 0, None)], np.nan)


def ecdf_of_targets(curves: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """Fraction of (run, target) pairs reached at each grid point; ``curves`` is (runs, grid)."""
    reached = curves[:, None, :] >= targets[None, :, None]
    return np.nan_to_num(reached, nan=0).mean(axis=(0, 1))


def convergence_generation(best: list[float], final: float, tol: float = 0.01) -> int | None:
    """First generation whose best-so-far fitness is within ``tol`` (relative) of the final one."""
    b = np.maximum.accumulate(np.asarray(best, float))
    ok = np.nonzero(b >= final - tol * abs(final))[0]
    return int(ok[0]) if len(ok) else None


def fluctuation_pct(best: list[float], mean: list[float]) -> float:
    """Median over generations of the gap between the best and the mean fitness, % of the best.

    The paper's Table 5 "fitness fluctuation amplitude" is not defined there; this measures
    the same thing it is said to indicate (population diversity in fitness).
    """
    b, m = np.asarray(best, float), np.asarray(mean, float)
    ok = np.isfinite(b) & np.isfinite(m) & (np.abs(b) > 1e-12)
    if not ok.any():
        return float("nan")
    return float(np.median(100 * (b[ok] - m[ok]) / np.abs(b[ok])))


# -- COCO / IOHprofiler-style targets relative to a reference optimum -----------------------------------
def gap_targets(f_ref: float, n: int = 13, largest: float = 0.30,
                smallest: float = 1e-4) -> tuple[np.ndarray, np.ndarray]:
    """``(gaps, targets)``: ``n`` relative gaps log-spaced from ``largest`` (30 %) down to
    ``smallest`` (0.01 %) and the fitness targets ``f_ref - gap * |f_ref|`` (maximised fitness).

    Log spacing (as COCO's targets) separates methods that all come within a few per cent.
    """
    if not np.isfinite(f_ref):
        raise ValueError(f"gap_targets: f_ref must be finite, got {f_ref!r}")
    if not 0 < smallest < largest or n < 2:
        raise ValueError(f"gap_targets: need 0 < smallest < largest and n >= 2, got smallest={smallest!r}, "
                         f"largest={largest!r}, n={n!r}")
    gaps = np.geomspace(largest, smallest, int(n))
    return gaps, f_ref - gaps * abs(f_ref)


def evaluation_equivalents(nfev, njev, cost_ratio: float) -> np.ndarray:
    """``nfev + cost_ratio * njev``: function and gradient evaluations on one cost axis."""
    if not (np.isfinite(cost_ratio) and cost_ratio >= 0):
        raise ValueError(f"evaluation_equivalents: cost_ratio must be a finite number >= 0, got {cost_ratio!r}")
    return np.asarray(nfev, float) + float(cost_ratio) * np.asarray(njev, float)


def runtime_to_target(cost, best, target: float) -> float:
    """The cost (evaluation-equivalents, wall seconds...) at which the best-so-far fitness first
    reaches ``target``; ``inf`` if it never does. ``cost`` must be non-decreasing."""
    cost, b = np.asarray(cost, float), np.maximum.accumulate(np.asarray(best, float))
    if cost.shape != b.shape or np.any(np.diff(cost) < 0):
        raise ValueError(f"runtime_to_target: cost and best must have one shape and cost must not decrease, got "
                         f"shapes {cost.shape} and {b.shape}")
    hit = np.nonzero(b >= target)[0]
    return float(cost[hit[0]]) if len(hit) else float("inf")


def ecdf_runtimes(runs: list[tuple], targets, grid) -> np.ndarray:
    """The fraction of (run, target) pairs reached within each cost of ``grid``.

    ``runs``: ``(cost, best)`` pairs, one per run (best-so-far fitness against a cost axis:
    evaluation-equivalents or wall time). COCO's runtime ECDF aggregated over targets.
    """
    targets, grid = np.asarray(targets, float), np.asarray(grid, float)
    if not runs or not len(targets):
        return np.zeros(len(grid))
    rt = np.array([[runtime_to_target(c, b, t) for t in targets] for c, b in runs])
    return (rt[:, :, None] <= grid[None, None, :]).mean(axis=(0, 1))


def ert(runtimes, totals) -> float:
    """Expected running time to a target (Price 1997; Hansen et al., COCO 2021).

    ``runtimes``: per run, the cost at which it reached the target (``inf`` if it did not);
    ``totals``: per run, the cost it spent in all. ERT = (costs of all runs, a successful run
    counted up to its hit) / (number of successful runs); ``inf`` if none succeeds.
    """
    rt, tot = np.asarray(runtimes, float), np.asarray(totals, float)
    if rt.shape != tot.shape:
        raise ValueError(f"ert: runtimes and totals must have one shape, got {rt.shape} and {tot.shape}")
    ok = np.isfinite(rt)
    if not ok.any():
        return float("inf")
    return float((rt[ok].sum() + tot[~ok].sum()) / ok.sum())
