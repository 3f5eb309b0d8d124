"""The metric table (``mixopt/spec/data/metrics.toml``): one entry per metric of the evaluation,
read by the problem file, the envelope, the fitness and the reports; and a new mean-aggregated
and a new worst-case objective added by a temporary problem file alone."""

from __future__ import annotations

import re

import numpy as np
import pytest

from mixopt.evaluation.envelope import aggregation
from mixopt.evaluation.model import metric_names
from mixopt.fitness.fitness import CRITERIA, OBJECTIVES, SENSES
from mixopt.harness.plotting import LABELS
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.spec import SpecError
from mixopt.spec.metrics import facts, load_metric_table, metric_table, metrics_path
from mixopt.spec.problem import default_problem_path, load_problem_spec

DEFAULT_TEXT = default_problem_path().read_text()
ARM_PATH = default_problem_path().parent / "reference_arm.toml"


def _problem_file(tmp_path, text: str, name: str = "problem.toml"):
    path = tmp_path / name
    path.write_text(text.replace('arm = "reference_arm.toml"', f'arm = "{ARM_PATH.as_posix()}"'))
    return path


# -- the table -------------------------------------------------------------------------------
def _matches(entry_name: str, name: str) -> bool:
    pattern = re.escape(entry_name).replace(re.escape("{j}"), r"\d+").replace(re.escape("{t}"), r"\d+")
    return re.fullmatch(pattern, name) is not None


@pytest.mark.parametrize("n_seg", [1, 2, 3, 4, 6])
def test_every_metric_of_the_evaluation_has_one_entry_and_every_entry_a_metric(n_seg):
    names = metric_names(n_seg)
    for name in names:
        owners = [m.name for m in metric_table() if _matches(m.name, name)]
        assert len(owners) == 1, (name, owners)
        assert facts(name).name == name
    stale = [m.name for m in metric_table() if not any(_matches(m.name, k) for k in names)]
    assert stale == []  # no entry for a metric the evaluation does not have


def test_the_shipped_file_gives_the_reason_above_each_entry():
    text = metrics_path().read_text()
    heads = [m.start() for m in re.finditer(r"^\[\[metric\]\]", text, re.M)]
    assert len(heads) == len(metric_table())
    for h in heads:
        above = text[:h].rstrip("\n").splitlines()[-1]
        assert above.startswith("# ") and len(above) > 20, f"no reason above the entry at offset {h}: {above!r}"


def test_a_family_member_gets_its_index_in_its_labels():
    f = facts("peak_stress_mpa_3")
    assert (f.name, f.unit, f.sense, f.aggregation()) == ("peak_stress_mpa_3", "MPa", -1, "max")
    assert f.axis_label == "peak stress, tube 3 (MPa)"
    with pytest.raises(SpecError, match=r"metric 'peak_stress_mpa_' has no entry in the metric table"):
        facts("peak_stress_mpa_")
    with pytest.raises(SpecError, match=r"metric 'stress' has no entry .*mass_kg"):
        facts("stress")


def test_aggregation_follows_the_table_in_both_envelope_modes():
    for name in metric_names(3):
        f = facts(name)
        assert aggregation(name, "mean") == ("mean" if f.envelope == "mean" else f.worst)
        assert aggregation(name, "worst") == f.worst == ("max" if f.sense < 0 else "min")
    assert aggregation("f1_hz") == "min" and aggregation("deflection_mm") == "max"
    assert aggregation("energy_j") == "mean" and aggregation("energy_j", "worst") == "max"


def test_the_paper_objectives_take_their_senses_and_criteria_from_the_table():
    assert SENSES == (-1, 1, 1, 1) and CRITERIA == ("mass", "stiffness", "strength", "efficiency")
    spec = load_problem_spec(default_problem_path())
    assert spec.objective_names == OBJECTIVES and spec.senses == SENSES and spec.criteria == CRITERIA


def test_the_figure_labels_are_the_tables():
    # the reports' axis labels: switching them to the table changes no committed figure
    assert {k: facts(k).axis_label for k in LABELS} == LABELS


@pytest.mark.parametrize("old, new, match", [
    ('sense = "min"', 'sense = "least"', r"metric\[0\]\.sense must be 'min' or 'max', got 'least'"),
    ('envelope = "mean"', 'envelope = "median"', r"metric\[0\]\.envelope must be one of \['mean', 'worst'\]"),
    ('unit = "kg"\n', '', r"metric\[0\] lacks required fields \['unit'\]"),
    ('name = "tube_mass_kg"', 'name = "mass_kg"', r"metrics \['mass_kg'\] have more than one entry"),
    ('name = "peak_torque_nm_{j}"', 'name = "peak_{j}_torque_nm"', r"a family of metrics ends with one index"),
    ('label = "mass"', 'label = ""', r"metric\[0\]: \['label'\] must be non-empty strings"),
])
def test_a_bad_table_is_refused_naming_the_entry_and_field(tmp_path, old, new, match):
    text = metrics_path().read_text()
    assert old in text
    path = tmp_path / "metrics.toml"
    path.write_text(text.replace(old, new, 1))
    with pytest.raises(SpecError, match=match):
        load_metric_table(path)


# -- the problem file reads it ---------------------------------------------------------------------
def test_a_problem_file_may_leave_the_sense_out_and_may_not_contradict_it(tmp_path):
    spec = load_problem_spec(_problem_file(tmp_path, DEFAULT_TEXT.replace('sense = "min"\n', "", 1)))
    assert spec.senses == SENSES
    bad = _problem_file(tmp_path, DEFAULT_TEXT.replace('sense = "min"', 'sense = "max"', 1))
    with pytest.raises(SpecError, match=r"problem\.toml: objective\[0\]\.sense = 'max' contradicts the metric "
                                        r"table: mass_kg is minimised .*write sense = 'min' or leave it out"):
        load_problem_spec(bad)


def test_an_unknown_metric_is_refused_by_the_spec_naming_the_table(tmp_path):
    bad = _problem_file(tmp_path, DEFAULT_TEXT.replace('metric = "mass_kg"', 'metric = "mass"'))
    with pytest.raises(SpecError, match=r"objective metrics \['mass'\] are not metrics of the evaluation: the "
                                        r"metric table \(metrics\.toml\) has no entry"):
        load_problem_spec(bad)


#: a mean-aggregated objective (energy per cycle) and a worst-case one (first natural
#: frequency), by metric name alone: sense, aggregation and criterion come from the table
NEW_OBJECTIVES = """
[[objective]]
metric = "energy_j"

[[objective]]
metric = "f1_hz"
"""
SIX_AHP = "upper_triangle = [[1.5, 1.0, 1.5, 1.5, 1.5], [1.5, 1.0, 1.0, 1.0], [1.5, 1.0, 1.0], [1.0, 1.0], [1.0]]"


def six_objectives_text(aggregate: str = "mean") -> str:
    """The default problem with two more objectives and ``[envelope] aggregate``. The worst
    case starts the loads at 100 N: at 0 N no design does useful work, and the worst-case
    efficiency would be 0 for every design."""
    text = DEFAULT_TEXT.replace("\n[ahp]", NEW_OBJECTIVES + "\n[ahp]")
    text = re.sub(r"upper_triangle = \[\n.*?\n\]", SIX_AHP, text, flags=re.S)
    text = text.replace("samples = 2000", "samples = 48")
    loads = "mixing_resistance_n = [100.0, 500.0]\n" if aggregate == "worst" else ""
    return text.replace("\n[[objective]]", f'\n[envelope]\naggregate = "{aggregate}"\n{loads}\n[[objective]]', 1)


@pytest.mark.parametrize("aggregate", ["mean", "worst"])
def test_new_mean_and_worst_case_objectives_take_the_problem_file_alone(tmp_path, monkeypatch, aggregate):
    # the compiled graphs are loaded from the shared cache first; the sample of this problem
    # goes to a cache of the test's own (a library built there would take minutes)
    MixingArmProblem().evaluate(MixingArmProblem().baseline_x[None])
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(tmp_path / "cache"))
    p = load_problem(_problem_file(tmp_path, six_objectives_text(aggregate)))
    assert p.objective_names[4:] == ("energy_j", "f1_hz") and p.objective_senses[4:] == (-1, 1)
    assert p.settings.criteria[4:] == ("energy", "f1") and p.settings.ahp.consistency_ratio < 0.10
    X = np.vstack([p.baseline_x, p.space.latin_hypercube(3, 5)])
    ev = p.evaluate(X)
    assert ev.objectives.shape == (4, 6) and np.all(np.isfinite(ev.fitness))
    # each objective aggregates over the envelope grid as the table says: energy by the
    # quadrature mean (its worst case, the largest, when the file asks for the worst),
    # f1 by its lowest value in both modes
    env = p.envelope
    grid = p.evaluate_grid(X, env.loads_n, env.angles_rad).metrics  # (n_pop, n_angles, n_loads, n_metrics)
    energy, f1 = (grid[..., p.evaluator.metric_names.index(k)] for k in ("energy_j", "f1_hz"))
    want_energy = np.einsum("pal,al->p", energy, env.weights) if aggregate == "mean" else energy.max(axis=(1, 2))
    np.testing.assert_array_equal(ev.objectives[:, 4], want_energy)
    np.testing.assert_array_equal(ev.objectives[:, 5], f1.min(axis=(1, 2)))
    assert not np.array_equal(f1.min(axis=(1, 2)), np.einsum("pal,al->p", f1, env.weights))  # the rules differ
    # the normalisation sample was made for these six objectives, on demand, in the test's cache
    assert p.normalisation.objectives == p.objective_names and p.normalisation.senses == p.objective_senses
    assert np.all(p.normalisation.maximum > p.normalisation.minimum)
    assert list((tmp_path / "cache" / "normalisation").glob("*.json"))
