"""Gradient methods over the whole hybrid problem (ipopt-enum, minlp, memetic) on the shipped
mixed-integer test problems, and the COCO-style target statistics."""

from __future__ import annotations

import os

import numpy as np
import pytest

from mixopt.harness.statistics import ecdf_runtimes, ert, evaluation_equivalents, gap_targets, runtime_to_target
from mixopt.optimisers import methods, run
from mixopt.optimisers import minlp as minlp_module
from mixopt.optimisers.gradient_model import Ledger
from mixopt.optimisers.minlp import SolverCrashed, isolated, one_hot_encoding, parse_log, solve_relaxation
from mixopt.optimisers.testproblems import (
    MIXED_INTEGER_OPTIMA,
    IntegerSphere,
    MaterialTrap,
    infeasible_mixed,
    material_trap,
    sphere,
)

GRADIENT = ("ipopt-enum", "minlp", "memetic")
#: settings per method for the small test problems (memetic: polish often, three assignments)
SETTINGS = {"ipopt-enum": dict(budget=5000), "minlp": dict(budget=5000),
            "memetic": dict(budget=3000, polish_elites=3, polish_every=3)}


def test_registered():
    assert set(GRADIENT) <= set(methods())


def test_trap_relaxation_rounds_to_the_wrong_assignment():
    p = material_trap()
    relax = solve_relaxation(p)
    assert relax["return_status"] == "Solve_Succeeded"
    np.testing.assert_allclose(relax["weights"][0], [0.1, 0.5, 0.4], atol=1e-6)
    assert relax["rounded"] == list(p.runner_up) != list(p.optimum_x[2:])
    # the rounded assignment's own optimum (IPOPT with those materials fixed) is worse
    rounded = run(p, "sqp", solver="ipopt", materials=relax["rounded"], start="baseline")
    assert rounded.feasible and rounded.fitness == pytest.approx(p.runner_up_fitness, abs=1e-5)
    assert rounded.fitness < p.optimum_fitness - 0.05


@pytest.mark.parametrize("name", sorted(MIXED_INTEGER_OPTIMA))
@pytest.mark.parametrize("method", GRADIENT)
def test_reaches_the_known_optimum(method, name):
    p = MIXED_INTEGER_OPTIMA[name]()
    r = run(p, method, rng=0, **SETTINGS[method])
    assert r.feasible
    assert r.fitness == pytest.approx(p.optimum_fitness, abs=1e-5)
    assert r.x[-2:] == list(p.optimum_x[-2:])
    assert r.njev > 0 and r.nfev > 0


def _without_timing(rec) -> dict:
    d = rec.to_json()
    for k in rec.TIMING_FIELDS:
        d.pop(k)
    d["history"]["extra"].pop("wall_s")
    return d


@pytest.mark.parametrize("method", GRADIENT)
def test_same_seed_same_record(method):
    p = material_trap()
    kw = dict(SETTINGS[method], rng=3)
    if method == "ipopt-enum":
        kw["starts"] = 2  # the random start depends on the seed
    if method == "minlp":
        kw["start"] = "random"
    a, b = run(p, method, **kw), run(p, method, **kw)
    assert _without_timing(a) == _without_timing(b)


@pytest.mark.parametrize("method", ("ipopt-enum", "minlp"))
def test_failing_solver_gives_a_non_success_record(method):
    cut = run(material_trap(), method, budget=5000, rng=0, max_iter=1, continuation=())
    assert not cut.success and cut.status != 0 and cut.message
    none = run(infeasible_mixed(), method, budget=5000, rng=0)
    assert not none.success and not none.feasible
    assert ("Infeasible" if method == "ipopt-enum" else "INFEASIBLE") in none.message


@pytest.mark.parametrize("ratio", (None, 3.0))
@pytest.mark.parametrize("budget", (60, 400))
@pytest.mark.parametrize("method", GRADIENT)
def test_budget_never_exceeded(method, budget, ratio):
    kw = dict(SETTINGS[method], budget=budget, cost_ratio=ratio)
    if method == "memetic":
        kw.update(population=10)
    r = run(material_trap(), method, rng=1, **kw)
    if ratio is None:
        assert r.nfev <= budget and r.njev <= budget
    else:
        assert r.nfev + ratio * r.njev <= budget
        assert r.extra["evaluation_equivalents"] == pytest.approx(r.nfev + ratio * r.njev)
    assert r.history.nfev[-1] <= r.nfev


def test_budget_binds_and_refuses():
    # the same run with a tighter budget stops early: the limit is what stops it
    free = run(material_trap(), "ipopt-enum", budget=10_000, rng=1, cost_ratio=3.0)
    tight = run(material_trap(), "ipopt-enum", budget=120, rng=1, cost_ratio=3.0)
    assert not free.extra["budget_exhausted"] and tight.extra["budget_exhausted"]
    assert free.nfev + 3 * free.njev > 120 >= tight.nfev + 3 * tight.njev
    with pytest.raises(ValueError, match="cannot pay one solve"):
        run(material_trap(), "ipopt-enum", budget=4, cost_ratio=3.0)
    cut = run(material_trap(), "minlp", budget=60, rng=1, cost_ratio=3.0)
    assert not cut.success and "budget exhausted" in cut.message
    led = Ledger(10, 2.0)
    assert led.take(n_f=4, n_j=3) and not led.take(n_f=1) and (led.nfev, led.njev) == (4, 3)
    led = Ledger(10)
    assert led.take(n_f=10, n_j=10) and not led.take(n_j=1) and not led.take(n_f=1)


def test_pruning_is_as_sound_as_the_bound():
    p = material_trap()
    r = run(p, "ipopt-enum", budget=5000, rng=0, prune=True)
    assert r.fitness == pytest.approx(p.optimum_fitness, abs=1e-5)
    assert len(r.extra["pruned"]) == 8  # every other assignment's bound is below the optimum
    assert r.nfev < run(p, "ipopt-enum", budget=5000, rng=0).nfev

    class WrongBound(MaterialTrap):
        def fitness_upper_bound(self, materials):  # not a bound for the optimum's assignment
            return -10.0 if list(materials) == [2.0, 2.0] else super().fitness_upper_bound(materials)

    wrong = run(WrongBound(), "ipopt-enum", budget=5000, rng=0, prune=True)
    assert [2.0, 2.0] in wrong.extra["pruned"]
    assert wrong.fitness == pytest.approx(p.runner_up_fitness, abs=1e-5)
    with pytest.raises(TypeError, match="fitness_upper_bound"):
        run(IntegerSphere(), "ipopt-enum", budget=100, prune=True)


def test_minlp_reports_nodes_and_checks_its_encoding():
    r = run(material_trap(), "minlp", budget=5000, rng=0)
    assert isinstance(r.extra["nodes"], int) and r.extra["nlp_solves"] > 0
    log = ("NLP0014I 1 OPT\nNLP0014I 2 OPT\n"
           "Cbc0001I Search completed - best objective 0.4, took 7 iterations and 5 nodes")
    assert parse_log(log) == {"nodes": 5, "lp_iterations": 7, "nlp_solves": 2}
    assert parse_log("nothing")["nodes"] is None

    class Coupled(IntegerSphere):
        def material_parameters(self, materials):  # gene 0's value depends on gene 1: not one-hot exact
            m = np.asarray(materials, float)
            return np.array([m[0] * (1 + abs(m[1])), m[1]])

    with pytest.raises(ValueError, match="not separable"):
        one_hot_encoding(Coupled())
    values, p0, D = one_hot_encoding(IntegerSphere())
    assert [len(v) for v in values] == [7, 7] and D.shape == (2, 14)


def test_gap_targets_and_ert():
    gaps, targets = gap_targets(0.8, n=13)
    assert gaps[0] == pytest.approx(0.30) and gaps[-1] == pytest.approx(1e-4) and len(gaps) == 13
    np.testing.assert_allclose(np.diff(np.log(gaps)), np.log(gaps[1] / gaps[0]))
    np.testing.assert_allclose(targets, 0.8 * (1 - gaps))
    with pytest.raises(ValueError, match="smallest"):
        gap_targets(0.8, largest=1e-4, smallest=0.3)
    assert runtime_to_target([1, 2, 5], [0.1, 0.5, 0.7], 0.5) == 2.0
    assert runtime_to_target([1, 2, 5], [0.1, 0.5, 0.7], 0.9) == np.inf
    # three runs, two reach the target (at 10 and 30), the third spends 200: ERT = 240 / 2
    assert ert([10, np.inf, 30], [100, 200, 300]) == 120.0
    assert ert([np.inf], [5]) == np.inf
    runs = [([1, 2, 3], [0.1, 0.5, 0.9]), ([1, 2, 3], [0.1, 0.1, 0.1])]
    np.testing.assert_allclose(ecdf_runtimes(runs, [0.5, 0.9], [1, 2, 3]), [0, 0.25, 0.5])
    np.testing.assert_allclose(evaluation_equivalents([10, 20], [1, 2], 2.5), [12.5, 25])


@pytest.mark.parametrize("method", GRADIENT)
def test_bad_options_are_named(method):
    with pytest.raises(TypeError, match="unknown option.*'starts_typo'"):
        run(material_trap(), method, budget=500, starts_typo=3)
    with pytest.raises(ValueError, match="cost_ratio"):
        run(material_trap(), method, budget=500, cost_ratio=-1.0)
    with pytest.raises(TypeError, match="casadi_model_parametric"):
        run(sphere(), method, budget=500)


def test_order_is_an_ordering_not_a_pruning():
    p = material_trap()
    kw = dict(budget=5000, rng=0, cost_ratio=3.0)
    model, lex = run(p, "ipopt-enum", order="model", **kw), run(p, "ipopt-enum", order="lexicographic", **kw)
    screened = model.extra["screened"]
    # solved best screened value first, and the screening paid one counted evaluation per assignment
    first = [s["materials"] for s in model.extra["solves"] if s["stage"] == 0]
    values = [screened["-".join(f"{m:g}" for m in a)] for a in first]
    assert values == sorted(values, reverse=True) and len(first) == len(screened) == 9
    assert model.nfev - lex.nfev == 9 and lex.extra["screened"] == {}
    assert [s["materials"] for s in lex.extra["solves"] if s["stage"] == 0] == sorted(first)
    # the trap's optimum screens near last (its start is poor), yet every assignment is still solved
    assert first.index([2.0, 2.0]) >= 6
    for r in (model, lex):
        assert r.fitness == pytest.approx(p.optimum_fitness, abs=1e-5) and r.x[-2:] == [2.0, 2.0]
    with pytest.raises(ValueError, match="'order'.*'lexicographic'"):
        run(p, "ipopt-enum", budget=100, order="random")


def test_ledger_deadline_refuses_new_work_only():
    import time

    led = Ledger(100, 2.0, deadline=time.perf_counter() - 1.0)
    assert led.out_of_time() and not led.affords(1) and not led.affords(n_j=1) and led.affords(0, 0)
    assert Ledger(100, 2.0, deadline=time.perf_counter() + 60).affords(1, 1)


def test_runs_on_one_problem_share_its_solvers():
    # run() hands every run a new counter around the problem: the solvers are cached on the
    # problem it wraps, so a second run builds nothing (the league runs many on one problem)
    from mixopt.optimisers import ipopt_enum as IE

    p = material_trap()
    run(p, "ipopt-enum", budget=2000, rng=0)
    calls = []
    real = IE.ca.nlpsol
    IE.ca.nlpsol = lambda *a, **k: calls.append(a[0]) or real(*a, **k)
    try:
        again = run(p, "ipopt-enum", budget=2000, rng=1)
    finally:
        IE.ca.nlpsol = real
    assert again.njev > 0 and calls == []
    other = material_trap()
    IE.ca.nlpsol = lambda *a, **k: calls.append(a[0]) or real(*a, **k)
    try:
        run(other, "ipopt-enum", budget=2000, rng=0)
    finally:
        IE.ca.nlpsol = real
    assert calls  # another problem object builds its own


def _segfault():
    import ctypes
    ctypes.string_at(0)  # reads address 0: a segmentation fault, as in Bonmin's Cbc at a refused point


@pytest.mark.skipif(not hasattr(os, "fork"), reason="isolation needs os.fork")
def test_isolated_returns_raises_and_survives_a_crash(capfd):
    assert isolated(lambda: {"x": np.arange(3.0)})["x"].tolist() == [0.0, 1.0, 2.0]
    with pytest.raises(RuntimeError, match="ValueError: bad"):
        isolated(lambda: (_ for _ in ()).throw(ValueError("bad")))
    with pytest.raises(SolverCrashed, match="signal 11"):
        isolated(_segfault)
    isolated(lambda: print("from the child"))
    assert "from the child" in capfd.readouterr().out
    assert isolated(lambda: os.getpid()) != os.getpid()  # it did run elsewhere


@pytest.mark.skipif(not hasattr(os, "fork"), reason="isolation needs os.fork")
def test_a_bonmin_crash_is_a_record_with_the_budget_spent(monkeypatch):
    """A Bonmin that dies in C code (as Cbc did in the league) ends as a non-success record,
    counted as having spent the budget; without the isolation this test's process would die."""
    import casadi as ca

    real = ca.nlpsol

    def crashing(name, plugin, *args, **kw):
        solver = real(name, plugin, *args, **kw)
        if plugin != "bonmin":
            return solver

        class Crashes:
            def __call__(self, **_):
                _segfault()

            def stats(self):
                return solver.stats()
        return Crashes()

    monkeypatch.setattr(minlp_module.ca, "nlpsol", crashing)
    r = run(material_trap(), "minlp", budget=400, rng=1, cost_ratio=3.0)
    assert not r.success and "SolverCrashed" in r.message and "budget exhausted" in r.message
    assert 400 - 3.0 < r.extra["evaluation_equivalents"] <= 400
    assert np.isfinite(r.fitness)


# -- the shared model functions ------------------------------------------------------------------------
@pytest.mark.parametrize("solver", ["sqpmethod", "ipopt"])
def test_sqp_on_the_model_functions_matches_sqp_on_the_graph(solver, monkeypatch):
    """The callback route (the model functions, no derivation per solver) reaches the optimum
    the SX-graph route reaches, in the same number of iterations, and derives no graph."""
    from mixopt.optimisers import sqp as sqp_module

    p = material_trap()
    mats = list(p.optimum_x[2:])
    via_functions = run(p, "sqp", solver=solver, materials=mats, start="baseline")
    graphs = []
    real = type(p).casadi_model

    def counted(self, *a, **k):
        graphs.append(1)
        return real(self, *a, **k)

    monkeypatch.setattr(type(p), "casadi_model", counted)
    run(p, "sqp", solver=solver, materials=mats, start="baseline")
    assert graphs == []  # the callback route builds no per-assignment graph
    monkeypatch.setattr(sqp_module, "_parametric", lambda problem, opts: False)
    via_graph = run(p, "sqp", solver=solver, materials=mats, start="baseline")
    assert graphs  # and the forced graph route does
    assert via_functions.success and via_graph.success
    np.testing.assert_allclose(via_functions.x, via_graph.x, rtol=1e-7, atol=1e-9)
    assert via_functions.fun == pytest.approx(via_graph.fun, rel=1e-9)
    assert abs(via_functions.nit - via_graph.nit) <= 1


def test_minlp_one_hot_jacobian_is_the_chain_rule_of_the_model_functions():
    """The one-hot functions (model functions composed with p = p0 + D b) have the Jacobian of
    the composed graph, by finite differences."""
    p = material_trap()
    values, fn, jac = minlp_module.one_hot_functions(p, 100.0)
    nw = fn.size1_in(0)
    rng = np.random.default_rng(0)
    w = rng.random(nw)
    dF, dg = (np.array(a) for a in jac(w, np.zeros(0)))
    h = 1e-6
    for i in range(nw):
        e = np.zeros(nw)
        e[i] = h
        Fp, gp = (np.array(a).ravel() for a in fn(w + e, np.zeros(0)))
        Fm, gm_ = (np.array(a).ravel() for a in fn(w - e, np.zeros(0)))
        np.testing.assert_allclose(dF[0, i], (Fp - Fm)[0] / (2 * h), rtol=1e-5, atol=1e-7)
        np.testing.assert_allclose(dg[:, i], (gp - gm_) / (2 * h), rtol=1e-5, atol=1e-7)


def test_memetic_polishing_keeps_to_its_share_of_the_budget():
    """Issue 29: the GA keeps at least two thirds of the budget whatever a gradient costs; the
    same run with the share lifted lets the polishing take more (so the cap is what binds)."""
    kw = dict(SETTINGS["memetic"], budget=3000, cost_ratio=40.0, population=20, polish_every=1)
    capped = run(material_trap(), "memetic", rng=2, **kw)
    free = run(material_trap(), "memetic", rng=2, polish_share=1.0, **kw)
    spent = [sum(p["nfev"] + 40.0 * p["njev"] for p in r.extra["polishing"]) for r in (capped, free)]
    assert capped.extra["polishing_equivalents"] == pytest.approx(spent[0])
    assert spent[0] <= 3000 / 3 + 1e-9 < spent[1]
    assert capped.nfev + 40.0 * capped.njev <= 3000
    with pytest.raises(ValueError, match="'polish_share' must be a number in"):
        run(material_trap(), "memetic", budget=3000, rng=2, polish_share=0)


def test_the_one_hot_form_keeps_material_properties_positive_off_the_simplex():
    """Bonmin's iterates visit b with sum_k b[s, k] != 1 (the equality not yet met); there the
    properties must stay positive (a negative density gave the model a NaN, and Bonmin
    stopped). The offset form p(m0) + D b, which the encoding replaced, fails this on the
    same sample."""
    from mixopt.problem import MixingArmProblem

    problem = MixingArmProblem()
    values, c, H = one_hot_encoding(problem)
    B = np.random.default_rng(0).random((500, H.shape[1]))
    assert np.all(c + B @ H.T > 0)
    m0 = np.array([v[0] for v in values])
    p0 = np.asarray(problem.material_parameters(m0), float)
    offsets = np.cumsum([0] + [len(v) for v in values])
    D = np.zeros_like(H)
    for s, vals in enumerate(values):
        for k, v in enumerate(vals):
            m = m0.copy()
            m[s] = v
            D[:, offsets[s] + k] = np.asarray(problem.material_parameters(m), float) - p0
    assert np.any(p0 + B @ D.T <= 0)
