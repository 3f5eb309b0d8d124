"""Before / after (mixopt.studies.before_after): the cycle-time bisection, the verdict rule, and the
quick command's outputs (the baseline's Table-6 row holds its design-condition metrics)."""

from __future__ import annotations

import json

import pytest

from mixopt.problem import MixingArmProblem
from mixopt.studies import before_after as B
from mixopt.studies import before_after_report
from mixopt.validation.cases import sized_design

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def baseline(problem):
    return sized_design(problem, problem.baseline_x, "baseline")


def test_shortest_period_synthetic():
    speed = lambda T: 2.0 / T  # noqa: E731 - a joint whose peak speed scales as 1/T
    T = B.shortest_period(lambda T: speed(T) <= 1.5, 0.5, 6.0, tol=1e-6)
    assert T == pytest.approx(2.0 / 1.5, abs=2e-6)
    assert B.shortest_period(lambda T: True, 0.5, 6.0) == 0.5
    assert B.shortest_period(lambda T: False, 0.5, 6.0) is None
    # a gap below the answer does not fool the scan: infeasible in (2, 3), feasible elsewhere
    assert B.shortest_period(lambda T: not 2 < T < 3, 0.5, 6.0, tol=1e-6) == pytest.approx(3.0, abs=2e-6)


@pytest.mark.parametrize("mode", ["as_built", "resized"])
def test_cycle_time_where_the_speed_constraint_binds(problem, baseline, mode):
    """The slew sweeps (R/2) sin(w t): its peak speed is pi R / T, so the speed limit alone binds at
    T = T0 x v0 / v_max, whatever the reading."""
    cfg = problem.evaluator.config
    T_speed = cfg.period_s * baseline.metrics["max_joint_speed_rad_per_s"] / cfg.max_joint_speed_rad_per_s
    r = B.cycle_time(problem, baseline, mode=mode, constraints=("joint_speed",), tol=1e-5)
    assert r["period_s"] == pytest.approx(T_speed, abs=2e-5)
    assert r["binding"] == "joint_speed"
    assert r["at_period"]["joint_speed"] == pytest.approx(0.0, abs=1e-4)


def test_verdict_rule():
    assert B.verdict_direction(-20.0, -13.5) == "reproduced"
    assert B.verdict_direction(-40.0, -13.5) == "partly reproduced"
    assert B.verdict_direction(5.0, -13.5) == "not reproduced"
    assert B.verdict_direction(0.0, 12.0) == "not reproduced"


def test_quick_command(tmp_path, problem, baseline):
    from mixopt.commands.before_after import main

    assert main(["--quick", "--out", str(tmp_path), "--optimised", "lhs"]) == 0
    doc = json.loads((tmp_path / "before_after.json").read_text())
    assert list(doc)[:4] == ["code_version", "machine", "settings", "quick"] and doc["quick"] is True  # the contract's header
    for name in ("before_after.md", "before_after_fig1_radar.png", "before_after_fig2_waterfall.png",
                 "before_after_fig3_circular.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    rows = doc["table6"]["rows"]
    for k in ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct"):
        v = baseline.metrics[k]
        lo, hi = rows[k]["before"]
        assert lo - 1e-9 * abs(v) <= v <= hi + 1e-9 * abs(v), k
    lo, hi = rows["fitness"]["before"]
    assert lo - 1e-12 <= baseline.metrics["fitness_raw"] <= hi + 1e-12
    assert rows["mass_kg"]["before"] == [pytest.approx(726.0, abs=0.01)] * 2  # hardware as built: constant
    h = doc["headline"]
    assert h["mass_kg"]["baseline"] == pytest.approx(726.0, abs=0.01)
    assert h["fitness"]["change_pct"] == pytest.approx(
        100 * (h["fitness"]["optimised"] / h["fitness"]["baseline"] - 1))
    for cid in ("C1", "C2", "C3", "C4", "C5", "C6", "C7", "C8", "C13", "C19"):
        assert doc["claims"][cid]["verdict"] in ("reproduced", "partly reproduced", "not reproduced"), cid
    c7 = doc["claims"]["C7"]["ours"]["baseline"]
    assert 0 < c7["max_stress_to_yield"] < 1
    ct = doc["cycle_time"]["as_built/own"]["baseline"]
    assert 0.5 < ct["period_s"] <= 6.0
    (tmp_path / "before_after_fig2_waterfall.png").unlink()
    assert len(before_after_report.figures_from_results(tmp_path)) == 4
    assert (tmp_path / "before_after_fig2_waterfall.png").exists()
