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

A run has one of two shapes. A finished run is a :class:`~mixopt.optimisers.base.RunRecord`
(as JSON); a failed one (the method raised, returned a record that fails the check, or its
worker died) is the record :func:`failed_record` builds: the task's method and seed,
``status`` ``STATUS_ERROR``, ``success`` false and the error in ``message``. Every study tells
them apart with :func:`ok` and lists the runs without a finished record with :func:`missing`.
Each stored run also carries the code version of its method (:data:`CODE_VERSION`, see
:mod:`mixopt.harness.code_versions`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

from ..optimisers.base import STATUS_ERROR

#: the history columns every finished record carries, one entry per generation
HISTORY_COLUMNS = ("gen", "nfev", "best", "mean")
#: the key of a stored run's code version (its method's: ``code_versions.method_version``)
CODE_VERSION = "code_version"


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


def failed_record(task: Mapping[str, Any], message: str, *, wall_time_s: float | None = None,
                  traceback: str | None = None, rejected: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The record of a failed run of ``task`` (a task as a dict: ``method``, ``seed``, ...):
    status ``STATUS_ERROR`` with the error in ``message``; the run's wall time until it failed,
    the traceback and a record the check refused (``rejected_record``) when there are some."""
    rec: dict[str, Any] = {"method": task["method"], "seed": task["seed"], "status": STATUS_ERROR, "success": False,
                           "message": message}
    if wall_time_s is not None:
        rec["wall_time_s"] = wall_time_s
    if traceback is not None:
        rec["traceback"] = traceback
    if rejected is not None:
        rec["rejected_record"] = dict(rejected)
    rec["task"] = dict(task)
    return rec


def ok(rec: Mapping[str, Any]) -> bool:
    """Whether ``rec`` is a finished run that an analysis may read: not a failed run, and with a
    fitness (a record read from a run file has passed :func:`record_error` as well)."""
    return rec.get("status") != STATUS_ERROR and "fitness" in rec


def run_name(method: str, run: int) -> str:
    """A run's name in its study: ``<method>-<run, three digits>`` (its run file's stem)."""
    return f"{method}-{int(run):03d}"


def run_names(methods: Iterable[str], runs: int | Mapping[str, int]) -> list[str]:
    """The names of ``runs`` runs of each method (a count for all, or one per method), method by method."""
    return [run_name(m, i) for m in methods for i in range(runs[m] if isinstance(runs, Mapping) else runs)]


def missing(expected: Iterable[str], records: Iterable[Mapping[str, Any]]) -> dict[str, str]:
    """The runs named in ``expected`` (:func:`run_name`) without a finished record among
    ``records``, name -> why: ``"not run"``, or ``"failed: <message>"``. A record is the run of
    its ``method`` and ``task["run"]``."""
    have = {run_name(r["method"], r["task"]["run"]): r for r in records}
    out = {}
    for name in expected:
        r = have.get(name)
        if r is None:
            out[name] = "not run"
        elif not ok(r):
            out[name] = f"failed: {r.get('message', '')}".strip()
    return out


__all__ = ["CODE_VERSION", "HISTORY_COLUMNS", "failed_record", "missing", "ok", "record_error", "run_name",
           "run_names", "with_task_identity"]
