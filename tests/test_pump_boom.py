"""The second shipped machine, a 4-section concrete pump boom, described by files only
(``mixopt/spec/data/pump_boom_{arm,problem}.toml``): it loads, evaluates and optimises.

The evaluation runs interpreted (``compiled=False``): the 4-section graph would otherwise be
compiled once per machine (minutes), which a unit test should not pay.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from mixopt.optimisers import run
from mixopt.problem import MixingArmProblem, load_problem
from mixopt.spec.problem import load_problem_spec, shipped_problem_path


@pytest.fixture(scope="module")
def pump(tmp_path_factory):
    mp = pytest.MonkeyPatch()
    mp.setenv("MIXOPT_CACHE_DIR", str(tmp_path_factory.mktemp("cache")))
    problem = load_problem(shipped_problem_path("pump_boom"), compiled=False)
    problem.normalisation  # noqa: B018 - computed on demand here, inside the temporary cache
    yield problem
    mp.undo()


def test_pump_boom_is_described_by_its_files(pump):
    spec = load_problem_spec(shipped_problem_path("pump_boom"))
    assert len(spec.arm.segments) == 4 and pump.n_var == 17
    assert all(t.line_mass_kg_per_m == 44.0 for t in pump.base.segments)  # the concrete-filled pipe
    assert pump.evaluator.config.tool_pitch_deg == -30.0 and pump.evaluator.config.samples == 24
    assert pump.choices[-1] == ("Q345", "40Cr")
    assert pump.fingerprint() != MixingArmProblem().fingerprint()
    assert pump.normalisation.provenance["problem"] == pump.fingerprint()
    # the rigid-body arm carries the pipe too
    arm = pump.base.to_arm()
    pipe = sum(t.line_mass_kg for t in pump.base.segments)
    steel = sum(t.mass_kg for t in pump.base.tubes)
    acts = sum(j.actuator_mass_kg for j in pump.base.joints[1:])
    assert arm.total_mass_kg == pytest.approx(steel + pipe + acts + pump.base.head_mass_kg, rel=1e-12)


def test_pump_boom_baseline_is_a_feasible_long_boom(pump):
    ev = pump.evaluate(pump.baseline_x[None])
    assert ev.feasible[0], dict(zip(ev.constraint_names, ev.constraints[0]))
    assert ev.metric("reach_m")[0] > 14.0  # a long boom, not a mixing arm
    assert 1e5 < ev.metric("rated_torque_nm_1")[0] < 8e5
    # the pipe's weight loads the sections: without it the boom needs smaller drives
    bare = replace(pump.base, segments=tuple(replace(t, line_mass_kg_per_m=0.0) for t in pump.base.segments))
    light = MixingArmProblem(base=bare, spec=pump.spec, compiled=False, normalisation=pump.normalisation)
    assert light.evaluate(light.baseline_x[None]).metric("rated_torque_nm_1")[0] < ev.metric("rated_torque_nm_1")[0]


def test_pump_boom_sample_has_no_nan(pump):
    ev = pump.evaluate(pump.space.latin_hypercube(24, 5))
    assert np.all(np.isfinite(ev.metrics)) and np.all(np.isfinite(ev.fitness))
    assert ev.feasible.any() and not ev.feasible.all()


@pytest.mark.parametrize("method, budget, options", [
    ("ga", 80, {"population": 16}),
    ("de", 80, {"population": 16}),
    ("ipopt-enum", 300, {"max_iter": 15, "continuation": (), "refine": 0}),
])
def test_optimisers_find_feasible_pump_booms(pump, method, budget, options):
    rec = run(pump, method, budget=budget, rng=7, **options)
    assert rec.nfev <= budget
    assert rec.feasible, rec.message
    assert np.isfinite(rec.fitness) and np.all(np.isfinite(rec.x))
    assert np.all(rec.x >= pump.xl) and np.all(rec.x <= pump.xu)
    ev = pump.evaluate(np.asarray(rec.x)[None])
    assert ev.feasible[0] and ev.fitness[0] == pytest.approx(rec.fitness, rel=1e-12)
    assert np.all(np.isfinite(ev.objectives))
