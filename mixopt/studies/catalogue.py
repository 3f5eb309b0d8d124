"""Every study of the package, found through the study contract (no list kept by hand).

A module of ``mixopt/studies/`` or ``mixopt/validation/`` that defines ``STUDY`` (a
:class:`~mixopt.harness.contract.StudyContract`) is a study: ``mixopt figures`` redraws it,
``mixopt report`` shows its figures and tables, and the verdict table reads its claims.
"""

from __future__ import annotations

import functools

import mixopt.studies
import mixopt.validation

from ..harness.contract import StudyContract, discover

__all__ = ["claim_sources", "contracts", "study"]


@functools.cache
def contracts() -> tuple[StudyContract, ...]:
    """Every study, in report order (:func:`~mixopt.harness.contract.discover`)."""
    return discover(mixopt.validation, mixopt.studies)


def study(name: str) -> StudyContract:
    """The study named ``name``; ``KeyError`` naming the studies there are."""
    for c in contracts():
        if c.name == name:
            return c
    raise KeyError(f"no study named {name!r}; the studies: {[c.name for c in contracts()]}")


def claim_sources() -> dict[str, StudyContract]:
    """Claim id -> the study that judges it, in claim order. ``ValueError`` if two studies
    claim one (each claim has one row in the verdict table)."""
    out: dict[str, StudyContract] = {}
    for c in contracts():
        for cid in c.claims:
            if cid in out:
                raise ValueError(f"claim {cid} is judged by two studies: {out[cid].name} and {c.name}")
            out[cid] = c
    return dict(sorted(out.items(), key=lambda kv: int(kv[0][1:])))
