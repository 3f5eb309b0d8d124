"""Layer 7: the study contract. What every study module declares, and how the package finds it.

A study module (under ``mixopt/studies/`` or ``mixopt/validation/``) that writes a study
document defines one module attribute, ``STUDY``, a :class:`StudyContract`:

* its **name**: the document is ``<name>.json``, its report ``<name>.md``, its figures
  ``<name>*.png`` in the results folder;
* its **runs**, when it has optimiser runs: the function that builds its
  :class:`~mixopt.harness.runner.Study` (resumable, parallel); an analysis reads the runs with
  :func:`~mixopt.harness.records.ok` and refuses missing ones with :func:`require_finished`;
* its **analysis**: the function that turns runs (or a simulation) into the document's body;
* its **report** and **outputs**: ``report(doc)``, the Markdown text of a document, and
  ``outputs(doc, out)``, its figures (and any other file). The contract writes them:
  :meth:`StudyContract.write_outputs` writes the document with the one JSON writer
  (:func:`~mixopt.harness.io.write_json`), after a check that it opens with the one header
  (:func:`~mixopt.harness.io.header`), then ``<name>.md`` and the outputs;
  :meth:`StudyContract.figures_from_results` redraws the report and outputs from the committed
  document. A module binds them as its own (``write_outputs = STUDY.write_outputs``);
* its **claims**: ``doc["claims"][id]`` with a ``verdict`` of the one vocabulary
  (:class:`Verdict`), and for each claim a one-line reading of our figure for the verdict table.

:func:`discover` finds every ``STUDY`` of the packages it is given; ``mixopt figures``,
``mixopt report`` and the verdict table use it (``mixopt.studies.catalogue``), so a new
study appears in all three by defining ``STUDY``.
"""

from __future__ import annotations

import importlib
import json
import pkgutil
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from types import ModuleType
from typing import Any

from .io import HEADER, atomic_write, header, write_json
from .records import missing


class Verdict(StrEnum):
    """The one verdict vocabulary. A claim's ``verdict`` is one of the first four; the verdict
    table adds ``not run`` (the study's document is absent) and ``unknown`` (it lacks what the
    claim's row reads). A member is its text (``str(Verdict.PARTLY) == "partly reproduced"``)
    and is written to JSON as such."""

    REPRODUCED = "reproduced"
    PARTLY = "partly reproduced"
    NOT_REPRODUCED = "not reproduced"
    NOT_MEASURED = "not measured"
    NOT_RUN = "not run"
    UNKNOWN = "unknown"

    @classmethod
    def read(cls, value: object) -> Verdict:
        """The verdict of a document's text, older spellings included (:data:`LEGACY_VERDICTS`);
        ``ValueError`` naming the vocabulary for any other text."""
        text = str(value).strip()
        try:
            return cls(LEGACY_VERDICTS.get(text, text))
        except ValueError:
            raise ValueError(f"unknown verdict {value!r}; the vocabulary is {[v.value for v in cls]}") from None

    @classmethod
    def combine(cls, parts: Iterable[object]) -> Verdict:
        """The verdict of a claim from its parts: reproduced if every part is, not reproduced if
        every part is, partly reproduced otherwise (a part that was not measured makes it
        partly); no part at all is not measured."""
        vs = [None if p is None else cls.read(p) for p in parts]
        if not vs:
            return cls.NOT_MEASURED
        if all(v is cls.REPRODUCED for v in vs):
            return cls.REPRODUCED
        if all(v is cls.NOT_REPRODUCED for v in vs):
            return cls.NOT_REPRODUCED
        return cls.PARTLY


#: older spellings in committed documents -> the vocabulary (the comparison and the sensitivity
#: study wrote "partly" before the contract)
LEGACY_VERDICTS = {"partly": Verdict.PARTLY.value}


class MissingRuns(ValueError):
    """Some runs of a study have no finished result; ``missing`` maps run name -> why."""

    def __init__(self, missing: dict[str, str]):
        self.missing = missing
        names = ", ".join(list(missing)[:10]) + (" ..." if len(missing) > 10 else "")
        super().__init__(f"{len(missing)} runs have no finished result ({names}): no statistic is computed "
                         "from missing data; rerun the study to retry them")


def require_finished(expected: Iterable[str], records: Iterable[Mapping[str, Any]], *,
                     allow_missing: bool = False) -> dict[str, str]:
    """The runs named in ``expected`` without a finished record (:func:`~mixopt.harness.records.missing`);
    :class:`MissingRuns` if there are any, unless ``allow_missing`` (for diagnosing failures:
    an analysis then covers the finished runs only and must not be reported as the study's)."""
    lacking = missing(expected, records)
    if lacking and not allow_missing:
        raise MissingRuns(lacking)
    return lacking


_NAME = re.compile(r"[a-z][a-z0-9_]*")
_CLAIM = re.compile(r"C[1-9][0-9]*")


@dataclass(frozen=True, eq=False)
class StudyContract:
    """What a study module declares (module docstring); made once, as the module's ``STUDY``.

    Parameters
    ----------
    name
        The study's name: its document is ``<name>.json``, its report ``<name>.md`` and its
        figures ``<name>*.png``.
    title
        Its heading in the report page (``index.html``).
    analysis
        The function that makes the document's body (from runs, or from a simulation).
    report
        ``report(doc) -> str``: the Markdown report of a document, written as ``<name>.md``.
    outputs
        ``outputs(doc, out) -> [paths]``: the figures (and any other file) of a document, written
        into the folder ``out`` after the report; None for a study with none.
    runs
        The function that builds the study's :class:`~mixopt.harness.runner.Study` (or its
        studies), or None for a study without optimiser runs.
    store
        ``store(doc) -> doc``: what of a document is written (default: all of it); the
        validation study keeps its time series out of its JSON, and adds its header here.
    view
        ``view(doc) -> doc``: the document as the report and outputs read it (default: as it
        is); the comparison redraws its ECDF under today's targets.
    claims
        The claims it judges for the verdict table: claim id -> our figure in one line, read
        from ``doc["claims"][id]``. Each claim is judged by one study.
    command
        The command that measures it (default ``python3 tasks.py run <name>``).
    legacy_claims
        Where documents written before the contract keep each claim: claim id -> keys from
        the document's top (read by :meth:`upgrade`).
    order
        Its place in the report page and in ``mixopt figures`` (smaller first).
    tables
        The heading under which the report page shows its report's tables (sortable), or ""
        for none.
    indent, allow_nan
        The JSON layout of its document (kept per study, so that the committed documents keep
        their bytes); ``allow_nan=False`` refuses NaN.
    """

    name: str
    title: str
    analysis: Callable[..., Any]
    report: Callable[[dict], str]
    outputs: Callable[[dict, Path], list] | None = None
    runs: Callable[..., Any] | None = None
    store: Callable[[dict], dict] | None = None
    view: Callable[[dict], dict] | None = None
    claims: Mapping[str, Callable[[Mapping[str, Any]], str]] = field(default_factory=dict)
    command: str = ""
    legacy_claims: Mapping[str, tuple[str, ...]] = field(default_factory=dict)
    order: int = 100
    tables: str = ""
    indent: int = 1
    allow_nan: bool = True

    def __post_init__(self):
        if not isinstance(self.name, str) or not _NAME.fullmatch(self.name):
            raise ValueError(f"a study's name is a lower-case identifier (its file names), got {self.name!r}")
        if not self.title:
            raise ValueError(f"study {self.name!r}: give it a title (its heading in the report page)")
        for what in ("analysis", "report"):
            if not callable(getattr(self, what)):
                raise ValueError(f"study {self.name!r}: {what} must be a function, got {getattr(self, what)!r}")
        bad = [c for c in (*self.claims, *self.legacy_claims) if not _CLAIM.fullmatch(c)]
        if bad:
            raise ValueError(f"study {self.name!r}: claim ids are C<number> (data/claims.toml), got {bad}")
        if set(self.legacy_claims) - set(self.claims):
            raise ValueError(f"study {self.name!r}: legacy_claims names claims it does not judge: "
                             f"{sorted(set(self.legacy_claims) - set(self.claims))}")
        if not self.command:
            object.__setattr__(self, "command", f"python3 tasks.py run {self.name}")

    @property
    def document(self) -> str:
        """The document's file name, ``<name>.json``."""
        return f"{self.name}.json"

    @property
    def report_file(self) -> str:
        """The report's file name, ``<name>.md``."""
        return f"{self.name}.md"

    # -- documents ---------------------------------------------------------------------------
    def with_header(self, body: Mapping[str, Any], *, quick: bool, settings: Mapping[str, Any] | None = None,
                    **extra: Any) -> dict[str, Any]:
        """A study document: the header (:func:`~mixopt.harness.io.header`, of ``settings``,
        default the body's own), ``extra`` (timings, jobs, study keys), then the body."""
        return {**header(body["settings"] if settings is None else settings, quick=quick), **extra, **body}

    def write_outputs(self, doc: dict[str, Any], out: str | Path) -> list:
        """The study's one writer: ``<out>/<name>.json`` (:meth:`write_document`, of what
        :attr:`store` keeps), then its report and outputs (:meth:`draw`). Returns the paths."""
        stored = doc if self.store is None else self.store(doc)
        return [self.write_document(stored, out), *self.draw(doc, out)]

    def figures_from_results(self, results_dir: str | Path) -> list:
        """The report and outputs redrawn from the committed ``<results_dir>/<name>.json`` (no
        run; :meth:`read`), into ``results_dir``; ``[]`` when the study has not been run."""
        doc = self.read(results_dir)
        return [] if doc is None else self.draw(doc, results_dir)

    def draw(self, doc: dict[str, Any], out: str | Path) -> list:
        """``<out>/<name>.md`` (:attr:`report`) and the outputs of ``doc`` (through :attr:`view`)."""
        doc = doc if self.view is None else self.view(doc)
        md = atomic_write(Path(out) / self.report_file, self.report(doc))
        return [md, *(self.outputs(doc, Path(out)) if self.outputs is not None else ())]

    def problems(self, doc: Mapping[str, Any]) -> list[str]:
        """Why ``doc`` breaks the contract, one line each (none: it follows it): it must open
        with the header (:data:`~mixopt.harness.io.HEADER`), and, for a study that judges
        claims, hold them under ``claims`` with a verdict of the vocabulary each."""
        if not isinstance(doc, Mapping):
            return [f"a study document is a JSON object, got {type(doc).__name__}"]
        out = []
        if tuple(doc)[:len(HEADER)] != HEADER:
            out.append(f"a study document opens with the header {list(HEADER)} (harness.io.header), got "
                       f"{list(doc)[:len(HEADER)]}")
        elif not isinstance(doc["settings"], Mapping) or not isinstance(doc["quick"], bool):
            out.append("the header's settings must be a table and its quick a truth value")
        claims = doc.get("claims")
        if self.claims and not isinstance(claims, Mapping):
            out.append(f"study {self.name!r} judges {sorted(self.claims)}: its document holds them under 'claims'")
        for cid, c in (claims or {}).items() if isinstance(claims, Mapping) else ():
            v = c.get("verdict") if isinstance(c, Mapping) else None
            if v not in tuple(Verdict):
                out.append(f"claims.{cid}.verdict must be one of {[x.value for x in Verdict]}, got {v!r}")
        return out

    def write_document(self, doc: Mapping[str, Any], out: str | Path) -> Path:
        """Write ``doc`` as ``<out>/<name>.json`` with the one writer, after :meth:`problems`
        (``ValueError`` with the first one: nothing is written)."""
        errors = self.problems(doc)
        if errors:
            raise ValueError(f"{self.name}: {errors[0]}")
        return write_json(Path(out) / self.document, doc, indent=self.indent, allow_nan=self.allow_nan)

    def upgrade(self, doc: dict[str, Any]) -> dict[str, Any]:
        """``doc`` as the readers expect it: its claims under ``claims`` (taken from
        :attr:`legacy_claims` in a document written before the contract), every verdict under
        them in today's spelling (:data:`LEGACY_VERDICTS`). Other keys are kept as they are."""
        claims = doc.get("claims")
        if claims is None and self.legacy_claims:
            claims = {cid: got for cid, keys in self.legacy_claims.items() if (got := _at(doc, keys)) is not None}
            claims = claims or None  # none there either: the document stays as it is
        if not isinstance(claims, Mapping):
            return doc
        return {**doc, "claims": {cid: _respelt(c) for cid, c in claims.items()}}

    def read(self, results_dir: str | Path) -> dict[str, Any] | None:
        """The document in ``results_dir``, upgraded (:meth:`upgrade`); None if there is none."""
        p = Path(results_dir) / self.document
        if not p.exists():
            return None
        return self.upgrade(json.loads(p.read_text()))


def _at(doc: Mapping[str, Any], keys: tuple[str, ...]) -> Any:
    d: Any = doc
    for k in keys:
        if not isinstance(d, Mapping) or k not in d:
            return None
        d = d[k]
    return d


def _respelt(v: Any) -> Any:
    """``v`` with every verdict text under a ``verdict`` key, or in a ``verdicts`` table, in
    today's spelling."""
    if isinstance(v, Mapping):
        out = {}
        for k, x in v.items():
            if k == "verdict" and isinstance(x, str) and x in LEGACY_VERDICTS:
                x = LEGACY_VERDICTS[x]
            elif k == "verdicts" and isinstance(x, Mapping):
                x = {a: LEGACY_VERDICTS.get(b, b) if isinstance(b, str) else b for a, b in x.items()}
            out[k] = _respelt(x)
        return out
    if isinstance(v, list):
        return [_respelt(x) for x in v]
    return v


def discover(*packages: ModuleType) -> tuple[StudyContract, ...]:
    """Every ``STUDY`` of the modules of ``packages`` (each module imported; sub-packages are
    not studies), ordered by :attr:`StudyContract.order`, then name. ``ValueError`` if two
    studies share a name."""
    found: dict[str, tuple[StudyContract, str]] = {}
    for package in packages:
        for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda i: i.name):
            if info.ispkg:
                continue
            name = f"{package.__name__}.{info.name}"
            study = getattr(importlib.import_module(name), "STUDY", None)
            if not isinstance(study, StudyContract):
                continue
            if study.name in found:
                raise ValueError(f"two studies are named {study.name!r}: {found[study.name][1]} and {name}")
            found[study.name] = (study, name)
    return tuple(sorted((s for s, _ in found.values()), key=lambda s: (s.order, s.name)))


__all__ = ["LEGACY_VERDICTS", "MissingRuns", "StudyContract", "Verdict", "discover", "require_finished"]
