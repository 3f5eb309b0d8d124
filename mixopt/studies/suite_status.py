"""How far the suite is computed, and what the rest costs: ``python3 tasks.py run suite --status``.

The full suite is hours of compute on 2 cores, done across sessions (every finished run stays
on disk, :mod:`mixopt.harness.runner`). :func:`suite_status` reads each cell's study without
running anything: its finished and pending runs, and an **estimate** of the pending runs'
compute from the finished runs' own wall times. A pending run of method ``m`` at budget ``b``
on problem ``p`` is costed at ``b`` times the median wall time per budgeted evaluation of the
finished runs of ``m`` on ``p``, else on the problems of the same kind (with a CasADi model or
outside instances: their evaluations cost very differently), else it is counted as
unestimated and the method named. The estimate is what it says: the finished runs' cost on the
machine that ran them, extrapolated linearly in the budget.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable
from typing import Any

import numpy as np

from ..harness.records import ok
from ..harness.runner import Study
from .suite_problems import has_model

__all__ = ["suite_status", "status_lines"]


def _per_evaluation(rec: dict) -> float | None:
    budget, wall = rec.get("task", {}).get("budget"), rec.get("wall_time_s")
    if not budget or wall is None or not np.isfinite(wall):
        return None
    return float(wall) / float(budget)


def suite_status(studies: Iterable[tuple[dict, Study]]) -> dict[str, Any]:
    """Finished and pending runs per (problem, cell) and the estimated compute of the pending
    ones (the module docstring): ``{"cells": [...], "finished", "runs", "estimated_core_s",
    "estimated_core_s_per_problem", "unestimated": {method: pending runs}}``."""
    cells, pending_tasks = [], []
    own: dict[tuple[str, str], list[float]] = defaultdict(list)
    for cell, study in studies:
        finished = 0
        for t in study.tasks:  # each run file read once: a finished run is counted and costed, else pending
            rec = study.load(t)
            if rec is None or not ok(rec):
                pending_tasks.append((cell["problem"], t))
                continue
            finished += 1
            if (c := _per_evaluation(rec)) is not None:
                own[(cell["problem"], t.method)].append(c)
        cells.append({"problem": cell["problem"], "budget": cell["budget"], "variant": cell.get("variant"),
                      "runs": len(study.tasks), "finished": finished})
    by_kind: dict[tuple[bool, str], list[float]] = defaultdict(list)
    for (p, m), v in own.items():
        by_kind[(has_model(p), m)] += v
    estimated = 0.0
    unestimated: dict[str, int] = defaultdict(int)
    per_problem: dict[str, float] = defaultdict(float)
    for p, t in pending_tasks:
        costs = own.get((p, t.method)) or by_kind.get((has_model(p), t.method))
        if not costs:
            unestimated[t.method] += 1
            continue
        s = float(np.median(costs)) * t.budget
        estimated += s
        per_problem[p] += s
    return {"cells": cells, "finished": sum(c["finished"] for c in cells), "runs": sum(c["runs"] for c in cells),
            "estimated_core_s": estimated, "estimated_core_s_per_problem": dict(per_problem),
            "unestimated": dict(unestimated)}


def status_lines(status: dict[str, Any], jobs: int) -> list[str]:
    """The status in words: per problem, finished of all runs and the estimated rest; the total."""
    rows: dict[str, list[int]] = {}
    for c in status["cells"]:
        r = rows.setdefault(c["problem"], [0, 0])
        r[0] += c["finished"]
        r[1] += c["runs"]
    out = []
    for p, (done, total) in rows.items():
        rest = status["estimated_core_s_per_problem"].get(p, 0.0)
        out.append(f"  {p}: {done} of {total} runs finished" + (f"; about {rest / 3600:.2f} core-hours left"
                                                                 if done < total else ""))
    total_h = status["estimated_core_s"] / 3600
    out.append(f"suite: {status['finished']} of {status['runs']} runs finished; the pending ones need about "
               f"{total_h:.1f} core-hours (about {total_h / max(jobs, 1):.1f} h on {jobs} worker(s)), estimated from "
               "the finished runs' wall time per evaluation")
    if status["unestimated"]:
        out.append("  not estimated (no finished run of the method on a problem of the kind yet): "
                   + ", ".join(f"{m} ({n} runs)" for m, n in sorted(status["unestimated"].items())))
    return out
