"""NSGA-II (Deb et al. 2002) in DEAP over the problem's raw objectives, with constraint handling.

Pseudocode (population ``N``, ``G = budget // N`` generations counting the initial one;
DEAP's ``examples/ga/nsga2.py``)::

    P <- N uniform random designs; evaluate; P <- selNSGA2(P, N)      # ranks, crowding
    for t = 1 .. G-1:
        Q <- clone(selTournamentDCD(P, N))      # dominance, then crowding distance
        for each consecutive pair in Q: with prob. pc, SBX on the continuous genes and a
            uniform swap of the categorical genes
        each child: polynomial mutation of continuous genes, reset of categorical genes,
            each gene with probability pm (default 1 / n_var)
        evaluate Q (one batched call); P <- selNSGA2(P + Q, N)

Choices:

* **Objectives and senses.** ``Evaluation.objectives`` with ``problem.objective_senses``
  (+1 maximise, -1 minimise; all minimised if the problem has none). On the mixing arm:
  mass minimised, stiffness, strength margin and efficiency maximised.
* **Constraints: constrained domination** (Deb 2000; Deb et al. 2002, section VI). Before
  every ``selNSGA2`` the objective vectors, oriented so that larger is better, are kept for
  feasible designs, and an infeasible design gets ``L_k - 1 - violation`` in every objective
  ``k``, where ``L_k`` is the worst feasible value in the pool (0 when none is feasible). So
  a feasible design dominates every infeasible one, and of two infeasible designs the one
  with the lower total violation dominates: exactly the constrained-domination rule, inside
  DEAP's unmodified ``selNSGA2`` and ``selTournamentDCD``.
* **Variation.** ``cxSimulatedBinaryBounded`` (SBX, ``eta_c`` 20) and
  ``mutPolynomialBounded`` (``eta_m`` 20) on the continuous genes (Deb & Agrawal 1995;
  Deb & Goyal 1996), mating probability ``pc`` 0.9; categorical genes swap with probability
  0.5 when a pair mates and reset uniformly with probability ``pm``.
* **Sorting.** ``selNSGA2(nd="log")`` (Fortin, Grenier & Parizeau 2013, the same fronts
  as Deb's fast non-dominated sort in less time) from two objectives; the standard sort for
  one objective, where DEAP's log-time sort fails.
* **Result.** ``extra["front_X"]`` / ``extra["front_objectives"]``: the feasible
  non-dominated designs of the final population (duplicates removed), with their raw
  objectives. ``extra["hypervolume"]``: its hypervolume (``moocore.hypervolume``, the
  implementation DEAP 1.4 itself calls) against a FIXED reference point, so runs compare:
  on a problem with ``normalisation.scores`` (the mixing arm: scores in [0, 1] over the
  design-space sample, larger better) in the space of ``1 - score`` with reference 1.1 per
  objective; otherwise in the raw objectives turned to minimisation, with the reference
  ``hv_reference`` (option) or ``problem.hv_reference``. The record's ``x`` is the front
  member with the highest penalised fitness (the population's best if none is feasible).
  ``history.extra["hypervolume"]`` follows the front per generation.

References: Deb, Pratap, Agarwal & Meyarivan, "A fast and elitist multiobjective genetic
algorithm: NSGA-II", IEEE Trans. Evol. Comput. 6(2) (2002); Deb, "An efficient constraint
handling method for genetic algorithms", CMAME 186 (2000); Zitzler & Thiele (1999) for the
hypervolume; Fonseca, Paquete & Lopez-Ibanez (2006) for its algorithm.
"""

from __future__ import annotations

import numpy as np
from deap import base as deap_base
from deap import creator, tools

from . import base

DEFAULTS = dict(population=100, generations=None, pc=0.9, eta_c=20.0, eta_m=20.0, pm=None, hv_reference=None,
                map=None, chunks=1)

#: the reference point per objective in the space of 1 - normalised score
NORMALISED_REFERENCE = 1.1


def individual_class(n_obj: int):
    """DEAP's ``creator`` classes for ``n_obj`` objectives, created on first use."""
    fit, ind = f"MixoptFitnessMulti{n_obj}", f"MixoptMOIndividual{n_obj}"
    if not hasattr(creator, fit):
        creator.create(fit, deap_base.Fitness, weights=(1.0,) * n_obj)
    if not hasattr(creator, ind):
        creator.create(ind, list, fitness=getattr(creator, fit))
    return getattr(creator, ind)


def senses_of(problem, n_obj: int) -> np.ndarray:
    s = getattr(problem, "objective_senses", None)
    s = np.full(n_obj, -1.0) if s is None else np.asarray(s, float)
    if s.shape != (n_obj,) or not np.all(np.isin(s, (-1.0, 1.0))):
        raise ValueError(f"nsga2: objective_senses must be {n_obj} values of +1/-1, got {s!r}")
    return s


def constrained_values(oriented: np.ndarray, feasible: np.ndarray, violation: np.ndarray) -> np.ndarray:
    """Objective vectors (larger better) under which Pareto dominance = constrained dominance."""
    out = np.array(oriented, float)
    if (~feasible).any():
        worst = out[feasible].min(axis=0) if feasible.any() else np.zeros(out.shape[1])
        out[~feasible] = worst - 1.0 - violation[~feasible, None]
    return out


def hypervolume(points_min: np.ndarray, reference) -> float:
    """Hypervolume of minimised ``points_min`` dominated up to ``reference`` (moocore)."""
    import moocore

    pts = np.asarray(points_min, float)
    ref = np.asarray(reference, float)
    pts = pts[np.all(pts < ref, axis=1)] if len(pts) else pts
    return float(moocore.hypervolume(pts, ref=ref)) if len(pts) else 0.0


def nondominated(values: np.ndarray) -> np.ndarray:
    """Indices of the rows not dominated by any other (larger better)."""
    v = np.asarray(values, float)
    ge = np.all(v[:, None, :] >= v[None, :, :], axis=2)
    gt = np.any(v[:, None, :] > v[None, :, :], axis=2)
    dominated = np.any(ge & gt, axis=0)
    return np.flatnonzero(~dominated)


def _hv_space(problem, opts, senses):
    """A function mapping raw objectives to the minimised space of the hypervolume, and its reference."""
    norm = getattr(problem, "normalisation", None)
    if opts["hv_reference"] is None and norm is not None and hasattr(norm, "scores"):
        n = len(senses)
        return (lambda O: 1.0 - norm.scores(O)), np.full(n, NORMALISED_REFERENCE), "1 - normalised score"
    ref = opts["hv_reference"] if opts["hv_reference"] is not None else getattr(problem, "hv_reference", None)
    if ref is None:
        return None, None, "not computed: no normalisation and no hv_reference"
    ref = np.asarray(ref, float)
    if ref.shape != senses.shape:
        raise ValueError(f"nsga2: hv_reference must hold {len(senses)} values, got {opts['hv_reference']!r}")
    return (lambda O: -senses * O), ref, "raw objectives, minimised"


@base.register("nsga2")
def run_nsga2(problem, *, budget: int, rng=None, callback=None, **options):
    """Run NSGA-II (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = base.resolve_options("nsga2", DEFAULTS, options)
    N = opts["population"] = base.check_positive_int("nsga2", "population", opts["population"], 4)
    if N % 4:
        raise ValueError(f"nsga2: option 'population' must be a multiple of 4 (selTournamentDCD), got {N}")
    if opts["generations"] is None:
        opts["generations"] = budget // N
    G = opts["generations"] = base.check_positive_int("nsga2", "generations", opts["generations"])
    if N * G > budget:
        raise ValueError(f"nsga2: population x generations = {N * G} exceeds the budget {budget}")
    xl, xu, integ = base.bounds(problem)
    if opts["pm"] is None:
        opts["pm"] = 1.0 / len(xl)
    for k in ("pc", "pm"):
        opts[k] = base.check_probability("nsga2", k, opts[k])
    opts["chunks"] = base.check_positive_int("nsga2", "chunks", opts["chunks"])
    gen, rnd = base.generators(rng)
    cont = np.flatnonzero(~integ)
    cat = np.flatnonzero(integ)
    lo, hi = xl[cont].tolist(), xu[cont].tolist()

    n_obj = len(problem.objective_names)
    senses = senses_of(problem, n_obj)
    to_hv, hv_ref, hv_space = _hv_space(problem, opts, senses)
    Individual = individual_class(n_obj)
    sbx = base.with_random(tools.cxSimulatedBinaryBounded, rnd)
    poly = base.with_random(tools.mutPolynomialBounded, rnd)
    tb = deap_base.Toolbox()
    tb.register("map", opts["map"] or map)
    # the log-time sort (Fortin et al. 2013) is ~5x faster from 2 objectives; DEAP's version
    # fails for a single objective, which gets the standard sort
    tb.register("select", tools.selNSGA2, nd="log" if n_obj >= 2 else "standard")
    tb.register("select_parents", base.with_random(tools.selTournamentDCD, rnd))

    def evaluate(inds):
        ev = base.evaluate_population(problem, np.array(inds, float), opts["map"] and tb.map, opts["chunks"])
        for i, ind in enumerate(inds):
            ind.objectives = np.asarray(ev.objectives[i], float)
            ind.feasible, ind.violation = bool(ev.feasible[i]), float(ev.violation[i])
            ind.penalised = float(ev.fitness[i])
        return len(inds)

    def assign(pool):
        vals = constrained_values(np.array([senses * ind.objectives for ind in pool]),
                                  np.array([ind.feasible for ind in pool]), np.array([ind.violation for ind in pool]))
        for ind, v in zip(pool, vals):
            ind.fitness.values = tuple(float(a) for a in v)

    def clone(ind):
        c = Individual(ind)
        c.fitness.values = ind.fitness.values
        c.objectives, c.feasible, c.violation, c.penalised = ind.objectives, ind.feasible, ind.violation, ind.penalised
        return c

    def vary(a, b):
        if rnd.random() < opts["pc"]:
            ca_, cb_ = [a[i] for i in cont], [b[i] for i in cont]
            if len(cont):
                sbx(ca_, cb_, opts["eta_c"], lo, hi)
            for k, i in enumerate(cont):
                a[i], b[i] = ca_[k], cb_[k]
            for i in cat:
                if rnd.random() < 0.5:
                    a[i], b[i] = b[i], a[i]
        for c in (a, b):
            if len(cont):
                sub = [c[i] for i in cont]
                poly(sub, opts["eta_m"], lo, hi, opts["pm"])
                for k, i in enumerate(cont):
                    c[i] = min(max(sub[k], xl[i]), xu[i])
            for i in cat:
                if rnd.random() < opts["pm"]:
                    c[i] = float(rnd.randint(int(xl[i]), int(xu[i])))

    def front_of(pool):
        feas = [ind for ind in pool if ind.feasible]
        if not feas:
            return []
        idx = nondominated(np.array([senses * ind.objectives for ind in feas]))
        seen, front = set(), []
        for i in idx:
            key = tuple(feas[i])
            if key not in seen:
                seen.add(key)
                front.append(feas[i])
        return front

    def front_hv(front):
        if to_hv is None or not front:
            return 0.0 if to_hv is not None else float("nan")
        return hypervolume(to_hv(np.array([ind.objectives for ind in front])), hv_ref)

    pop = [Individual(row) for row in base.uniform_population(problem, N, gen).tolist()]
    nfev = evaluate(pop)
    assign(pop)
    pop = tb.select(pop, N)
    hist = base.History()
    best_pen = -np.inf
    status, message, t = base.STATUS_SUCCESS, f"completed {G} generations", 0
    for t in range(G):
        if t > 0:
            offspring = [clone(ind) for ind in tb.select_parents(pop, N)]
            for a, b in zip(offspring[::2], offspring[1::2]):
                vary(a, b)
            nfev += evaluate(offspring)
            pool = pop + offspring
            assign(pool)
            pop = tb.select(pool, N)
        pen = np.array([ind.penalised for ind in pop])
        best_pen = max(best_pen, pen.max())
        front = front_of(pop)
        hist.record(t, nfev, best_pen, pen.mean(), hypervolume=front_hv(front), front_size=len(front))
        if callback is not None and callback(hist):
            status, message = base.STATUS_STOPPED, f"stopped by the callback after generation {t}"
            break

    front = front_of(pop)
    chosen = max(front or pop, key=lambda ind: ind.penalised)
    hv = front_hv(front)
    extra = {"front_X": [[float(v) for v in ind] for ind in front],
             "front_objectives": [[float(v) for v in ind.objectives] for ind in front],
             "front_size": len(front), "hypervolume": hv,
             "hv_reference": None if hv_ref is None else [float(v) for v in hv_ref], "hv_space": hv_space,
             "objective_senses": [int(s) for s in senses]}
    if not front:
        message += "; no feasible design in the final population (front empty)"
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "nsga2", base.seed_of(rng), np.array(chosen, float), hist, nfev=nfev, njev=0, nit=t + 1,
                            wall=clock.elapsed, status=status, message=message, options=used, extra=extra)
