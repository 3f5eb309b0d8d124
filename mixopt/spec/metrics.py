"""The metric table: name, unit, sense, envelope aggregation and labels of every metric, in one place.

The facts live in ``data/metrics.toml``, one ``[[metric]]`` per metric of the evaluation with
its reason beside it (see that file's header for the fields). Everything that needs one of
them asks here:

* the problem file (``mixopt.spec.problem``): an objective's sense, and its AHP criterion
  by default;
* the envelope (:mod:`mixopt.evaluation.envelope`) and the gradient model
  (:mod:`mixopt.problem.graph`): how a metric aggregates over the working conditions;
* the fitness (:mod:`mixopt.fitness.fitness`): the senses of the paper's objectives;
* the reports: :attr:`MetricFacts.axis_label` and the units.

>>> facts("mass_kg").sense, facts("f1_hz").aggregation(), facts("peak_torque_nm_2").axis_label
(-1, 'min', 'peak torque, joint 2 (N m)')
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .checks import SpecError
from .checks import check_keys as _check_keys

#: the words of a sense, as the metric table and the problem file write it: +1 larger is better
SENSE_WORDS = {"min": -1, "max": 1}
#: how a metric aggregates over the working envelope (see :meth:`MetricFacts.aggregation`)
ENVELOPE_RULES = ("mean", "worst")
#: the index placeholders of a family of metrics (one per joint, one per tube)
INDICES = ("{j}", "{t}")
METRICS_FILE = "metrics.toml"
_FIELDS = {"name", "unit", "sense", "envelope", "short", "label"}


@dataclass(frozen=True, slots=True)
class MetricFacts:
    """One metric's facts (a family's, ``peak_torque_nm_{j}``, until :func:`facts` names one).

    ``sense`` is +1 when larger is better, -1 when smaller is; ``envelope`` is ``"mean"`` or
    ``"worst"``; ``short`` is a word or two (an objective's AHP criterion) and ``label`` the
    words of an axis or a table row.
    """

    name: str
    unit: str
    sense: int
    envelope: str
    short: str
    label: str

    @property
    def sense_word(self) -> str:
        """``"min"`` or ``"max"``, as a problem file writes the sense."""
        return "max" if self.sense > 0 else "min"

    @property
    def worst(self) -> str:
        """``"min"`` or ``"max"``: the worse end of the sense, the metric's worst case."""
        return "min" if self.sense > 0 else "max"

    @property
    def axis_label(self) -> str:
        """``"mass (kg)"``: the label with its unit."""
        return f"{self.label} ({self.unit})"

    def aggregation(self, how: str = "mean") -> str:
        """``"mean"``, ``"min"`` or ``"max"``: how the metric aggregates over the envelope when
        the objectives aggregate by ``how`` (``"mean"`` or ``"worst"``, the model's ``[envelope]
        aggregate``). A ``"worst"`` metric takes its worst case always; a ``"mean"`` one its
        mean, or its worst case when the objectives take theirs."""
        if how not in ENVELOPE_RULES:
            raise ValueError(f"aggregate must be one of {ENVELOPE_RULES}, got {how!r}")
        return self.worst if "worst" in (how, self.envelope) else "mean"


def metrics_path() -> Path:
    """The shipped metric table."""
    return Path(str(resources.files("mixopt.spec.data").joinpath(METRICS_FILE)))


def _entry(i: int, row: object, source: str) -> MetricFacts:
    where = f"{source}: metric[{i}]"
    _check_keys(where, row, _FIELDS, _FIELDS)
    assert isinstance(row, dict)  # check_keys refuses anything else
    bad = sorted(k for k in _FIELDS if not isinstance(row[k], str) or not row[k].strip())
    if bad:
        raise SpecError(f"{where}: {bad} must be non-empty strings, got {[row[k] for k in bad]!r}")
    if row["sense"] not in SENSE_WORDS:
        raise SpecError(f"{where}.sense must be 'min' or 'max', got {row['sense']!r}")
    if row["envelope"] not in ENVELOPE_RULES:
        raise SpecError(f"{where}.envelope must be one of {list(ENVELOPE_RULES)}, got {row['envelope']!r}")
    name = row["name"]
    marks = [m for m in INDICES if m in name]
    if len(marks) > 1 or (marks and not name.endswith("_" + marks[0])):
        raise SpecError(f"{where}.name {name!r}: a family of metrics ends with one index, '_{{j}}' (joints) or "
                        "'_{t}' (tubes)")
    return MetricFacts(name, row["unit"], SENSE_WORDS[row["sense"]], row["envelope"], row["short"], row["label"])


def load_metric_table(path: str | Path | None = None) -> tuple[MetricFacts, ...]:
    """The entries of a metric table file (default: the shipped one), validated: every field
    given, a known sense and envelope rule, no name twice."""
    p = Path(path) if path is not None else metrics_path()
    try:
        data: dict[str, Any] = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{p}: not valid TOML: {e}") from None
    _check_keys(str(p), data, {"metric"}, {"metric"})
    rows = data["metric"]
    if not isinstance(rows, list) or not rows:
        raise SpecError(f"{p}: expected one or more [[metric]] tables, got {rows!r}")
    table = tuple(_entry(i, row, str(p)) for i, row in enumerate(rows))
    names = [m.name for m in table]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        raise SpecError(f"{p}: metrics {twice} have more than one entry")
    return table


@cache
def metric_table() -> tuple[MetricFacts, ...]:
    """The shipped metric table (read once per process)."""
    return load_metric_table()


def _pattern(name: str) -> re.Pattern[str]:
    for mark in INDICES:
        if name.endswith("_" + mark):
            return re.compile(re.escape(name[:-len(mark)]) + r"(\d+)")
    return re.compile(re.escape(name))


@cache
def _patterns() -> tuple[tuple[re.Pattern[str], MetricFacts], ...]:
    return tuple((_pattern(m.name), m) for m in metric_table())


@cache
def facts(name: str) -> MetricFacts:
    """The facts of metric ``name`` (a family's member by its index: ``peak_torque_nm_2``).

    Raises
    ------
    SpecError
        if the table has no entry for ``name``, naming the table and the metrics it knows.
    """
    for pattern, entry in _patterns():
        match = pattern.fullmatch(name) if isinstance(name, str) else None
        if match is None:
            continue
        if not match.groups():
            return entry
        index = match.group(1)
        mark = next(m for m in INDICES if entry.name.endswith(m))
        return replace(entry, name=name, short=entry.short.replace(mark, index),
                       label=entry.label.replace(mark, index))
    raise SpecError(f"metric {name!r} has no entry in the metric table ({metrics_path()}), whose metrics are "
                    f"{[m.name for m in metric_table()]}: a metric of the evaluation gets its unit, sense and "
                    "envelope rule there")


def is_metric(name: str) -> bool:
    """Whether the table has an entry for ``name``."""
    try:
        facts(name)
    except SpecError:
        return False
    return True


def senses(names: tuple[str, ...]) -> tuple[int, ...]:
    """The senses of metrics ``names`` (+1 larger is better, -1 smaller)."""
    return tuple(facts(k).sense for k in names)


__all__ = ["ENVELOPE_RULES", "INDICES", "METRICS_FILE", "MetricFacts", "SENSE_WORDS", "facts", "is_metric",
           "load_metric_table", "metric_table", "metrics_path", "senses"]
