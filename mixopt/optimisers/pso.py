"""A standard particle swarm optimiser, vectorised over the swarm in numpy.

Velocity and position of particle ``i`` (Kennedy & Eberhart 1995, with the constriction
coefficients of Clerc & Kennedy 2002 written in inertia form)::

    v_i <- w v_i + c1 r1 (p_i - x_i) + c2 r2 (g - x_i),   w = 0.7298, c1 = c2 = 1.49618
    x_i <- x_i + v_i

``r1, r2 ~ U(0, 1)`` drawn per particle and per dimension, ``p_i`` the particle's best
position, ``g`` the swarm's best (global-best, fully connected topology).

Choices (each an option):

* **Swarm and budget.** ``swarm`` 100 particles, ``iterations = budget // swarm`` counting
  the initial swarm (15,000 = 100 x 150, the GA's budget), every particle evaluated once per
  iteration, the whole swarm in one ``problem.evaluate`` call.
* **Initialisation.** Positions uniform in the bounds; velocities uniform in
  ``[-vmax, vmax]``.
* **Bounds.** Velocities are clamped to ``vmax = vmax_fraction * (xu - xl)`` per dimension
  (``vmax_fraction`` 0.2); a position that leaves the box is clamped to the bound it crossed
  and that velocity component is set to zero ("absorbing walls", Robinson & Rahmat-Samii
  2004).
* **Categorical genes.** A material gene flies in the continuous interval
  ``[xl - 0.5, xu + 0.5]`` (a hair inside) and is evaluated at its rounded value, so each
  category owns an interval of equal width; the reported best design is the rounded one.
  Rounding is the usual treatment of integer variables in PSO (Laskari, Parsopoulos &
  Vrahatis 2002).
* **Constraints** enter through the problem's penalised fitness, so ``p_i`` and ``g`` follow
  Deb's feasibility rule.

Why not a library: of the PSO packages on PyPI, ``pyswarms`` (the most downloaded) has had no
release since January 2021 and draws from numpy's global random state; ``pymoo``'s PSO is an
adaptive variant (Zhan et al. 2009), not the standard constriction PSO the comparison needs,
and pymoo is no dependency of the project. The update above is a dozen lines of numpy,
tested here.

References: Kennedy & Eberhart, "Particle swarm optimization", Proc. ICNN (1995); Clerc &
Kennedy, "The particle swarm - explosion, stability, and convergence in a multidimensional
complex space", IEEE Trans. Evol. Comput. 6(1) (2002); Bratton & Kennedy, "Defining a
standard for particle swarm optimization", IEEE SIS (2007).
"""

from __future__ import annotations

import numpy as np

from . import base

DEFAULTS = dict(swarm=100, iterations=None, w=0.7298, c1=1.49618, c2=1.49618, vmax_fraction=0.2, map=None,
                chunks=1)

_EDGE = 0.5 - 1e-9  # half-width of a category's interval, a hair inside


def flight_bounds(xl, xu, integrality) -> tuple[np.ndarray, np.ndarray]:
    """The box particles fly in: the problem's, widened by half a category for integer genes."""
    lo, hi = np.array(xl, float), np.array(xu, float)
    integ = np.asarray(integrality, bool)
    lo[integ] -= _EDGE
    hi[integ] += _EDGE
    return lo, hi


def pso_step(x, v, pbest, gbest, rng: np.random.Generator, *, lo, hi, vmax, w, c1, c2):
    """One velocity and position update of the whole swarm ``(n, d)``; returns new ``(x, v)``."""
    r1 = rng.random(x.shape)
    r2 = rng.random(x.shape)
    v = np.clip(w * v + c1 * r1 * (pbest - x) + c2 * r2 * (gbest - x), -vmax, vmax)
    x = x + v
    out = (x < lo) | (x > hi)
    return np.clip(x, lo, hi), np.where(out, 0.0, v)


@base.register("pso")
def run_pso(problem, *, budget: int, rng=None, callback=None, **options):
    """Run the standard PSO (see the module docstring); options: ``DEFAULTS``."""
    clock = base.Stopwatch()
    opts = base.resolve_options("pso", DEFAULTS, options)
    n = opts["swarm"] = base.check_positive_int("pso", "swarm", opts["swarm"], 2)
    if opts["iterations"] is None:
        opts["iterations"] = budget // n
    T = opts["iterations"] = base.check_positive_int("pso", "iterations", opts["iterations"])
    if n * T > budget:
        raise ValueError(f"pso: swarm x iterations = {n * T} exceeds the budget {budget}")
    if not 0 < opts["vmax_fraction"] <= 1:
        raise ValueError(f"pso: option 'vmax_fraction' must be in (0, 1], got {opts['vmax_fraction']!r}")
    opts["chunks"] = base.check_positive_int("pso", "chunks", opts["chunks"])
    gen, _ = base.generators(rng)
    xl, xu, integ = base.bounds(problem)
    lo, hi = flight_bounds(xl, xu, integ)
    vmax = opts["vmax_fraction"] * (hi - lo)
    coef = dict(lo=lo, hi=hi, vmax=vmax, w=opts["w"], c1=opts["c1"], c2=opts["c2"])

    def evaluate(x):
        return base.evaluate_population(problem, base.repair(problem, x), opts["map"], opts["chunks"]).fitness

    x = lo + gen.random((n, len(lo))) * (hi - lo)
    v = gen.uniform(-vmax, vmax, size=x.shape)
    f = evaluate(x)
    nfev = n
    pbest, pfit = x.copy(), f.copy()
    hist = base.History()
    status, message, t = base.STATUS_SUCCESS, f"completed {T} iterations", 0
    for t in range(T):
        if t > 0:
            x, v = pso_step(x, v, pbest, pbest[np.argmax(pfit)], gen, **coef)
            f = evaluate(x)
            nfev += n
            better = f > pfit
            pbest[better], pfit[better] = x[better], f[better]
        hist.record(t, nfev, pfit.max(), f.mean(), speed=float(np.mean(np.abs(v) / np.where(vmax > 0, vmax, 1))))
        if callback is not None and callback(hist):
            status, message = base.STATUS_STOPPED, f"stopped by the callback after iteration {t}"
            break
    used = {**base.jsonable_options(opts), "budget": budget}
    return base.best_record(problem, "pso", base.seed_of(rng), base.repair(problem, pbest[np.argmax(pfit)]), hist,
                            nfev=nfev, njev=0, nit=t + 1, wall=clock.elapsed, status=status, message=message, options=used)
