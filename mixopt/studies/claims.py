"""The paper's numbers and our verdict rules, read from ``data/claims.toml`` (the one place
they are written; each number carries the paper's section or table)."""

from __future__ import annotations

import tomllib
from functools import cache
from importlib import resources


@cache
def claims() -> dict:
    """The whole file: ``claims()["C9"]["ga_over_pso_fitness_pct"]``, ``claims()["rules"]["compare"]``."""
    return tomllib.loads(resources.files("mixopt.studies").joinpath("data", "claims.toml").read_text())


def claim(cid: str) -> dict:
    """One claim's table (``"C1"`` ... ``"C20"``); a clear error for an unknown id."""
    c = claims()
    if cid not in c or cid == "rules":
        raise KeyError(f"claim {cid!r} is not in mixopt/studies/data/claims.toml (it has "
                       f"{sorted(k for k in c if k != 'rules')})")
    return c[cid]


def rules(study: str) -> dict:
    """Our reading of a study's claims (thresholds fixed before the runs)."""
    r = claims()["rules"]
    if study not in r:
        raise KeyError(f"no [rules.{study}] in mixopt/studies/data/claims.toml (it has {sorted(r)})")
    return r[study]


__all__ = ["claim", "claims", "rules"]
