"""What a run file must hold: the checks the runner applies to a record before it is kept or read.

A run's record comes from a method the harness does not control (a plug-in, a library
adapter), and its file from a disk that can be damaged. Both go through one check,
:func:`record_error`: a finished record (status other than ``STATUS_ERROR``) must have every
field the analyses read, of the right type, a finite fitness and a non-empty history. The
runner (:mod:`mixopt.harness.runner`) turns a method's record that fails the check into a
failed run (so it is retried, never analysed) and a run file that fails it into a damaged
file (set aside and recomputed).

A run's identity is its task's: :func:`with_task_identity` sets the record's ``method`` to the
task's method name (what the study lists and the analysis looks for) and keeps a different
label the method wrote under ``method_label``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ..optimisers.base import STATUS_ERROR

#: the history columns every finished record carries, one entry per generation
HISTORY_COLUMNS = ("gen", "nfev", "best", "mean")


def _number(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _count(v: object) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


#: field -> (what it must be, check) of a finished record
_FIELDS = {
    "method": ("a method name", lambda v: isinstance(v, str) and bool(v)),
    "fitness": ("a finite number", lambda v: _number(v) and math.isfinite(v)),
    "fitness_raw": ("a number", _number),
    "feasible": ("true or false", lambda v: isinstance(v, bool)),
    "success": ("true or false", lambda v: isinstance(v, bool)),
    "x": ("a list of numbers", lambda v: isinstance(v, list) and all(_number(e) for e in v)),
    "objectives": ("a table of numbers", lambda v: isinstance(v, dict) and all(_number(e) for e in v.values())),
    "nfev": ("a count (integer >= 0)", _count),
    "njev": ("a count (integer >= 0)", _count),
    "nit": ("a count (integer >= 0)", _count),
    "wall_time_s": ("a number of seconds", _number),
    "message": ("a string", lambda v: isinstance(v, str)),
}


def _history_error(h: object) -> str | None:
    if not isinstance(h, dict):
        return f"history must be a table of the columns {list(HISTORY_COLUMNS)}, got {_short(h)}"
    cols = {k: h.get(k) for k in HISTORY_COLUMNS}
    bad = [k for k, v in cols.items() if not isinstance(v, list) or not all(_number(e) for e in v)]
    if bad:
        return f"history.{bad[0]} must be a list of numbers, got {_short(cols[bad[0]])}"
    lengths = {k: len(v) for k, v in cols.items() if isinstance(v, list)}
    if len(set(lengths.values())) != 1:
        return f"history columns must have one entry per generation each, got lengths {lengths}"
    if lengths["best"] == 0:
        return "history is empty: a finished run records at least one generation (History.record)"
    return None


def _short(v: object, limit: int = 60) -> str:
    text = repr(v)
    return text if len(text) <= limit else text[: limit - 3] + "..."


def record_error(rec: object) -> str | None:
    """Why ``rec`` is not a usable run record (one line), or None.

    A failed run's record (``status`` ``STATUS_ERROR``) needs only its status; a finished one
    needs every field the analyses read, of its type (a finite ``fitness``, counts as integers) and a
    history with one entry per generation in each column and at least one generation."""
    if not isinstance(rec, dict):
        return f"a run record is a JSON object, got {type(rec).__name__}"
    status = rec.get("status")
    if not _count(status):
        return f"status must be an integer status code, got {_short(status)}"
    if status == STATUS_ERROR:
        return None
    missing = [k for k in (*_FIELDS, "history") if k not in rec]
    if missing:
        return f"a finished run record lacks {missing}"
    for k, (what, ok) in _FIELDS.items():
        if not ok(rec[k]):
            return f"{k} must be {what}, got {_short(rec[k])}"
    return _history_error(rec["history"])


def with_task_identity(rec: dict[str, Any], task: Mapping[str, Any]) -> dict[str, Any]:
    """``rec`` with ``method`` set to the task's method; a different label the method wrote is
    kept as ``method_label``. The study lists its runs by the task's name, and a method may
    label its record otherwise (a plug-in registered as ``pkg:name`` but run as
    ``pkg:function``)."""
    label = rec.get("method")
    if label != task["method"]:
        rec = {**rec, "method": task["method"]}
        if label is not None:
            rec["method_label"] = label
    return rec


__all__ = ["HISTORY_COLUMNS", "record_error", "with_task_identity"]
