"""Working-condition surfaces (mixopt.studies.surfaces): the as-built evaluation reproduces the
evaluation at the design condition, the response surface fits what it should, and the quick
command writes sane outputs that can be redrawn from their JSON."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from mixopt.problem import MixingArmProblem
from mixopt.studies import surfaces as S
from mixopt.studies import surfaces_report
from mixopt.validation.cases import nominal_pose, sized_design

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


@pytest.fixture(scope="module")
def baseline(problem):
    return sized_design(problem, problem.baseline_x, "baseline")


def test_as_built_reproduces_the_envelope_grid(problem, baseline):
    """At the envelope's own conditions the as-built reading is the envelope evaluation's, and
    each drive runs at exactly 1 / margin of its rating at the condition that sized it."""
    cfg, env = problem.evaluator.config, problem.envelope
    built = S.AsBuilt(problem, baseline)
    rows = built.points([L for _ in env.angles_rad for L in env.loads_n],
                        [math.degrees(a) for a in env.angles_rad for _ in env.loads_n])
    grid = problem.evaluate_grid(baseline.x[None], env.loads_n, env.angles_rad)
    for k, row in enumerate(rows):
        a, l = divmod(k, len(env.loads_n))
        for name in ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct", "energy_j", "f1_hz"):
            assert row[name] == pytest.approx(grid.metric(name)[0, a, l], rel=1e-12), name
    for j in range(4):
        worst = max(r["constraints"][f"overload_{j}"] for r in rows)
        assert worst == pytest.approx(1 / cfg.sizing_margin - 1, abs=1e-12)
    m = built.evaluate(cfg.mixing_resistance_mean_n, cfg.nominal_pose_deg[1])
    assert m["feasible"] and m["workspace_ok"]


def test_as_built_keeps_the_hardware(problem, baseline):
    b = S.AsBuilt(problem, baseline)
    lo, hi = b.evaluate(0.0, 30.0), b.evaluate(600.0, 30.0)
    assert lo["mass_kg"] == hi["mass_kg"] == pytest.approx(baseline.metrics["mass_kg"], rel=1e-13)  # same drives
    assert lo["stiffness_n_per_mm"] == pytest.approx(hi["stiffness_n_per_mm"], rel=1e-12)  # linear elastic, same poses
    assert lo["efficiency_pct"] == pytest.approx(0.0, abs=1e-9)  # no drag: no useful work
    assert hi["strength_margin_mpa"] < lo["strength_margin_mpa"]
    over = b.evaluate(1500.0, 30.0)  # three times the envelope's top load overloads a drive
    assert max(over["constraints"][f"overload_{j}"] for j in range(4)) > 0
    assert max(hi["constraints"][f"overload_{j}"] for j in range(4)) < max(
        over["constraints"][f"overload_{j}"] for j in range(4))


def test_workspace_band_edges(problem, baseline):
    band = S.workspace_band(problem, baseline)
    assert band["lo_deg"] < 30.0 < band["hi_deg"]
    cfg = problem.evaluator.config
    t_lo = baseline.dynamics.forward_kinematics(nominal_pose(problem, math.radians(band["lo_deg"])))[:3, 3]
    t_hi = baseline.dynamics.forward_kinematics(nominal_pose(problem, math.radians(band["hi_deg"])))[:3, 3]
    assert math.hypot(t_lo[0], t_lo[1]) == pytest.approx(cfg.required_reach_m, abs=1e-6)
    assert t_hi[2] == pytest.approx(cfg.max_tip_height_m, abs=1e-6)


@pytest.mark.parametrize("basis", ["quadratic", "cubic"])
def test_fit_reproduces_an_exactly_quadratic_field(basis):
    L, A = np.meshgrid(np.linspace(0, 600, 7), np.linspace(0, 180, 9), indexing="ij")
    F = 0.8 - 2e-4 * L + 3e-3 * A - 1e-7 * L**2 + 4e-7 * L * A - 2.5e-5 * A**2
    surf = S.fit_surface(L, A, F, basis)
    Lq, Aq = np.array([37.0, 512.0, 300.0]), np.array([13.0, 171.0, 95.0])
    exact = 0.8 - 2e-4 * Lq + 3e-3 * Aq - 1e-7 * Lq**2 + 4e-7 * Lq * Aq - 2.5e-5 * Aq**2
    np.testing.assert_allclose(surf(Lq, Aq), exact, rtol=0, atol=1e-12)
    st = S.error_stats(F, surf(L, A))
    assert st["max_abs"] < 1e-12 and st["r2"] == pytest.approx(1.0)
    if basis == "cubic":  # the cubic terms come out zero
        np.testing.assert_allclose(surf.coef[6:], 0.0, atol=1e-12)


def test_fit_rejects_too_few_points_and_bad_basis():
    with pytest.raises(ValueError):
        S.fit_surface([0, 1, 2], [0, 1, 2], [1, 2, 3], "cubic")
    with pytest.raises(ValueError):
        S.fit_surface([0, 1, 2], [0, 1, 2], [1, 2, 3], "quintic")


def test_error_stats_relative():
    st = S.error_stats([1.05, 0.95, 1.0], [1.0, 1.0, 1.0])
    assert st["max_rel_pct"] == pytest.approx(5.0) and st["mean_rel_pct"] == pytest.approx(10 / 3)


def test_quick_command(tmp_path):
    from mixopt.commands.surfaces import main

    assert main(["--quick", "--out", str(tmp_path), "--optimised", "lhs"]) == 0
    doc = json.loads((tmp_path / "surfaces.json").read_text())
    assert list(doc)[:4] == ["code_version", "machine", "settings", "quick"] and doc["quick"] is True  # the contract's header
    for name in ("surfaces.md", "surfaces_fig4.png", "surfaces_fig4_map.png", "surfaces_fig5.png"):
        assert (tmp_path / name).stat().st_size > 1000, name
    assert set(doc["designs"]) == {"baseline", "optimised"}
    base = doc["designs"]["baseline"]
    F = np.array(base["grid"]["fitness"])
    assert F.shape == (len(doc["loads_n"]), len(doc["angles_deg"])) and np.isfinite(F).all()
    assert np.all(np.abs(F) < 2)
    assert len(doc["designs"]["optimised"]["samples"]) == 4
    s = doc["designs"]["optimised"]["samples"][0]
    assert 0 < s["efficiency_sim_pct"] < s["efficiency_model_pct"] < 100  # friction and drive losses cost energy
    assert doc["claims"]["C14"]["verdict"] in ("reproduced", "partly reproduced", "not reproduced")
    assert doc["claims"]["C15"]["ours"]["n"] == 4
    (tmp_path / "surfaces_fig5.png").unlink()
    paths = surfaces_report.figures_from_results(tmp_path)
    assert (tmp_path / "surfaces_fig5.png").exists() and len(paths) == 4
