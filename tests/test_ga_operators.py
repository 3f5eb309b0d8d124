"""The GA's operators, one at a time, each with an explicit Generator / random.Random."""

from __future__ import annotations

import random

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.optimisers import ga, run
from mixopt.optimisers.testproblems import TextbookProblem

# a mixed space like the arm's: 4 continuous genes, 3 categorical genes with 4 values
XL = np.array([820.0, 110.0, 4.0, 25.0, 0.0, 0.0, 0.0])
XU = np.array([1460.0, 245.0, 20.0, 170.0, 3.0, 3.0, 3.0])
INTEG = np.arange(7) >= 4


def random_genes(gen: np.random.Generator) -> list[float]:
    x = XL + gen.random(7) * (XU - XL)
    x[INTEG] = gen.integers(0, 4, INTEG.sum())
    return x.tolist()


def population(fitness, gen=None):
    gen = gen or np.random.default_rng(0)
    return [ga.make_individual(random_genes(gen), f) for f in fitness]


def assert_in_space(ind):
    x = np.asarray(ind, float)
    assert np.all(x >= XL) and np.all(x <= XU), x
    assert np.all(x[INTEG] == np.rint(x[INTEG])), x


# -- selection ------------------------------------------------------------------------------------
@pytest.mark.parametrize("elite", [0, 1, 2, 5])
def test_selection_keeps_the_elite_first(elite):
    fit = np.random.default_rng(1).normal(size=30)
    pop = population(fit)
    chosen = ga.sel_hybrid(pop, 30, np.random.default_rng(2), elite=elite)
    assert len(chosen) == 30
    best = np.argsort(-fit)[:elite]
    assert [id(c) for c in chosen[:elite]] == [id(pop[i]) for i in best]


def test_tournament_winner_share_is_the_selection_rate():
    # two designs, tournaments only: the fitter wins each binary tournament with p = 0.74
    pop = population([0.0, 1.0])
    chosen = ga.sel_hybrid(pop, 20_002, np.random.default_rng(3), elite=2, rate=0.74, roulette_share=0.0)
    share = np.mean([c is pop[1] for c in chosen[2:]])
    assert abs(share - 0.74) < 0.015, share


def test_deterministic_tournament_never_picks_the_worst():
    pop = population(np.arange(10.0))
    chosen = ga.sel_hybrid(pop, 500, np.random.default_rng(4), elite=0, rate=1.0, roulette_share=0.0)
    assert all(c is not pop[0] for c in chosen)


def test_roulette_on_negative_and_equal_fitness():
    # penalised fitness is often negative: the wheel works on shifted values, never NaN
    pop = population([-5.0, -4.0, -1.0, 0.5])
    chosen = ga.sel_hybrid(pop, 4000, np.random.default_rng(5), elite=0, roulette_share=1.0)
    counts = np.bincount([pop.index(c) for c in chosen], minlength=4)
    assert counts[3] > counts[2] > counts[1] > counts[0] > 0
    flat = population([0.3] * 4)
    chosen = ga.sel_hybrid(flat, 4000, np.random.default_rng(6), elite=0, roulette_share=1.0)
    counts = np.bincount([flat.index(c) for c in chosen], minlength=4)
    assert np.all(np.abs(counts / 4000 - 0.25) < 0.04), counts


# -- crossover ------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_crossover_respects_bounds_and_keeps_materials_integral(seed):
    gen = np.random.default_rng(seed)
    a, b = ga.make_individual(random_genes(gen), 1.0), ga.make_individual(random_genes(gen), 2.0)
    before = np.array([a, b], float)
    c, d = ga.cx_hybrid(a, b, random.Random(seed))
    after = np.array([c, d], float)
    for ind in (c, d):
        assert_in_space(ind)
        assert not ind.fitness.valid  # invalidated: the loop re-evaluates them
    # both operators exchange whole genes: every position keeps its pair of values
    assert np.array_equal(np.sort(before, axis=0), np.sort(after, axis=0))


def test_crossover_uses_both_operators():
    gen = np.random.default_rng(7)
    kinds = set()
    for s in range(200):
        a, b = ga.make_individual(random_genes(gen)), ga.make_individual(random_genes(gen))
        a0 = list(a)
        ga.cx_hybrid(a, b, random.Random(s))
        swapped = [i for i in range(7) if a[i] != a0[i]]
        # one-point: the swapped positions form one tail block
        kinds.add("one-point" if swapped and swapped == list(range(swapped[0], 7)) else "other")
    assert kinds == {"one-point", "other"}


# -- mutation -------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), t=st.integers(0, 149), pm=st.sampled_from([0.08, 0.5, 1.0]))
def test_mutation_respects_bounds_and_keeps_materials_integral(seed, t, pm):
    gen = np.random.default_rng(seed)
    ind = ga.make_individual(random_genes(gen), 0.0)
    (ind,) = ga.mut_nonuniform_reset(ind, gen, t=t, T=150, xl=XL, xu=XU, integrality=INTEG, pm=pm)
    assert_in_space(ind)


def test_mutation_rate_zero_and_one():
    gen = np.random.default_rng(8)
    x = random_genes(gen)
    ind = ga.make_individual(x, 0.0)
    ga.mut_nonuniform_reset(ind, gen, t=0, T=150, xl=XL, xu=XU, integrality=INTEG, pm=0.0)
    assert list(ind) == x and ind.fitness.valid
    ga.mut_nonuniform_reset(ind, gen, t=0, T=150, xl=XL, xu=XU, integrality=INTEG, pm=1.0)
    assert not ind.fitness.valid
    assert np.all(np.asarray(ind)[~INTEG] != np.asarray(x)[~INTEG])


def test_materials_reset_covers_every_category():
    gen = np.random.default_rng(9)
    seen = set()
    for _ in range(100):
        ind = ga.make_individual(random_genes(gen))
        ga.mut_nonuniform_reset(ind, gen, t=0, T=150, xl=XL, xu=XU, integrality=INTEG, pm=1.0)
        seen |= set(np.asarray(ind)[INTEG].tolist())
    assert seen == {0.0, 1.0, 2.0, 3.0}


def test_nonuniform_step_shrinks_with_generations():
    u, r = np.full(1000, 10.0), np.random.default_rng(10).random(1000)
    steps = [ga.nonuniform_delta(t, 150, u, r, b=5.0) for t in (0, 50, 100, 149)]
    for s in steps:
        assert np.all((s >= 0) & (s <= u))
    means = [s.mean() for s in steps]
    assert means == sorted(means, reverse=True) and means[-1] < 1e-6 * means[0]
    # at t = 0 the step is u (1 - r): uniform over the whole way to the bound
    assert np.allclose(steps[0], u * (1 - r))


# -- adaptive rate --------------------------------------------------------------------------------
def test_rate_rises_when_diversity_collapses_and_recovers():
    kw = dict(pm_base=0.08, pm_max=0.14, threshold=1e-5, stall_generations=5, factor=1.5)
    pm, stall, trace = 0.08, 0, []
    for _ in range(12):  # identical fitness everywhere: variance 0
        pm, stall = ga.adapt_rate(pm, 0.0, stall, **kw)
        trace.append(pm)
    assert trace[:4] == [0.08] * 4  # below the threshold for fewer than 5 generations
    assert trace[4] == pytest.approx(0.12)  # x 1.5 after 5
    assert trace[9] == pytest.approx(0.14)  # capped at pm_max
    pm, stall = ga.adapt_rate(pm, 1.0, stall, **kw)  # diversity back
    assert (pm, stall) == (0.08, 0)


class Flat(TextbookProblem):
    """Every design has the same fitness: the population's variance is 0 from the start."""

    name = "flat"
    optimum_fitness = 0.0

    def __init__(self):
        super().__init__([0.0] * 3 + [0.0], [1.0] * 3 + [3.0], n_int=1)

    def formulas(self, c, lib):
        return [0.0 * c[0]], []


def test_ga_raises_the_rate_on_a_population_of_identical_fitness():
    r = run(Flat(), "ga", budget=2000, rng=0, stall_generations=3)
    pm = r.history.extra["pm"]
    assert r.history.extra["variance"] == [0.0] * len(pm)
    # history.extra["pm"][t] is the rate that made generation t: 3 flat generations (0-2), then x 1.5
    assert pm[:3] == [0.08] * 3 and pm[3] == pytest.approx(0.12) and pm[6] == pytest.approx(0.14)
    assert max(pm) == pytest.approx(0.14)


def test_creator_classes_are_created_once():
    from deap import creator

    assert ga.individual_class() is ga.individual_class()
    assert hasattr(creator, ga.INDIVIDUAL_CLASS)
