"""The paper's genetic algorithm (sections 2.3.1-2.3.5, Table 4) in DEAP.

Pseudocode (population ``N``, ``G = budget // N`` generations counting the initial one)::

    P <- N uniform random designs; evaluate P                      # generation 0
    for t = 1 .. G-1:
        S      <- sel_hybrid(P, N)          # the E best first, then N-E parents
        elite  <- clone(S[:E]);  children <- clone(S[E:])
        for each consecutive pair of children: with prob. pc, cx_hybrid(pair)
        for each child: mut_nonuniform_reset(child, t, G, pm)
        evaluate the children whose genes changed (one batched call)
        P <- elite + children
        pm <- adapt_rate(pm, var(fitness(P)))

Interpretations of the paper (which gives the operators' names and rates, not their details):

* **Budget.** ``G = budget // population`` generations *including* the initial population
  (15,000 = 100 x 150 at the paper's settings). Only changed individuals are evaluated (the
  DEAP convention), and the ``elite`` copies are never re-evaluated, so ``nfev`` is below the
  budget (about 13,000-13,900 of 15,000 at the defaults, depending on the problem) and never
  above it; the record's message says how much was used. ``exact_budget=True`` (the extended
  suite, where every method gets the same evaluations) runs generations until the budget is
  spent exactly: the last generation evaluates only the children that fit (the others are
  dropped), and the mutation schedule's progress ``t / G`` becomes ``nfev / budget``.
* **Elitism.** The best ``elite`` (2) designs pass unchanged into the next generation; the
  other ``N - elite`` places are filled by selection and variation.
* **Hybrid selection, "selection rate 0.74".** Half of the ``N - elite`` parents come from a
  roulette wheel on the fitness shifted to be positive (``f - min f`` plus 1 % of the
  population's fitness span, so the worst design keeps a small chance; uniform when all are
  equal), the other half from binary tournaments in which the fitter of two distinct random
  designs wins with probability ``selection_rate`` = 0.74 (a probabilistic tournament, Goldberg
  & Deb 1991). The paper's "selection rate" is read as that winning probability. Parents are
  shuffled before pairing, so roulette and tournament parents mate with each other.
* **Crossover, pc 0.82** (the mean of the paper's 0.80-0.85 best range): each consecutive
  pair of parents mates with probability ``pc``; a mating pair gets DEAP's ``cxOnePoint`` or
  ``cxUniform`` (``indpb`` 0.5) with equal probability. Both exchange whole genes, so bounds
  and integral material genes are kept.
* **Mutation, pm 0.08 per gene** (the paper's best 0.07-0.08): a continuous gene ``y`` moves
  by Michalewicz's (1992) non-uniform mutation, up or down with equal probability,
  ``y + D(t, xu - y)`` or ``y - D(t, y - xl)`` with ``D(t, u) = u (1 - r^((1 - t/G)^b))``,
  ``r ~ U(0, 1)``, ``b = 5``: steps shrink as ``t -> G`` and never leave the bounds. A
  categorical (material) gene is reset to a uniformly drawn category (the current one
  included).
* **Adaptive rate.** The variance of the penalised fitness of the population's feasible
  members (all members while fewer than two are feasible: the penalty would otherwise dominate)
  is compared with ``variance_threshold`` (1e-4: a standard deviation of 1 % of the fitness
  scale, i.e. a collapsed population) after every generation; after ``stall_generations`` (5)
  consecutive generations below it, ``pm`` is multiplied by ``pm_factor`` (1.5), capped at
  ``pm_max`` (0.14, the top of the paper's range 0.01-0.14), and the count restarts (so the
  rate keeps rising while diversity stays collapsed); as soon as the variance is back above
  the threshold, ``pm`` returns to its base value.
* **Constraints** enter through the problem's penalised fitness (feasible designs always
  above infeasible ones), as the paper evaluates "dynamic feasibility constraints inside the
  fitness".

DEAP is used for what it does: the ``creator`` classes (created lazily, once, inside this
adapter), the ``Toolbox`` holding the operators, ``cxOnePoint``/``cxUniform``, cloning and
``toolbox.map`` as the hook for parallel evaluation (option ``map``: any map-like; the default
evaluates the whole population in one ``problem.evaluate`` call). No global random state is
touched: selection and mutation draw from the run's ``numpy.random.Generator``, DEAP's
crossovers from the run's ``random.Random`` (see :func:`~mixopt.optimisers.base.with_random`).

References: Holland (1975); Goldberg, *Genetic Algorithms in Search, Optimization and
Machine Learning* (1989); Goldberg & Deb, "A comparative analysis of selection schemes used
in genetic algorithms" (1991); Michalewicz, *Genetic Algorithms + Data Structures =
Evolution Programs* (1992), non-uniform mutation; Fortin et al., "DEAP: Evolutionary
Algorithms Made Easy", JMLR 13 (2012).
"""

from __future__ import annotations

import random

import numpy as np
from deap import base as deap_base
from deap import creator, tools

from . import base

DEFAULTS = dict(population=100, generations=None, exact_budget=False, elite=2, selection_rate=0.74, roulette_share=0.5, pc=0.82,
                cx_uniform_share=0.5, cx_indpb=0.5, pm=0.08, pm_max=0.14, pm_factor=1.5, b=5.0,
                variance_threshold=1e-4, stall_generations=5, map=None, chunks=1)

FITNESS_CLASS = "MixoptFitnessMax"
INDIVIDUAL_CLASS = "MixoptIndividual"


def individual_class():
    """DEAP's ``creator`` classes for this adapter, created on first use (never at import)."""
    if not hasattr(creator, FITNESS_CLASS):
        creator.create(FITNESS_CLASS, deap_base.Fitness, weights=(1.0,))
    if not hasattr(creator, INDIVIDUAL_CLASS):
        creator.create(INDIVIDUAL_CLASS, list, fitness=getattr(creator, FITNESS_CLASS))
    return getattr(creator, INDIVIDUAL_CLASS)


def make_individual(genes, fitness: float | None = None):
    ind = individual_class()(float(v) for v in genes)
    if fitness is not None:
        ind.fitness.values = (float(fitness),)
    return ind


# -- operators ------------------------------------------------------------------------------------
def sel_hybrid(individuals, k: int, rng: np.random.Generator, *, elite: int = 2, rate: float = 0.74,
               roulette_share: float = 0.5) -> list:
    """Select ``k`` individuals: the ``elite`` best first, then ``k - elite`` parents.

    Of the parents, ``round(roulette_share * (k - elite))`` come from a roulette wheel on the
    fitness shifted to be positive and the rest from probabilistic binary tournaments (the
    fitter of two distinct individuals wins with probability ``rate``). Returns references
    (DEAP convention: the caller clones).
    """
    f = np.array([ind.fitness.values[0] for ind in individuals], float)
    n = len(f)
    if n == 0 or k < elite:
        raise ValueError(f"sel_hybrid: need k >= elite and a non-empty population, got k={k}, elite={elite}, n={n}")
    order = np.argsort(-f, kind="stable")
    m = k - elite
    n_roul = int(round(roulette_share * m))
    n_tour = m - n_roul
    w = f - f.min()
    span = w.max()
    p = (w + 0.01 * span) / (w + 0.01 * span).sum() if span > 0 else np.full(n, 1.0 / n)
    roul = rng.choice(n, size=n_roul, p=p)
    a = rng.integers(n, size=n_tour)
    b = (a + rng.integers(1, n, size=n_tour)) % n if n > 1 else a
    better = np.where(f[a] >= f[b], a, b)
    worse = np.where(f[a] >= f[b], b, a)
    tour = np.where(rng.random(n_tour) < rate, better, worse)
    parents = rng.permutation(np.concatenate([roul, tour]).astype(int))
    return [individuals[i] for i in order[:elite]] + [individuals[i] for i in parents]


def cx_hybrid(ind1, ind2, rnd: random.Random, *, uniform_share: float = 0.5, indpb: float = 0.5):
    """Mate two individuals in place: DEAP ``cxUniform`` (gene-wise swap with ``indpb``) with
    probability ``uniform_share``, else ``cxOnePoint``; both fitnesses are invalidated."""
    if rnd.random() < uniform_share:
        base.with_random(tools.cxUniform, rnd)(ind1, ind2, indpb)
    else:
        base.with_random(tools.cxOnePoint, rnd)(ind1, ind2)
    for ind in (ind1, ind2):
        if hasattr(ind, "fitness"):
            del ind.fitness.values
    return ind1, ind2


def nonuniform_delta(t: int, T: int, u: np.ndarray, r: np.ndarray, b: float = 5.0) -> np.ndarray:
    """Michalewicz's step ``D(t, u) = u (1 - r^((1 - t/T)^b))``: in ``[0, u]``, shrinking as t -> T."""
    return u * (1.0 - r ** ((1.0 - min(t, T) / T) ** b))


def mut_nonuniform_reset(individual, rng: np.random.Generator, *, t: int, T: int, xl, xu, integrality,
                         pm: float, b: float = 5.0):
    """Mutate each gene with probability ``pm``, in place: non-uniform (Michalewicz 1992) for
    continuous genes, a uniform reset for integer (categorical) genes. Returns ``(individual,)``;
    the fitness is invalidated when a gene was drawn for mutation."""
    xl, xu = np.asarray(xl, float), np.asarray(xu, float)
    integ = np.asarray(integrality, bool)
    y = np.asarray(individual, float)
    n = len(y)
    hit = rng.random(n) < pm
    up = rng.random(n) < 0.5
    r = rng.random(n)
    u = rng.random(n)  # one draw per gene, used by categorical genes only
    cats = np.minimum(xl + np.floor(u * (xu - xl + 1.0)), xu)
    new = np.where(up, y + nonuniform_delta(t, T, xu - y, r, b), y - nonuniform_delta(t, T, y - xl, r, b))
    new = np.clip(new, xl, xu)
    new = np.where(integ, cats, new)
    y = np.where(hit, new, y)
    individual[:] = y.tolist()
    if hit.any() and hasattr(individual, "fitness"):
        del individual.fitness.values
    return (individual,)


def adapt_rate(pm: float, variance: float, stall: int, *, pm_base: float, pm_max: float, threshold: float,
               stall_generations: int, factor: float = 1.5) -> tuple[float, int]:
    """The paper's adaptive mutation rate; returns the new ``(pm, stall)``.

    ``stall`` counts consecutive generations with fitness variance below ``threshold``; when it
    reaches ``stall_generations``, ``pm`` is multiplied by ``factor`` (capped at ``pm_max``)
    and the count restarts. A variance at or above the threshold resets ``pm`` to ``pm_base``.
    """
    if not variance < threshold:
        return pm_base, 0
    stall += 1
    if stall >= stall_generations:
        return min(pm * factor, pm_max), 0
    return pm, stall



def adapt_rate_with(opts: dict, pm: float, variance: float, stall: int) -> tuple[float, int]:
    """:func:`adapt_rate` with its settings read from a run's options (``pm``, ``pm_max``,
    ``variance_threshold``, ``stall_generations``, ``pm_factor``), as the GA and the memetic GA use it."""
    return adapt_rate(pm, variance, stall, pm_base=opts["pm"], pm_max=opts["pm_max"], threshold=opts["variance_threshold"],
                      stall_generations=opts["stall_generations"], factor=opts["pm_factor"])


# -- the run --------------------------------------------------------------------------------------
def fit(ind) -> float:
    """An individual's (single) fitness value."""
    return ind.fitness.values[0]


def clone(cls, ind):
    """A copy with its fitness and feasibility (cheaper than DEAP's deepcopy clone)."""
    c = cls(ind)
    if ind.fitness.valid:
        c.fitness.values = ind.fitness.values
    c.feasible = getattr(ind, "feasible", False)
    return c


def check_options(opts: dict, budget: int) -> dict:
    m = "ga"
    opts["population"] = base.check_positive_int(m, "population", opts["population"], 2)
    if not isinstance(opts["exact_budget"], bool):
        raise ValueError(f"ga: option 'exact_budget' must be True or False, got {opts['exact_budget']!r}")
    if opts["exact_budget"] and opts["generations"] is not None:
        raise ValueError(f"ga: give either 'generations' ({opts['generations']}) or exact_budget=True, not both")
    if opts["population"] > budget:
        raise ValueError(f"ga: the budget {budget} is smaller than one population of {opts['population']}")
    if opts["exact_budget"]:
        pass  # generations follow from the budget as the run goes
    elif opts["generations"] is None:
        opts["generations"] = budget // opts["population"]
    if not opts["exact_budget"]:
        opts["generations"] = base.check_positive_int(m, "generations", opts["generations"])
    if not opts["exact_budget"] and opts["population"] * opts["generations"] > budget:
        raise ValueError(f"ga: population x generations = {opts['population'] * opts['generations']} exceeds the "
                         f"budget {budget}")
    opts["elite"] = base.check_positive_int(m, "elite", opts["elite"], 0)
    if opts["elite"] >= opts["population"]:
        raise ValueError(f"ga: option 'elite' must be below the population {opts['population']}, got {opts['elite']}")
    for k in ("selection_rate", "roulette_share", "pc", "cx_uniform_share", "cx_indpb", "pm", "pm_max"):
        opts[k] = base.check_probability(m, k, opts[k])
    if opts["pm_max"] < opts["pm"]:
        raise ValueError(f"ga: pm_max ({opts['pm_max']}) must be >= pm ({opts['pm']})")
    if opts["pm_factor"] < 1 or opts["b"] <= 0 or opts["variance_threshold"] < 0:
        raise ValueError("ga: options need pm_factor >= 1, b > 0 and variance_threshold >= 0, got "
                         f"{opts['pm_factor']}, {opts['b']}, {opts['variance_threshold']}")
    opts["stall_generations"] = base.check_positive_int(m, "stall_generations", opts["stall_generations"])
    opts["chunks"] = base.check_positive_int(m, "chunks", opts["chunks"])
    return opts


@base.register("ga")
def run_ga(problem, *, budget: int, rng=None, callback=None, **options):
    """Run the paper's GA (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = check_options(base.resolve_options("ga", DEFAULTS, options), budget)
    gen, rnd = base.generators(rng)
    xl, xu, integ = base.bounds(problem)
    N, G, E = opts["population"], opts["generations"], opts["elite"]
    Individual = individual_class()

    tb = deap_base.Toolbox()
    tb.register("map", opts["map"] or map)
    tb.register("select", sel_hybrid, rng=gen, elite=E, rate=opts["selection_rate"],
                roulette_share=opts["roulette_share"])
    tb.register("mate", cx_hybrid, rnd=rnd, uniform_share=opts["cx_uniform_share"], indpb=opts["cx_indpb"])
    tb.register("mutate", mut_nonuniform_reset, rng=gen, xl=xl, xu=xu, integrality=integ, b=opts["b"])
    tb.register("clone", clone, Individual)

    def evaluate(inds):
        if inds:
            ev = base.evaluate_population(problem, np.array(inds, float), opts["map"] and tb.map, opts["chunks"])
            for ind, f, ok in zip(inds, ev.fitness, ev.feasible):
                ind.fitness.values = (float(f),)
                ind.feasible = bool(ok)
        return len(inds)

    pop = [Individual(row) for row in base.uniform_population(problem, N, gen).tolist()]
    nfev = evaluate(pop)
    hist = base.History()
    pm, stall = opts["pm"], 0
    best = tb.clone(max(pop, key=fit))
    exact = opts["exact_budget"]
    # exact budget: generations until it is spent (at most one per evaluation, so that a run
    # whose variation changes nothing still ends)
    n_gen = budget if exact else G
    status, message, t = base.STATUS_SUCCESS, f"completed {G} generations", 0
    for t in range(n_gen):
        if t > 0:
            chosen = tb.select(pop, N)
            pop = [tb.clone(ind) for ind in chosen]  # elite first, unchanged
            children = pop[E:]
            for i in range(0, len(children) - 1, 2):
                if rnd.random() < opts["pc"]:
                    tb.mate(children[i], children[i + 1])
            for c in children:
                if exact:
                    tb.mutate(c, t=nfev, T=budget, pm=pm)
                else:
                    tb.mutate(c, t=t, T=G, pm=pm)
            changed = [c for c in children if not c.fitness.valid]
            if exact and len(changed) > budget - nfev:  # the last generation: what fits
                changed = changed[:budget - nfev]
            nfev += evaluate(changed)
            if exact:
                pop = [ind for ind in pop if ind.fitness.valid]
            cand = max(pop, key=fit)
            if fit(cand) > fit(best):
                best = tb.clone(cand)
        f = np.array([fit(ind) for ind in pop])
        ok = np.array([ind.feasible for ind in pop])
        # diversity is measured among the feasible designs: the penalty of infeasible ones
        # (-1 - violation) would otherwise dominate the variance and the rule would never fire
        var = float(f[ok].var()) if ok.sum() >= 2 else float(f.var())
        hist.record(t, nfev, fit(best), f.mean(), pm=pm, variance=var, feasible_share=float(ok.mean()),
                    mean_feasible=float(f[ok].mean()) if ok.any() else float("nan"))
        pm, stall = adapt_rate_with(opts, pm, var, stall)
        if callback is not None and callback(hist):
            status, message = base.STATUS_STOPPED, f"stopped by the callback after generation {t}"
            break
        if exact and nfev >= budget:
            message = f"spent the budget of {budget} evaluations in {t + 1} generations"
            break
    else:
        if exact:
            message = f"stopped after {n_gen} generations with {nfev} of {budget} evaluations (variation changed too few designs)"
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "ga", base.seed_of(rng), np.array(best, float), hist, nfev=nfev, njev=0, nit=t + 1,
                            wall=clock.elapsed, status=status, message=message, options=used)
