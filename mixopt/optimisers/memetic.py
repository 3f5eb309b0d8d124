"""The paper's GA with Lamarckian gradient polishing (a memetic algorithm).

Pseudocode (the GA of :mod:`~mixopt.optimisers.ga`, its operators and paper settings, plus
the polishing step)::

    P <- N uniform random designs; evaluate P                               # generation 0
    for t = 1 .. G-1 while the budget can pay a generation:
        (selection, crossover, mutation, evaluation and rate adaptation as the GA)
        if t % polish_every == 0:
            for the best design d of each of the polish_elites best material assignments in P:
                z <- IPOPT(max F(z; p(materials of d))), at most polish_iter iterations,
                     from d's continuous genes (ipopt-enum's parametric solver, KS smooth)
                evaluate z exactly (counted); if it is feasible and fitter than d,
                write z back into d's genes and fitness (Lamarckian)

* **Counting.** Every GA evaluation, every model evaluation and gradient evaluation of a
  polishing solve and every exact re-evaluation is paid from one
  :class:`~mixopt.optimisers.gradient_model.Ledger` (``cost_ratio`` as in ``ipopt-enum``). A
  generation starts only if the ledger can pay all its children; polishing solves are cut
  by the ledger as in ``ipopt-enum``. ``G = budget // N`` as in the GA: polishing spends
  part of the budget, so the run can end before generation ``G - 1`` (the mutation schedule
  still uses ``G``).
* **One elite per assignment.** The designs polished are the best of the ``polish_elites``
  best material assignments present, not the best designs overall: the best designs often
  share one assignment, and a good assignment with poorly tuned geometry (the case gradient
  polishing helps most) would never be polished. A design a solve has already converged on
  (IPOPT's Solve_Succeeded) is passed over for the next assignment.
* **The GA keeps its share.** The polishing solves together spend at most ``polish_share``
  (a third) of the budget: each solve gets a ledger of what is left of that share, and its
  spending is paid from the run's. With gradient evaluations at about 80-150
  evaluation-equivalents, uncapped polishing took 11,000 of 15,000 and left the GA 3,870.
* **Write-back only when better** (exact model, feasible): the KS-smoothed optimum of a
  short solve can be slightly worse in the exact model, and a Lamarckian step should not
  undo the GA's work.

References: Moscato, "On evolution, search, optimization, genetic algorithms and martial
arts" (1989); Krasnogor & Smith, "A tutorial for competent memetic algorithms", IEEE TEC 9
(2005); and those of :mod:`~mixopt.optimisers.ga`.
"""

from __future__ import annotations

import numpy as np
from deap import base as deap_base

from . import base, ga
from .ga import adapt_rate_with, clone, cx_hybrid, fit, individual_class, mut_nonuniform_reset, sel_hybrid
from .gradient_model import Ledger, continuous_bounds
from .ipopt_enum import check_common, solve

DEFAULTS = {**ga.DEFAULTS, "polish_every": 10, "polish_elites": 2, "polish_iter": 10, "smooth": 100.0,
            "tol": 1e-8, "constraint_margin": 1e-6, "cost_ratio": None, "polish_share": 1 / 3}


def _check(problem, opts: dict, budget: int) -> dict:
    # the GA's checks on the GA's options, then the polishing ones
    ga_opts = ga.check_options({k: opts[k] for k in ga.DEFAULTS}, budget)
    opts.update(ga_opts)
    opts["max_iter"] = opts["polish_iter"]
    check_common("memetic", problem, opts)
    del opts["max_iter"]
    opts["polish_every"] = base.check_positive_int("memetic", "polish_every", opts["polish_every"])
    opts["polish_elites"] = base.check_positive_int("memetic", "polish_elites", opts["polish_elites"], 0)
    opts["polish_iter"] = base.check_positive_int("memetic", "polish_iter", opts["polish_iter"])
    share = opts["polish_share"]
    if isinstance(share, bool) or not isinstance(share, (int, float)) or not 0 < share <= 1:
        raise ValueError(f"memetic: option 'polish_share' must be a number in (0, 1], got {share!r}")
    opts["polish_share"] = float(share)
    return opts


@base.register("memetic")
def run_memetic(problem, *, budget: int, rng=None, callback=None, **options):
    """Run the memetic GA (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = _check(problem, base.resolve_options("memetic", DEFAULTS, options), budget)
    gen, rnd = base.generators(rng)
    xl, xu, integ = base.bounds(problem)
    lo, hi = continuous_bounds(problem)
    N, G, E = opts["population"], opts["generations"], opts["elite"]
    Individual = individual_class()
    ledger = Ledger(budget, opts["cost_ratio"], getattr(problem, "deadline", None))

    tb = deap_base.Toolbox()
    tb.register("map", opts["map"] or map)
    tb.register("select", sel_hybrid, rng=gen, elite=E, rate=opts["selection_rate"],
                roulette_share=opts["roulette_share"])
    tb.register("mate", cx_hybrid, rnd=rnd, uniform_share=opts["cx_uniform_share"], indpb=opts["cx_indpb"])
    tb.register("mutate", mut_nonuniform_reset, rng=gen, T=G, xl=xl, xu=xu, integrality=integ, b=opts["b"])
    tb.register("clone", clone, Individual)

    def evaluate(inds):
        if inds:
            ledger.take(n_f=len(inds))
            ev = base.evaluate_population(problem, np.array(inds, float), opts["map"] and tb.map, opts["chunks"])
            for ind, f, ok in zip(inds, ev.fitness, ev.feasible):
                ind.fitness.values = (float(f),)
                ind.feasible = bool(ok)

    polish_log, converged = [], set()
    polish_cap = opts["polish_share"] * budget  # evaluation-equivalents the polishing may spend in all
    spent = [0.0]

    def polish_ledger() -> Ledger:
        """The next solve's ledger: what the run has left, and at most what the polishing has
        left of its share (with ``cost_ratio`` None the share is not applied: there is no one
        currency to cap)."""
        if ledger.ratio is None:
            return ledger
        left = min(polish_cap - spent[0], budget - float(ledger.equivalents or 0.0))
        return Ledger(max(int(np.floor(left + 1e-9)), 0), ledger.ratio, ledger.deadline)

    def polish(pop, t):
        seen, done = set(), 0
        for ind in sorted(pop, key=fit, reverse=True):
            if done >= opts["polish_elites"]:
                break
            key = tuple(np.asarray(ind, float)[integ])  # one per material assignment: polish several
            if key in seen:
                continue
            seen.add(key)
            if tuple(ind) in converged:  # a local optimum already: polish the next assignment instead
                continue
            done += 1
            genes = np.asarray(ind, float)
            z0 = (genes[~integ] - lo) / np.where(hi > lo, hi - lo, 1.0)
            sub = polish_ledger()
            if not sub.affords(2, 1):  # the polishing's share (or the run's budget) is spent
                return
            r = solve(problem, genes[integ], z0, smooth=opts["smooth"], max_iter=opts["polish_iter"], tol=opts["tol"],
                      margin=opts["constraint_margin"], ledger=sub)
            if sub is not ledger:  # the solve's spending, paid from the run's ledger
                ledger.nfev += sub.nfev
                ledger.njev += sub.njev
                spent[0] += float(sub.equivalents or 0.0)
            if r is None:
                return
            better = r["feasible"] and r["fitness"] > fit(ind)
            polish_log.append({"generation": t, "before": fit(ind), "after": r["fitness"], "accepted": better,
                               "nfev": r["nfev"], "njev": r["njev"], "return_status": r["return_status"]})
            if better:
                ind[:] = [float(v) for v in r["x"]]
                ind.fitness.values = (r["fitness"],)
                ind.feasible = True
            if r["status"] == base.STATUS_SUCCESS:
                converged.add(tuple(ind))

    pop = [Individual(row) for row in base.uniform_population(problem, N, gen).tolist()]
    evaluate(pop)
    hist = base.History()
    pm, stall = opts["pm"], 0
    best = tb.clone(max(pop, key=fit))
    status, message, t, last = base.STATUS_SUCCESS, f"completed {G} generations", 0, 0
    for t in range(G):
        if t > 0:
            if not ledger.affords(N - E):
                message = f"budget exhausted after generation {last} of {G}"
                break
            chosen = tb.select(pop, N)
            pop = [tb.clone(ind) for ind in chosen]
            children = pop[E:]
            for i in range(0, len(children) - 1, 2):
                if rnd.random() < opts["pc"]:
                    tb.mate(children[i], children[i + 1])
            for c in children:
                tb.mutate(c, t=t, pm=pm)
            evaluate([c for c in children if not c.fitness.valid])
            if opts["polish_elites"] and t % opts["polish_every"] == 0:
                polish(pop, t)
            cand = max(pop, key=fit)
            if fit(cand) > fit(best):
                best = tb.clone(cand)
        last = t
        f = np.array([fit(ind) for ind in pop])
        ok = np.array([ind.feasible for ind in pop])
        var = float(f[ok].var()) if ok.sum() >= 2 else float(f.var())
        hist.record(t, ledger.nfev, fit(best), f.mean(), njev=ledger.njev, wall_s=clock.elapsed,
                    equivalents=np.nan if ledger.equivalents is None else ledger.equivalents, pm=pm, variance=var)
        pm, stall = adapt_rate_with(opts, pm, var, stall)
        if callback is not None and callback(hist):
            status, message = base.STATUS_STOPPED, f"stopped by the callback after generation {t}"
            break
    accepted = sum(p["accepted"] for p in polish_log)
    message += f"; {len(polish_log)} polishing solves, {accepted} written back"
    extra = {"polishing": polish_log, "cost_ratio": ledger.ratio, "evaluation_equivalents": ledger.equivalents,
             "polishing_equivalents": spent[0],
             "materials": [float(v) for v in np.asarray(best, float)[integ]]}
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "memetic", base.seed_of(rng), np.array(best, float), hist, nfev=ledger.nfev,
                            njev=ledger.njev, nit=last + 1, wall=clock.elapsed, status=status, message=message,
                            options=used, extra=extra)
