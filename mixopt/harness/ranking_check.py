"""The CI check of the optimiser ranking against the committed full comparison.

For every pair of methods whose difference is significant in the committed study
(``p_holm < alpha``), a fresh smaller study must rank them the same way (by median final
fitness); for every pair that ties there, the fresh study must not find a significant
difference (``p_holm < alpha``) either way.
"""

from __future__ import annotations

import numpy as np


def _medians(analysis: dict) -> dict[str, float]:
    return {m: p["fitness"].get("median", float("nan")) for m, p in analysis["per_method"].items()}


def ranking_violations(committed: dict, fresh: dict, alpha: float = 0.01) -> list[str]:
    """Human-readable violations (empty when the fresh study agrees with the committed one)."""
    med = _medians(fresh)
    fresh_pairs = {frozenset((r["a"], r["b"])): r for r in fresh["pairwise"]}
    out = []
    for r in committed["pairwise"]:
        a, b = r["a"], r["b"]
        if a not in med or b not in med:
            continue
        f = fresh_pairs.get(frozenset((a, b)))
        if r["p_holm"] < alpha and r["better"]:
            win, lose = r["better"], b if r["better"] == a else a
            if not np.isfinite(med[win]) or not med[win] > med[lose]:
                out.append(f"{win} beat {lose} in the committed study (p_holm {r['p_holm']:.2g}) but the fresh "
                           f"study has median {med[win]:.4f} vs {med[lose]:.4f}")
        elif f is not None and f["p_holm"] < alpha:
            out.append(f"{a} and {b} tie in the committed study (p_holm {r['p_holm']:.2g}) but differ in the "
                       f"fresh study (p_holm {f['p_holm']:.2g}, better {f['better']})")
    return out
