"""Optimality gaps of the comparison against a best-known optimum (reference.json)."""

import json

import numpy as np
import pytest

from mixopt.studies.compare import analyse, document, gap_pct, optimality_gaps, report, write_outputs

F_REF = 0.8


def _record(method, run, final, budget=1000):
    """A minimal run record with a rising best-so-far history ending at ``final``."""
    nfev = np.linspace(100, budget, 10).astype(int)
    best = final - np.geomspace(0.2, 1e-6, 10)
    best[-1] = final
    return {"method": method, "task": {"run": run, "seed": run}, "fitness": final, "fitness_raw": final,
            "feasible": final > -1, "success": True, "status": 0, "nfev": budget, "njev": 0, "nit": 10,
            "wall_time_s": 1.0, "message": "",
            "objectives": {"mass_kg": 600.0, "stiffness_n_per_mm": 900.0, "strength_margin_mpa": 300.0,
                           "efficiency_pct": 60.0},
            "history": {"gen": list(range(10)), "nfev": nfev.tolist(), "best": best.tolist(),
                        "mean": (best - 0.1).tolist(), "extra": {}}}


FINALS = {"ga": [0.8, 0.7996, 0.79, 0.765], "pso": [0.79, 0.78, 0.775, 0.70]}
SETTINGS = {"methods": ["ga", "pso"], "runs": 4, "budget": 1000, "seed": 1}
REF_DOC = {"reference": {"fitness": F_REF, "objectives": {}, "design": {}},
           "provenance": {"assignment_keys": ["CFRP", "CFRP", "CFRP"], "start": "baseline", "status": "Solve_Succeeded",
                          "total_starts": 1024, "n_starts_within": 500}}


def _records():
    return [_record(m, i, f) for m, fs in FINALS.items() for i, f in enumerate(fs)]


def test_gap_definition_and_summary():
    assert gap_pct([0.8, 0.76, 0.808], 0.8) == pytest.approx([0.0, 5.0, -1.0])
    assert gap_pct([-0.55], -0.5) == pytest.approx([10.0])  # relative to |F_ref|: worse is a positive gap
    g = optimality_gaps(FINALS["ga"], F_REF)
    assert g["n"] == 4
    assert g["best_pct"] == pytest.approx(0.0) and g["worst_pct"] == pytest.approx(4.375)
    assert g["median_pct"] == pytest.approx(np.median([0, 0.05, 1.25, 4.375]))
    assert g["within"] == {"0.1": 0.5, "1": 0.5, "5": 1.0}
    assert g["better_than_reference"] == 0
    assert optimality_gaps([0.81], F_REF)["better_than_reference"] == 1


def test_analyse_with_a_reference_reports_gaps_and_reference_targets(tmp_path):
    path = tmp_path / "reference.json"
    path.write_text(json.dumps(REF_DOC))
    out = analyse(_records(), SETTINGS, reference=path)
    assert out["reference"]["fitness"] == F_REF and out["reference"]["source"] == str(path)
    assert out["per_method"]["pso"]["gap"]["within"]["5"] == pytest.approx(0.75)
    e = out["ecdf"]
    assert e["target_kind"] == "reference"
    # COCO-style targets: 13 gaps log-spaced from 30 % to 0.01 % of F_ref (harness.statistics.gap_targets)
    gaps = np.geomspace(0.30, 1e-4, 13)
    assert e["targets"] == pytest.approx([F_REF * (1 - g) for g in gaps])
    assert e["target_gaps_pct"] == pytest.approx(100 * gaps)
    # at the end a GA run reaches every target whose gap is at least its own final gap
    final_gaps = np.array([0, 0.05, 1.25, 4.375])  # % (test_optimality_gaps above)
    reached = sum(int(np.sum(100 * gaps >= g - 1e-9)) for g in final_gaps)
    assert e["fraction"]["ga"][-1] == pytest.approx(reached / (4 * 13))
    # the same from the loaded document
    assert analyse(_records(), SETTINGS, reference=REF_DOC)["ecdf"] == e


def test_without_a_reference_nothing_changes(tmp_path):
    plain = analyse(_records(), SETTINGS)
    missing = analyse(_records(), SETTINGS, reference=tmp_path / "no-such-file.json")
    assert plain == missing
    assert "reference" not in plain and "gap" not in plain["per_method"]["ga"]
    assert len(plain["ecdf"]["targets"]) == 10 and plain["ecdf"]["target_kind"] == "pooled"


def test_report_has_the_gap_section(tmp_path):
    recs = _records()
    out = analyse(recs, SETTINGS, reference=REF_DOC)
    write_outputs(document(out, recs, quick=True, study_key="x"), tmp_path)
    md = (tmp_path / "compare.md").read_text()
    assert "## Optimality gap to the best-known optimum" in md
    assert "F_ref = 0.800000" in md
    section = md.split("## Optimality gap to the best-known optimum")[1].split("\n## ")[0]
    row = next(ln for ln in section.splitlines() if ln.startswith("| pso |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[1] == "4" and float(cells[7]) == pytest.approx(0.75)  # within 5 %
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert doc["per_method"]["ga"]["gap"]["n"] == 4
    assert "Optimality gap" not in report({**doc, "reference": None})
