"""Every optimiser through the one ``run`` interface: known optima, the mixing arm,
reproducibility, failures and the run record's contract."""

from __future__ import annotations

import json

import numpy as np
import pytest

from mixopt.optimisers import base, run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.base import STATUS_ERROR, STATUS_FAILED, STATUS_MAX_ITER, STATUS_STOPPED, STATUS_SUCCESS, RunRecord

STOCHASTIC = ("ga", "pso", "de", "nsga2")
METHODS = STOCHASTIC + ("sqp",)

# -- known optima -----------------------------------------------------------------------------------
# (method, problem) -> (budget, tolerance, options). The tolerance bounds |fitness - f*|, relative
# to |f*| for g04 (f* = -30665.54) and absolute elsewhere (f* = 0). A stochastic method passes
# if seed 0 or, failing that, seed 1 reaches it (PSO's seed 0 stalls on Rastrigin at the local
# optimum f = 1.99, a known trait of global-best PSO). SQP is local: it starts from the
# problem's documented baseline_x (for Rastrigin inside the global basin, with the exact
# Hessian, whose first quasi-Newton step would leave the basin) and enumerates the integer
# genes of the mixed-integer problem.
KNOWN = {
    ("ga", "sphere"): (15_000, 1e-3, {}),
    ("ga", "rastrigin"): (15_000, 1e-3, {}),
    ("ga", "g04"): (15_000, 2e-2, {}),
    ("ga", "mixed_integer"): (15_000, 1e-3, {}),
    ("pso", "sphere"): (15_000, 1e-6, {}),
    ("pso", "rastrigin"): (15_000, 1e-3, {}),
    ("pso", "g04"): (15_000, 1e-4, {}),
    ("pso", "mixed_integer"): (15_000, 1e-6, {}),
    ("de", "sphere"): (15_000, 1e-6, {}),
    ("de", "rastrigin"): (15_000, 1e-3, {}),
    ("de", "g04"): (15_000, 1e-3, {}),
    ("de", "mixed_integer"): (15_000, 1e-6, {}),
    ("nsga2", "sphere"): (6_000, 1e-3, {}),
    ("nsga2", "rastrigin"): (6_000, 5e-2, {}),
    ("nsga2", "g04"): (6_000, 2e-2, {}),
    ("nsga2", "mixed_integer"): (6_000, 1e-3, {}),
    ("sqp", "sphere"): (15_000, 1e-8, {"start": "baseline"}),
    ("sqp", "rastrigin"): (15_000, 1e-8, {"start": "baseline", "hessian": "exact"}),
    ("sqp", "g04"): (15_000, 1e-6, {"start": "baseline"}),
    ("sqp", "mixed_integer"): (15_000, 1e-8, {"start": "baseline", "materials": "enumerate"}),
}


@pytest.mark.parametrize("method,name", sorted(KNOWN), ids=lambda v: str(v))
def test_reaches_the_known_optimum(method, name):
    budget, tol, opts = KNOWN[method, name]
    problem = tp.KNOWN_OPTIMA[name]()
    scale = abs(problem.optimum_fitness) if name == "g04" else 1.0
    for seed in ((0, 1) if method in STOCHASTIC else (0,)):
        r = run(problem, method, budget=budget, rng=seed, **opts)
        err = abs(r.fitness - problem.optimum_fitness) / scale
        if err <= tol:
            break
    assert r.feasible and r.nfev <= budget
    assert err <= tol, f"{method} on {name}: error {err:.3g} > {tol:g} at x = {r.x}"
    if name == "mixed_integer":
        assert r.x[3:] == [2.0, -1.0]


def test_nsga2_front_on_zdt1():
    problem = tp.zdt1()
    r = run(problem, "nsga2", budget=5_000, rng=0)
    F = np.array(r.extra["front_objectives"])
    assert r.extra["front_size"] == len(F) > 50
    # the front lies on f2 = 1 - sqrt(f1) and its hypervolume is near the whole front's (0.8767)
    assert np.max(np.abs(F[:, 1] - (1 - np.sqrt(F[:, 0])))) < 0.05
    assert r.extra["hv_reference"] == [1.1, 1.1]
    assert 0.86 < r.extra["hypervolume"] <= problem.hv_optimum
    hv = r.history.extra["hypervolume"]
    assert hv[-1] == pytest.approx(r.extra["hypervolume"]) and hv[-1] > hv[0]


# -- the mixing arm -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def arm():
    from mixopt.problem import MixingArmProblem

    return MixingArmProblem()


ARM_BUDGET = 2_500  # reduced from the paper's 15,000 for the default test run


@pytest.mark.parametrize("method", METHODS)
def test_improves_on_the_baseline_arm(arm, method):
    baseline = arm.evaluate(arm.baseline_x[None, :])
    assert baseline.feasible[0]
    opts = {"start": "baseline"} if method == "sqp" else {}
    r = run(arm, method, budget=ARM_BUDGET, rng=0, **opts)
    assert r.feasible, f"{method}: infeasible result: {r.message}"
    assert r.fitness > baseline.fitness[0] + 0.05, (r.fitness, baseline.fitness[0])
    assert r.nfev <= ARM_BUDGET if method != "sqp" else r.njev > 0
    assert r.design["segments"][0]["material"]  # decoded
    assert set(r.objectives) == set(arm.objective_names)
    # the record's fitness is the exact model's, for x as reported
    ev = arm.evaluate(np.array(r.x)[None, :])
    assert r.fitness == ev.fitness[0]


def test_sqp_on_the_arm_reports_the_exact_reevaluation(arm):
    r = run(arm, "sqp", start="baseline", rng=0)
    assert r.status == STATUS_SUCCESS and r.feasible
    assert r.extra["reevaluated"].startswith("exact model")
    assert "re-evaluated with the exact model: feasible" in r.message
    assert r.extra["fitness_model"] == pytest.approx(r.fitness_raw, abs=0.02)  # KS smoothing only
    assert r.extra["materials"] == list(arm.baseline_x[arm.space.n_continuous:])
    assert r.nfev == r.extra["solver_calls"]["n_call_nlp_fg"] and r.njev > 0


def test_nsga2_on_the_arm_carries_a_feasible_front(arm):
    r = run(arm, "nsga2", budget=ARM_BUDGET, rng=0)
    X = np.array(r.extra["front_X"])
    assert len(X) == r.extra["front_size"] > 1
    ev = arm.evaluate(X)
    assert ev.feasible.all()
    assert np.allclose(ev.objectives, r.extra["front_objectives"])
    assert r.x == X[np.argmax(ev.fitness)].tolist()
    assert r.extra["hv_space"] == "1 - normalised score" and r.extra["hv_reference"] == [1.1] * 4
    assert 0 < r.extra["hypervolume"] < 1.1**4


# -- reproducibility ------------------------------------------------------------------------------------
def comparable(r: RunRecord) -> str:
    d = r.to_json()
    for k in RunRecord.TIMING_FIELDS:
        d.pop(k)
    return json.dumps(d, sort_keys=True)


REPRO = {"ga": {}, "pso": {}, "de": {}, "nsga2": {}, "sqp": {"start": "random"}}


@pytest.mark.parametrize("method", sorted(REPRO))
def test_same_seed_same_run_other_seed_other_run(method):
    problem = tp.g04()
    a, b, c = (run(problem, method, budget=1_200, rng=s, **REPRO[method]) for s in (11, 11, 12))
    assert comparable(a) == comparable(b)
    assert comparable(a) != comparable(c)
    g1, g2 = (run(problem, method, budget=1_200, rng=np.random.default_rng(5), **REPRO[method]) for _ in range(2))
    assert comparable(g1) == comparable(g2) and g1.seed is None


@pytest.mark.parametrize("method", ["ga", "pso", "nsga2"])
def test_serial_and_mapped_evaluation_agree(method):
    problem = tp.mixed_integer()
    a = run(problem, method, budget=1_000, rng=3)
    b = run(problem, method, budget=1_000, rng=3, map=map, chunks=4)
    da, db = a.to_json(), b.to_json()
    for d in (da, db):
        d.pop("wall_time_s"), d.pop("eval_time_s"), d.pop("options")
    assert da == db and b.options["map"] == "builtins.map"


# -- failures -------------------------------------------------------------------------------------------
def test_ipopt_at_its_iteration_limit_gives_a_record():
    r = run(tp.g04(), "sqp", solver="ipopt", max_iter=1, start="baseline")
    assert r.status == STATUS_MAX_ITER and not r.success
    assert "Maximum_Iterations_Exceeded" in r.message


@pytest.mark.parametrize("solver", ["sqpmethod", "ipopt"])
def test_infeasible_problem_gives_a_record(solver):
    r = run(tp.infeasible(), "sqp", solver=solver, start="baseline")
    assert r.status in (STATUS_FAILED, STATUS_MAX_ITER) and not r.success
    assert not r.feasible and r.violation > 0 and "INFEASIBLE" in r.message


def test_solver_exception_gives_a_record():
    r = run(tp.sphere(), "sqp", solver_options={"no_such_option": 1}, start="baseline")
    assert r.status == STATUS_ERROR and not r.success and "no_such_option" in r.message
    assert r.x == tp.sphere().baseline_x.tolist()


@pytest.mark.parametrize("method", STOCHASTIC)
def test_infeasible_problem_stochastic(method):
    r = run(tp.infeasible(), method, budget=400, rng=0)
    assert not r.feasible and r.status == STATUS_SUCCESS
    if method == "nsga2":
        assert r.extra["front_size"] == 0 and "no feasible design" in r.message


def test_unknown_method_lists_the_methods():
    with pytest.raises(ValueError, match=r"unknown method 'nope'; available: \[.*'de'.*'ga'.*'nsga2'.*'pso'.*'sqp'"):
        run(tp.sphere(), "nope")


@pytest.mark.parametrize("method", METHODS)
def test_unknown_option_is_named(method):
    with pytest.raises(TypeError, match="unknown option.*'popsize_typo'"):
        run(tp.sphere(), method, budget=500, popsize_typo=3)


@pytest.mark.parametrize("method,bad", [("ga", {"pc": 1.5}), ("ga", {"elite": 100}), ("pso", {"vmax_fraction": 0}),
                                        ("de", {"population": 3}), ("nsga2", {"population": 50}),
                                        ("sqp", {"solver": "snopt"}), ("sqp", {"materials": [9, 9, 9]})])
def test_bad_option_values_raise(method, bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        run(tp.mixed_integer() if method == "sqp" else tp.sphere(), method, budget=1_000, **bad)


def test_bad_budget_raises():
    with pytest.raises(ValueError, match="budget"):
        run(tp.sphere(), "ga", budget=0)


# -- the record's contract --------------------------------------------------------------------------------
@pytest.mark.parametrize("method", METHODS)
def test_history_and_counts(method):
    problem = tp.g04()
    budget = 1_234
    opts = {"start": "baseline"} if method == "sqp" else {}
    r = run(problem, method, budget=budget, rng=0, **opts)
    h = r.history
    n = len(h.gen)
    assert n > 1 and len(h.nfev) == len(h.best) == len(h.mean) == n
    assert all(len(v) == n for v in h.extra.values())
    assert np.all(np.diff(h.nfev) >= 0) and np.all(np.diff(h.best) >= 0)
    assert h.best[-1] >= max(h.mean) - 1e-9
    if method == "sqp":
        assert r.njev > 0 and h.nfev[-1] == r.nfev
    else:
        assert r.njev == 0 and h.nfev[-1] == r.nfev <= budget and n == r.nit
        assert r.fitness == pytest.approx(h.best[-1])
    if method in ("pso", "de", "nsga2"):
        assert r.nfev == (budget // 100) * 100  # whole generations of 100
    assert r.options["budget"] == budget and r.method == method and r.seed == 0
    back = RunRecord.from_json(json.loads(json.dumps(r.to_json())))
    assert comparable(back) == comparable(r)


@pytest.mark.parametrize("method", METHODS)
def test_callback_stops_the_run(method):
    seen = []

    def stop_after_three(history):
        seen.append(len(history.gen))
        return len(history.gen) >= 3

    opts = {"start": "baseline"} if method == "sqp" else {}
    r = run(tp.rastrigin(), method, budget=3_000, rng=0, callback=stop_after_three, **opts)
    assert r.status == STATUS_STOPPED and not r.success
    assert len(r.history.gen) == 3 and seen == [1, 2, 3]
    assert "callback" in r.message


@pytest.mark.parametrize("method", STOCHASTIC)
def test_callback_can_stop_at_generation_zero(method):
    r = run(tp.sphere(), method, budget=3_000, rng=0, callback=lambda h: True)
    assert r.status == STATUS_STOPPED and len(r.history.gen) == 1 and r.nfev == 100 and r.nit == 1


def test_ga_defaults_follow_the_paper():
    r = run(tp.sphere(), "ga", rng=0)
    o = r.options
    assert (o["population"], o["generations"], o["elite"]) == (100, 150, 2)
    assert (o["selection_rate"], o["pc"], o["pm"], o["pm_max"], o["b"]) == (0.74, 0.82, 0.08, 0.14, 5.0)
    assert r.nit == 150 and r.nfev <= base.DEFAULT_BUDGET


def test_de_budget_is_exact():
    r = run(tp.sphere(), "de", rng=0)
    assert r.nfev == base.DEFAULT_BUDGET and r.options["maxiter"] == 149 and r.nit == 150
    r = run(tp.sphere(), "de", budget=777, rng=0, population=50)
    assert r.nfev == 750


@pytest.mark.parametrize("method,handling", [("ga", "penalty"), ("pso", "penalty"), ("de", "penalty"),
                                              ("nsga2", "native")])
def test_every_record_declares_its_constraint_handling(method, handling):
    assert run(tp.g04(), method, budget=200, rng=0).extra["constraint_handling"] == handling


def test_a_plugin_that_declares_nothing_is_undeclared():
    rec = run(tp.sphere(), "de", budget=100, rng=0)
    rec.extra.pop("constraint_handling")
    assert base.declared("my_pkg.mod:search", rec).extra["constraint_handling"] == "undeclared"
    rec.extra["constraint_handling"] = "native"
    assert base.declared("my_pkg.mod:search", rec).extra["constraint_handling"] == "native"  # a method's own word stands
