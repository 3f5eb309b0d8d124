"""NLopt's algorithms: ``nlopt:ISRES``, ``nlopt:COBYLA``, ``nlopt:MMA``, ``nlopt:SLSQP`` (Johnson,
"The NLopt nonlinear-optimization package"; Runarsson & Yao, "Stochastic ranking for
constrained evolutionary optimization", IEEE TEVC 4(3), 2000; Powell, "A direct search
optimization method that models the objective and constraint functions by linear
interpolation", 1994; Svanberg, "A class of globally convergent optimization methods based on
conservative convex separable approximations", SIAM J. Optim. 12, 2002; Kraft, "A software
package for sequential quadratic programming", DFVLR-FB 88-28, 1988).

**ISRES** (global, ``GN_ISRES``) searches the whole box, the material genes widened by half a
category each side and evaluated at the rounded value; NLopt's default population
``20 (n_var + 1)``, ``maxeval`` the budget. **COBYLA, MMA, SLSQP** (local: ``LN_COBYLA``,
``LD_MMA``, ``LD_SLSQP``) need fixed material genes, so a run does what ``ipopt-enum`` does:
every material assignment (the integer and categorical genes' values), most promising first
(``problem.evaluate``'s unpenalised ``fitness_raw`` at the first start, one counted
evaluation per assignment), a local solve over the continuous genes scaled to ``z = (x - xl) /
(xu - xl)`` in ``[0, 1]``; when every assignment is solved, again from new random starts, until
the budget is spent. Starts are uniform in the box from the run's generator
(``start="random"``) or, for the first round, ``problem.baseline_x`` (``start="baseline"``).
Every solve stops by NLopt's ``xtol_abs`` 1e-10 on ``z`` or ``ftol_rel`` 1e-12 (NLopt has
no default stopping criterion; option ``tolerances``), or by the budget.

**Gradients** (MMA, SLSQP; option ``gradients``):

* ``"model"`` (the default where the problem has ``casadi_model_parametric`` and
  ``material_parameters``, as the mixing arm and the catalogue test problems do): the
  problem's model functions ``F(z, p)``, ``g(z, p)`` and their exact Jacobian
  (:func:`~mixopt.optimisers.gradient_model.model_functions`, KS ``smooth`` 100 as
  ``ipopt-enum``), counted on a :class:`~mixopt.optimisers.gradient_model.Ledger` like the
  project's gradient methods: a model evaluation is one evaluation, a Jacobian ``cost_ratio``
  (None: the budget caps evaluations and Jacobians separately), the constraints imposed as
  ``g <= -constraint_margin``. The final point of each solve is re-evaluated exactly
  (``problem.evaluate``, counted, one slot held back per solve), and that is the design the
  record reports. Constraint handling ``"exact"``: a second implementation of the gradient
  family beside ``sqp`` and ``ipopt-enum``.
* ``"finite-differences"`` (the default on a problem without that model, e.g. the textbook
  problems): forward differences through the counter, one population of ``n + 1`` designs
  (the point and one step of 1e-7 in ``z`` per continuous gene, backwards at the upper
  bound) per gradient, on ``-fitness_raw`` and the constraints. Constraint handling
  ``"native"``; ``extra["gradients"]`` says which.

Constraints of ISRES and COBYLA (option ``constraints``): ``"penalty"`` (default) minimises
``-fitness``; ``"native"`` minimises ``-fitness_raw`` with the constraints as NLopt inequality
constraints (``add_inequality_mconstraint``, tolerance 0). MMA and SLSQP always impose them
(their ``constraints`` is ``"native"``, the only value they take: the constraints go to NLopt;
the record's handling is ``"exact"`` on the model, ``"native"`` on finite differences).

Seeding: ``nlopt.srand(seed)`` with the run's library seed before every run (NLopt's own
generator, process-wide in its C library; the Python and numpy global states are untouched).
"""

from __future__ import annotations

import itertools

import nlopt
import numpy as np

from ..base import Stopwatch, bounds, generators, register, resolve_options, seed_of
from ..gradient_model import Ledger, continuous_bounds, model_functions
from ..protocol import BudgetExhausted, preserved_global_rng
from . import Objective, constraint_option, finish, library_seed, widened_bounds

ALGORITHMS = {"ISRES": nlopt.GN_ISRES, "COBYLA": nlopt.LN_COBYLA, "MMA": nlopt.LD_MMA, "SLSQP": nlopt.LD_SLSQP}
GRADIENT = ("MMA", "SLSQP")
GRADIENTS = ("model", "finite-differences")
FD_STEP = 1e-7
DEFAULTS = dict(constraints=None, start="random", gradients=None, smooth=100.0, cost_ratio=None,
                constraint_margin=1e-6, tolerances={"xtol_abs": 1e-10, "ftol_rel": 1e-12}, step=None)


class Spent(Exception):
    """The ledger cannot pay the next model evaluation or Jacobian (or the wall budget is spent)."""


def assignments(problem) -> list[tuple[float, ...]]:
    """Every value of the integer and categorical genes, in lexicographic order."""
    xl, xu, integ = bounds(problem)
    return [tuple(float(v) for v in c) for c in
            itertools.product(*[range(int(a), int(b) + 1) for a, b in zip(xl[integ], xu[integ])])]


class Local:
    """The local solves' view of the problem: scaled continuous genes ``z`` for fixed materials ``a``.

    ``design(z, a)`` is the gene vector; ``point(z, a, grad)`` returns ``(f, g, df, dg)``, ``f``
    minimised and ``g <= 0`` feasible (``df``, ``dg`` None unless ``grad``), cached for the
    last point: from the counter (handling ``"penalty"``: ``-fitness`` and no constraints;
    ``"native"``: ``-fitness_raw`` and the constraints, finite differences for ``grad``) or
    from the model (``"exact"``, counted on ``ledger``; ``best_z`` is the best model point of
    the solve, feasible first). ``n_g`` is the length of ``g``: the problem's constraints for
    ``"native"``, the model's constraint rows for ``"exact"`` (``fn.size1_out(1)``; over the
    envelope of the default problem 27 rows for its 15 constraint names).
    """

    def __init__(self, problem, objective: Objective, handling: str, opts: dict):
        self.problem, self.objective, self.handling = problem, objective, handling
        self.lo, self.hi = continuous_bounds(problem)
        self.integ = np.asarray(problem.integrality, bool)
        self.margin = float(opts["constraint_margin"])
        self.ledger: Ledger | None = None
        # the length of g: the counter's constraints, or the model's rows (over the envelope one
        # per constraint and condition it depends on, not one per constraint name)
        self.n_g = 0 if handling == "penalty" else len(problem.constraint_names)
        if handling == "exact":
            self.fn, self.jac = model_functions(problem, float(opts["smooth"]))
            self.n_g = int(self.fn.size1_out(1))  # as CountedModel sizes it for sqp and ipopt-enum
            self.ledger = Ledger(problem.budget, opts["cost_ratio"], getattr(problem, "deadline", None))
        self._key: tuple | None = None
        self._val: tuple = ()
        self.best_z: np.ndarray | None = None
        self._best = (True, np.inf)

    def design(self, z, a) -> np.ndarray:
        x = np.empty(len(self.integ))
        x[~self.integ] = self.lo + np.clip(z, 0.0, 1.0) * (self.hi - self.lo)
        x[self.integ] = a
        return np.clip(x, self.problem.xl, self.problem.xu)

    def start(self, z0) -> None:
        """A new solve from ``z0``."""
        self.best_z, self._best = np.asarray(z0, float).copy(), (True, np.inf)

    def evaluate(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Exact ``(f, g)`` of designs through the counter."""
        if self.handling == "penalty":
            f = -self.objective.fitness(X)
            return f, np.zeros((len(f), 0))
        return self.objective.native(X)

    def point(self, z, a, grad: bool):
        z = np.asarray(z, float)
        key = (z.tobytes(), a)
        if key == self._key and (not grad or self._val[2] is not None):
            return self._val
        if self.handling == "exact":
            self._model_point(z, a, key, grad)
        else:
            h = np.where(z + FD_STEP <= 1.0, FD_STEP, -FD_STEP)
            Z = np.vstack([z, z + np.diag(h)]) if grad else z[None, :]
            f, g = self.evaluate(np.array([self.design(zi, a) for zi in Z]))
            self._val = (float(f[0]), g[0], (f[1:] - f[0]) / h if grad else None,
                         ((g[1:] - g[0]) / h[:, None]).T if grad else None)
        self._key = key
        return self._val

    def _model_point(self, z, a, key, grad: bool) -> None:
        assert self.ledger is not None
        p = self.problem.material_parameters(a)
        if key != self._key:
            if not self.ledger.take(n_f=1, reserve=1):
                raise Spent("the budget cannot pay the next model evaluation")
            F, g = self.fn(z, p)
            f, g = -float(F), np.asarray(g, float).ravel() + self.margin
            self._val = (f, g, None, None)
            score = (bool(np.any(g > 0)), float(np.maximum(g, 0).sum()) if np.any(g > 0) else f)
            if np.isfinite(f) and score < self._best:
                self._best, self.best_z = score, z.copy()
        if grad:
            if not self.ledger.take(n_j=1, reserve=1):
                raise Spent("the budget cannot pay the next Jacobian")
            dF, dg = self.jac(z, p)
            self._val = (*self._val[:2], -np.asarray(dF, float).ravel(), np.asarray(dg, float))


def _opt(algorithm: int, n: int, lo, hi, f, g, n_g: int, tolerances: dict):
    opt = nlopt.opt(algorithm, n)
    opt.set_lower_bounds(np.asarray(lo, float))
    opt.set_upper_bounds(np.asarray(hi, float))
    for k, v in tolerances.items():
        getattr(opt, f"set_{k}")(v)  # an unknown tolerance name raises AttributeError, recorded
    opt.set_min_objective(f)
    if g is not None and n_g:
        opt.add_inequality_mconstraint(g, np.zeros(n_g))
    return opt


def run_local(name: str, problem, local: Local, gen: np.random.Generator, opts: dict, state: dict) -> None:
    """Every assignment, most promising first, then again from new random starts, until the budget
    ends the run (by :class:`BudgetExhausted`, :class:`Spent` or :class:`StopRun`); ``state``
    counts the solves, rounds and failed solves."""
    n = len(local.lo)
    state.update(solves=0, rounds=0, failures=0)
    todo = assignments(problem)
    z0 = gen.random(n)
    if opts["start"] == "baseline":
        z0 = np.clip((np.asarray(problem.baseline_x, float)[~local.integ] - local.lo)
                     / np.where(local.hi > local.lo, local.hi - local.lo, 1.0), 0.0, 1.0)
    if len(todo) > 1 and (local.ledger is None or local.ledger.take(n_f=len(todo))):
        f0, _ = local.evaluate(np.array([local.design(z0, a) for a in todo]))  # one evaluation per assignment
        todo = [todo[i] for i in np.argsort(np.where(np.isfinite(f0), f0, np.inf), kind="stable")]
    state["order"] = [list(a) for a in todo]
    while True:
        for a in todo:
            if local.ledger is not None and not local.ledger.affords(2, 1):
                raise Spent("the budget cannot pay another solve")
            z_start = z0 if state["rounds"] == 0 else gen.random(n)

            def f(z, grad, a=a):
                val = local.point(z, a, grad.size > 0)
                if grad.size > 0:
                    grad[:] = val[2]
                return val[0]

            def g(result, z, grad, a=a):
                val = local.point(z, a, grad.size > 0)
                result[:] = val[1]
                if grad.size > 0:
                    grad[:] = val[3]

            opt = _opt(ALGORITHMS[name], n, np.zeros(n), np.ones(n), f, g, local.n_g, opts["tolerances"])
            local.start(z_start)
            spent = None
            try:
                opt.optimize(z_start)
            except (nlopt.RoundoffLimited, RuntimeError):  # a failed solve; the next one goes on
                state["failures"] += 1
            except Spent as e:
                spent = e
            state["solves"] += 1
            if local.ledger is not None:  # the solve's best model point, re-evaluated exactly (held back)
                local.ledger.nfev += 1
                local.objective.evaluate(local.design(local.best_z, a)[None, :])
            if spent is not None:
                raise spent
        state["rounds"] += 1


def run_isres(problem, objective: Objective, handling: str, budget: int, gen: np.random.Generator) -> None:
    """ISRES on the (widened) box from a random start, with NLopt's inequality constraints for ``"native"``."""
    lo, hi = widened_bounds(problem)
    cache: dict = {}

    def point(x):
        key = np.asarray(x, float).tobytes()
        if key not in cache:
            cache.clear()
            if handling == "native":
                f, g = objective.native(np.asarray(x, float)[None, :])
                cache[key] = (float(f[0]), g[0])
            else:
                cache[key] = (float(-objective.fitness(np.asarray(x, float)[None, :])[0]), None)
        return cache[key]

    def g(result, x, grad):
        result[:] = point(x)[1]

    opt = _opt(nlopt.GN_ISRES, len(lo), lo, hi, lambda x, grad: point(x)[0], g if handling == "native" else None,
               len(problem.constraint_names), {})
    opt.set_maxeval(int(budget))
    opt.optimize(lo + gen.random(len(lo)) * (hi - lo))


def _runner(name: str):
    gradient = name in GRADIENT

    def run_nlopt(problem, *, budget: int, rng=None, callback=None, **options):
        clock = Stopwatch()
        method = f"nlopt:{name}"
        opts = resolve_options(method, DEFAULTS, options)
        has_model = hasattr(problem, "casadi_model_parametric") and hasattr(problem, "material_parameters")
        if gradient:
            opts["gradients"] = opts["gradients"] or ("model" if has_model else "finite-differences")
            if opts["gradients"] not in GRADIENTS:
                raise ValueError(f"{method}: option 'gradients' must be one of {GRADIENTS}, got {opts['gradients']!r}")
            if opts["gradients"] == "model" and not has_model:
                raise TypeError(f"{method}: gradients='model' needs casadi_model_parametric(smooth=...) and "
                                f"material_parameters(materials); {type(problem).__name__} has neither: use "
                                "gradients='finite-differences'")
            handling = "exact" if opts["gradients"] == "model" else "native"
            opts["constraints"] = constraint_option(method, opts["constraints"] or "native", ("native",))
        else:
            opts["gradients"] = None
            handling = opts["constraints"] = constraint_option(method, opts["constraints"] or "penalty")
        if opts["start"] not in ("random", "baseline"):
            raise ValueError(f"{method}: option 'start' must be 'random' or 'baseline', got {opts['start']!r}")
        gen, _ = generators(rng)
        seed = library_seed(gen)
        n = problem.n_var
        step = opts["step"] or (20 * (n + 1) if name == "ISRES" else 10 * (n + 1))
        objective = Objective(problem, step, callback)
        outcome: Exception | None = None
        info: dict = {}
        local: Local | None = None
        with preserved_global_rng():
            nlopt.srand(seed)
            try:
                if name == "ISRES":
                    run_isres(problem, objective, handling, budget, gen)
                else:
                    local = Local(problem, objective, handling, opts)
                    run_local(name, problem, local, gen, opts, info)
            except Spent as e:
                outcome = BudgetExhausted(str(e))
            except Exception as e:  # noqa: BLE001 - BudgetExhausted / StopRun end the run; others are recorded
                outcome = e
        extra: dict = {**info, "gradients": {"model": "exact (the problem's CasADi model functions)",
                                     "finite-differences": "forward differences through the counter, one "
                                     f"population of n + 1 designs per gradient (step {FD_STEP:g} in z)",
                                     None: "none (derivative-free)"}[opts["gradients"]]}
        nfev = njev = None
        if local is not None and local.ledger is not None:
            nfev, njev = local.ledger.nfev, local.ledger.njev
            extra.update(cost_ratio=local.ledger.ratio, evaluation_equivalents=local.ledger.equivalents)
        return finish(problem, method, seed_of(rng), objective, clock, outcome=outcome,
                      nit=info.get("solves", len(objective.history.gen)), options={**opts, "library_seed": seed}, library="nlopt",
                      extra=extra, constraint_handling=handling, nfev=nfev, njev=njev or 0)

    run_nlopt.__name__ = run_nlopt.__qualname__ = f"run_nlopt_{name}"
    run_nlopt.__doc__ = f"NLopt's ``{name}`` (see the module docstring); options: ``DEFAULTS``."
    return register(f"nlopt:{name}")(run_nlopt)


for _name in ALGORITHMS:
    _runner(_name)
