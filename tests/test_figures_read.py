"""The figures a reader looks at first say what they should, drawn from the committed JSON.

* ``compare_boxplots.png``: the boxes hold the feasible runs only (an infeasible run's
  penalised fitness, below -1, would squash the rest flat); the infeasible ones are counted
  under their method.
* ``compare_ecdf.png``: on the gap targets to F_ref, so it is not empty when every run ends
  a few per cent short of it.
* ``surfaces_fig4_map.png``: its colour bar spans the data's range, no more.

The drawing calls are spied on (``Axes.boxplot``, ``Figure.colorbar``) to read what was drawn.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from mixopt.harness import statistics as S
from mixopt.studies.compare_ecdf import refresh_ecdf
from mixopt.studies.compare_figures import compare_figures
from mixopt.studies.surfaces_figures import surface_figures

RESULTS = Path(__file__).resolve().parents[1] / "results"


@pytest.fixture(scope="module")
def compare_doc() -> dict:
    return json.loads((RESULTS / "compare.json").read_text())


def test_box_plots_hold_feasible_runs_and_count_the_others(compare_doc, tmp_path, monkeypatch):
    drawn = []
    real = Axes.boxplot

    def spy(self, x, *a, **kw):
        drawn.append(([list(map(float, d)) for d in x], list(kw.get("tick_labels", []))))
        return real(self, x, *a, **kw)

    monkeypatch.setattr(Axes, "boxplot", spy)
    compare_figures(compare_doc, tmp_path)
    assert len(drawn) == 5  # fitness, then the four objectives
    data, labels = drawn[0]
    methods = compare_doc["settings"]["methods"]
    for m, values, label in zip(methods, data, labels):
        runs = [r for r in compare_doc["runs"] if r["method"] == m and "fitness" in r]
        feasible = sorted(r["fitness"] for r in runs if r["feasible"])
        assert sorted(v for v in values if np.isfinite(v)) == feasible
        n_inf = len(runs) - len(feasible)
        assert (f"{n_inf} infeasible" in label) == (n_inf > 0), label
    assert min(v for d in data for v in d if np.isfinite(v)) > -1  # no penalised score in the boxes


def test_the_ecdf_is_on_gap_targets_and_not_empty(compare_doc):
    e = refresh_ecdf(compare_doc)["ecdf"]
    f_ref = compare_doc["reference"]["fitness"]
    gaps, targets = S.gap_targets(f_ref)
    np.testing.assert_allclose(e["target_gaps_pct"], 100 * gaps)
    np.testing.assert_allclose(e["targets"], targets)
    assert max(max(f) for f in e["fraction"].values() if f) > 0


def test_the_ecdf_check_sees_an_empty_one(compare_doc):
    doc = {**compare_doc, "reference": {**compare_doc["reference"], "fitness": 10.0}}  # unreachable targets
    e = refresh_ecdf(doc)["ecdf"]
    assert max(max(f) for f in e["fraction"].values() if f) == 0


def test_the_surface_map_colour_bar_spans_the_data(tmp_path, monkeypatch):
    doc = json.loads((RESULTS / "surfaces.json").read_text())
    bars = []
    real = Figure.colorbar

    def spy(self, *a, **kw):
        cb = real(self, *a, **kw)
        bars.append(cb)
        return cb

    monkeypatch.setattr(Figure, "colorbar", spy)
    surface_figures(doc, tmp_path)
    F = np.concatenate([np.ravel(np.array(d["grid"]["fitness"], float)) for d in doc["designs"].values()])
    lo, hi = np.nanmin(F), np.nanmax(F)
    map_bar = bars[1]  # the 3-D figure's bar first, then the maps'
    np.testing.assert_allclose(map_bar.ax.get_ylim(), (lo, hi), rtol=1e-9)
    assert all(lo <= t <= hi for t in map_bar.get_ticks())
