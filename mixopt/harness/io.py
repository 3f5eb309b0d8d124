"""Atomic writes, the one JSON writer, the header of a study document, and small Markdown tables.

Every JSON file the package writes above this layer goes through :func:`write_json` (numpy
scalars and arrays through :func:`jsonable`), and every study document opens with
:func:`header`; ``tests/test_architecture.py`` checks that no other module writes JSON or a
header by hand.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .code_versions import study_code_version
from .machine import machine

#: the keys a study document opens with, in this order (:func:`header`)
HEADER = ("code_version", "machine", "settings", "quick")


def _file_mode() -> int:
    """The mode ``open`` would give a new file: 0o666 less the umask (read once per call)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write(path: str | Path, text: str) -> Path:
    """Write ``text`` to a temporary file beside ``path`` and rename it into place (an
    ``OSError`` of the write, e.g. a full disk, names ``path``; the temporary file is removed).

    The temporary file is ``.<name>.<pid>.<random>.tmp``: the writer's pid tells a clean-up
    (:func:`mixopt.harness.study_lock.remove_stale_temporaries`) whether its writer is alive."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
        os.chmod(tmp, _file_mode())  # mkstemp makes it 0600; an output is as readable as any new file
        os.replace(tmp, path)
    except OSError as e:
        Path(tmp).unlink(missing_ok=True)
        if e.filename is None:  # a failed write (a full disk) names no file: name the one being written
            raise OSError(e.errno, e.strerror, str(path)) from None
        raise
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def jsonable(v: object) -> object:
    """The JSON value of a numpy scalar or array (``json``'s ``default`` hook): ``np.bool_`` as a
    truth value, numpy integers and floats as Python numbers, arrays as nested lists. Anything
    else raises ``TypeError`` naming its type, as ``json`` does."""
    if isinstance(v, np.bool_):
        return bool(v)
    if isinstance(v, (np.integer, np.floating)):
        return v.item()
    if isinstance(v, np.ndarray):
        return v.tolist()
    raise TypeError(f"Object of type {type(v).__name__} is not JSON serializable")


def write_json(path: str | Path, data, *, indent: int | None = 2, allow_nan: bool = True) -> Path:
    """Write ``data`` as JSON to ``path`` (atomically, :func:`atomic_write`), numpy values through
    :func:`jsonable`, with a final newline. ``allow_nan=False`` refuses NaN and infinities
    (``ValueError``) instead of writing JavaScript's ``NaN`` / ``Infinity``."""
    return atomic_write(path, json.dumps(data, indent=indent, allow_nan=allow_nan, default=jsonable) + "\n")


def header(settings: Mapping[str, Any], *, quick: bool) -> dict[str, Any]:
    """The opening of every study document (:data:`HEADER`): the code version of the whole
    study (:func:`~mixopt.harness.code_versions.study_code_version`), the machine it ran on, its
    settings and whether it is a quick (smoke-test) study rather than the full one.

    Put it first: ``{**header(settings, quick=q), **analysis}`` (a ``settings`` key of the
    analysis then keeps the header's place)."""
    return {"code_version": study_code_version(), "machine": machine(), "settings": settings, "quick": bool(quick)}


def fmt(v, nd: int = 4, *, truth: tuple[str, str] = ("yes", "no")) -> str:
    """A report cell: ``-`` for None, ``truth`` for a truth value, floats to ``nd``
    significant digits, integers exactly (counts are never rounded), anything else as is."""
    if v is None:
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return truth[0] if v else truth[1]
    if isinstance(v, (float, np.floating)):
        return f"{v:.{nd}g}"
    return str(v)


def with_marked_block(text: str, begin: str, end: str, block: str) -> str:
    """``text`` with ``block`` between the marker lines ``begin`` and ``end``: replacing what is
    between them if both are there, else inserted after the first Markdown heading (at the top
    if there is none). The generated parts of ``results/README.md`` are written so."""
    block = f"{begin}\n{block.rstrip()}\n{end}\n"
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        return head + block + "\n" + rest.split(end, 1)[1].lstrip("\n")
    lines = text.splitlines(keepends=True)
    at = next((i + 1 for i, line in enumerate(lines) if line.startswith("# ")), 0)
    return "".join(lines[:at]) + ("\n" if at else "") + block + "\n" + "".join(lines[at:]).lstrip("\n")


def markdown_table(header: list[str], rows: list[list]) -> str:
    """A Markdown table; each cell through :func:`fmt` (truth values as ``True``/``False``)."""
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(fmt(v, truth=("True", "False")) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def timing_sentence(doc: dict, cpus: int | None = None) -> str:
    """How long a study took, from its document: the summed compute time of its runs, the wall
    time of the invocations that computed them, and this invocation's own wall time (which only
    reused runs found on disk when it computed none). A document written before these fields
    existed gives its one wall time, as it was recorded."""
    on = f" on {cpus} CPUs" if cpus else ""
    if "compute_time_s" not in doc:
        return f"wall time of the study {fmt(doc.get('study_wall_time_s'))} s{on}"
    n = doc.get("runs_on_disk")
    made = doc.get("computing_wall_time_s")
    parts = [f"compute time of the runs {doc['compute_time_s']:.0f} s (summed over {n or 'the'} runs)",
             (f"wall time of their computation {made:.0f} s{on}" if made is not None else
              f"wall time of their computation not recorded ({doc.get('computing_wall_time_source', '')})")]
    k = doc.get("runs_computed")
    this = f"this invocation {fmt(doc.get('study_wall_time_s'), 3)} s"
    parts.append(this + (f", computing {k} runs" if k else ", reusing every run from disk" if k == 0 else ""))
    return "; ".join(parts)
