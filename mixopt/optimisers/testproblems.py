"""Textbook problems with known optima, behind the same protocol as ``MixingArmProblem``.

Each problem follows :class:`mixopt.optimisers.protocol.Problem`: it declares ``n_var, xl,
xu, integrality, var_names, kinds`` (its integer genes are ordered: ``"integer"``),
``choices, objective_names, objective_senses, constraint_names, baseline_x``, repairs
(:meth:`TextbookProblem.repair`) and evaluates a whole population at once
(``evaluate(X)`` for ``X`` of shape ``(n_pop, n_var)``); ``casadi_model(materials,
smooth=None)`` gives the same formulas as CasADi expressions over the continuous genes with
the integer genes fixed, so the gradient adapter runs on them too. Integer genes always
come last, as in the mixing-arm design space.

Fitness follows the mixing-arm convention: ``fitness_raw`` is the mean of the objectives
turned to "larger is better" (``-f`` for one minimised objective), and the penalised
``fitness`` of an infeasible point is ``floor - violation`` with ``floor`` below every
feasible value over the box (Deb's feasibility rule in scalar form, as in
:mod:`mixopt.fitness.fitness`).

==================  ===  ==========================================  =====================================
problem             n    optimum                                     source
==================  ===  ==========================================  =====================================
``sphere``          5    f* = 0 at x = 0                             De Jong (1975)
``rastrigin``       5    f* = 0 at x = 0                             Rastrigin (1974); Muehlenbein (1991)
``g04``             5    f* = -30665.53867178332, 6 constraints      Himmelblau (1972); CEC 2006 G04
``mixed_integer``   5    f* = 0 at x = (0.5, 0.5, 0.5, 2, -1)        a sphere with 2 integer genes
``infeasible``      2    none: no point satisfies the constraint     for the failure paths
``zdt1``            5    front f2 = 1 - sqrt(f1), HV(1.1, 1.1)       Zitzler, Deb & Thiele (2000)
                         = 0.1 + 2/3 + 0.11 = 0.8767
==================  ===  ==========================================  =====================================

G04's optimum: x* = (78, 33, 29.9952560256815985, 45, 36.7758129057882073), two of its
constraints active (Liang et al., "Problem definitions and evaluation criteria for the CEC
2006 special session on constrained real-parameter optimization", 2006).

``baseline_x`` is a documented start for the local (gradient) method: for Rastrigin it lies
in the global optimum's basin of attraction, since a local method cannot be asked to find a
global optimum among 11^5 local ones.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..problem.design_space import CONTINUOUS, INTEGER, repair_box
from ..problem.problem import Evaluation


class TextbookProblem:
    """A problem given by its formulas; subclasses set the declaration and :meth:`formulas`.

    ``formulas(cols, lib)`` returns ``(objectives, constraints)`` as lists of expressions
    built from the gene columns ``cols`` with ``lib`` (``numpy`` for evaluation, ``casadi``
    for the symbolic model), so the two can never disagree.
    """

    name = "textbook"
    objective_names: tuple[str, ...] = ("f",)
    objective_senses: tuple[int, ...] = (-1,)  # -1: minimised
    constraint_names: tuple[str, ...] = ()
    #: below every feasible ``fitness_raw`` over the box
    fitness_floor: float = -1.0
    #: known optimum (None if there is none) and its fitness_raw
    optimum_x: np.ndarray | None = None
    optimum_fitness: float | None = None
    #: reference point for the hypervolume of the minimised objectives (multi-objective only)
    hv_reference: tuple[float, ...] | None = None
    hv_optimum: float | None = None

    def __init__(self, xl, xu, n_int: int = 0, baseline_x=None):
        self.xl = np.asarray(xl, float)
        self.xu = np.asarray(xu, float)
        if self.xl.shape != self.xu.shape or np.any(self.xl > self.xu):
            raise ValueError(f"{self.name}: xl and xu must have one shape with xl <= xu, got {xl!r}, {xu!r}")
        self.integrality = np.arange(len(self.xl)) >= len(self.xl) - n_int
        self.baseline_x = np.asarray(baseline_x if baseline_x is not None else (self.xl + self.xu) / 2, float)

    # -- declaration ----------------------------------------------------------------------------
    @property
    def n_var(self) -> int:
        return len(self.xl)

    @property
    def n_obj(self) -> int:
        return len(self.objective_names)

    @property
    def var_names(self) -> tuple[str, ...]:
        return tuple(f"{'z' if i else 'x'}{k}" for k, i in enumerate(self.integrality))

    @property
    def kinds(self) -> tuple[str, ...]:
        return tuple(INTEGER if i else CONTINUOUS for i in self.integrality)

    @property
    def choices(self) -> tuple[None, ...]:
        return (None,) * self.n_var

    def repair(self, X) -> np.ndarray:
        """Clip to the bounds and round the integer genes."""
        return repair_box(X, self.xl, self.xu, self.integrality)

    def formulas(self, cols, lib):
        raise NotImplementedError

    def __repr__(self) -> str:
        return f"{type(self).__name__}(n_var={self.n_var})"

    # -- evaluation -----------------------------------------------------------------------------
    def check(self, X) -> np.ndarray:
        X = np.asarray(X, float)
        if X.ndim != 2 or X.shape[1] != self.n_var:
            raise ValueError(f"{self.name}: population must have shape (n_pop, {self.n_var}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise ValueError(f"{self.name}: genes must be finite")
        tol = 1e-9 * np.maximum(1.0, np.abs(self.xu))
        if np.any(X < self.xl - tol) or np.any(X > self.xu + tol):
            raise ValueError(f"{self.name}: a design is outside the bounds [{self.xl}, {self.xu}]")
        if np.any(np.abs(X[:, self.integrality] - np.rint(X[:, self.integrality])) > 1e-9):
            raise ValueError(f"{self.name}: integer genes must hold integers")
        return X

    def scalar(self, objectives):
        """``fitness_raw``: the mean of the objectives oriented to 'larger is better'."""
        return sum(s * o for s, o in zip(self.objective_senses, objectives)) / len(objectives)

    def evaluate(self, X) -> Evaluation:
        X = self.check(X)
        objs, cons = self.formulas([X[:, i] for i in range(self.n_var)], np)
        O = np.column_stack(objs)
        G = np.column_stack(cons) if cons else np.zeros((len(X), 0))
        raw = self.scalar([O[:, k] for k in range(O.shape[1])])
        return Evaluation.scored(X, O, G, raw, self.fitness_floor)

    def casadi_model(self, materials, smooth=None):
        """``(x, F, g)`` over the continuous genes with the integer genes set to ``materials``."""
        n_int = int(self.integrality.sum())
        materials = [float(m) for m in np.atleast_1d(materials)] if n_int else []
        if len(materials) != n_int:
            raise ValueError(f"{self.name}: materials must hold {n_int} integer values, got {materials!r}")
        x = ca.SX.sym("x", self.n_var - n_int)
        cols = [x[i] for i in range(self.n_var - n_int)] + materials
        objs, cons = self.formulas(cols, ca)
        g = ca.vertcat(*cons) if cons else ca.SX(0, 1)
        return x, self.scalar(objs), g


class Sphere(TextbookProblem):
    name = "sphere"
    optimum_fitness = 0.0

    def __init__(self, d: int = 5):
        super().__init__([-5.12] * d, [5.12] * d, baseline_x=[3.0] * d)
        self.optimum_x = np.zeros(d)
        self.fitness_floor = -d * 5.12**2 - 1.0

    def formulas(self, cols, lib):
        return [sum(c**2 for c in cols)], []


class Rastrigin(TextbookProblem):
    name = "rastrigin"
    optimum_fitness = 0.0

    def __init__(self, d: int = 5):
        super().__init__([-5.12] * d, [5.12] * d, baseline_x=[0.1] * d)
        self.optimum_x = np.zeros(d)
        self.fitness_floor = -d * (10.0 + 5.12**2 + 10.0) - 1.0

    def formulas(self, cols, lib):
        return [10.0 * len(cols) + sum(c**2 - 10.0 * lib.cos(2 * np.pi * c) for c in cols)], []


class G04(TextbookProblem):
    """Himmelblau's nonlinear constrained problem (CEC 2006 G04): 5 genes, 6 constraints."""

    name = "g04"
    constraint_names = ("u_max", "u_min", "v_max", "v_min", "w_max", "w_min")
    optimum_x = np.array([78.0, 33.0, 29.9952560256815985, 45.0, 36.7758129057882073])
    optimum_fitness = 30665.53867178332  # -f*
    # -f >= -f(102, ., 45, ., 45) = 22302.8 over the box (f increases in x1, x3, x5)
    fitness_floor = 22300.0

    def __init__(self):
        super().__init__([78.0, 33.0, 27.0, 27.0, 27.0], [102.0, 45.0, 45.0, 45.0, 45.0],
                         baseline_x=[90.0, 39.0, 36.0, 36.0, 36.0])

    def formulas(self, c, lib):
        x1, x2, x3, x4, x5 = c
        f = 5.3578547 * x3**2 + 0.8356891 * x1 * x5 + 37.293239 * x1 - 40792.141
        u = 85.334407 + 0.0056858 * x2 * x5 + 0.0006262 * x1 * x4 - 0.0022053 * x3 * x5
        v = 80.51249 + 0.0071317 * x2 * x5 + 0.0029955 * x1 * x2 + 0.0021813 * x3**2
        w = 9.300961 + 0.0047026 * x3 * x5 + 0.0012547 * x1 * x3 + 0.0019085 * x3 * x4
        return [f], [u - 92.0, -u, v - 110.0, 90.0 - v, w - 25.0, 20.0 - w]


class MixedInteger(TextbookProblem):
    """A sphere over 3 continuous genes (optimum 0.5) and 2 integer genes (optimum 2, -1)."""

    name = "mixed_integer"
    optimum_x = np.array([0.5, 0.5, 0.5, 2.0, -1.0])
    optimum_fitness = 0.0
    fitness_floor = -(3 * 5.5**2 + 5.0**2 + 4.0**2) - 1.0

    def __init__(self):
        super().__init__([-5.0, -5.0, -5.0, -3.0, -3.0], [5.0, 5.0, 5.0, 3.0, 3.0], n_int=2,
                         baseline_x=[3.0, 3.0, 3.0, 0.0, 0.0])

    def formulas(self, c, lib):
        return [sum((v - o) ** 2 for v, o in zip(c, self.optimum_x))], []


class Infeasible(TextbookProblem):
    """No feasible point: ``x1^2 + x2^2 >= 2.5`` on the box ``[-1, 1]^2`` (at most 2)."""

    name = "infeasible"
    constraint_names = ("outside_disc",)
    fitness_floor = -3.0

    def __init__(self):
        super().__init__([-1.0, -1.0], [1.0, 1.0], baseline_x=[0.5, 0.5])

    def formulas(self, c, lib):
        x1, x2 = c
        return [x1**2 + x2**2], [2.5 - x1**2 - x2**2]


class ZDT1(TextbookProblem):
    """Bi-objective ZDT1; front at x2 = ... = xd = 0, hypervolume to (1.1, 1.1) = 0.1 + 2/3 + 0.11."""

    name = "zdt1"
    objective_names = ("f1", "f2")
    objective_senses = (-1, -1)
    hv_reference = (1.1, 1.1)
    hv_optimum = 0.1 + 2.0 / 3.0 + 0.11

    def __init__(self, d: int = 5):
        super().__init__([0.0] * d, [1.0] * d, baseline_x=[0.5] * d)
        self.fitness_floor = -(1.0 + 10.0) / 2 - 1.0

    def formulas(self, c, lib):
        f1 = c[0]
        h = 1.0 + 9.0 * sum(c[1:]) / (len(c) - 1)
        return [f1, h * (1.0 - lib.sqrt(f1 / h))], []


def sphere(d: int = 5) -> Sphere:
    return Sphere(d)


def rastrigin(d: int = 5) -> Rastrigin:
    return Rastrigin(d)


def g04() -> G04:
    return G04()


def mixed_integer() -> MixedInteger:
    return MixedInteger()


def infeasible() -> Infeasible:
    return Infeasible()


def zdt1(d: int = 5) -> ZDT1:
    return ZDT1(d)


#: the single-objective problems with a known optimum (name -> factory)
KNOWN_OPTIMA = {"sphere": sphere, "rastrigin": rastrigin, "g04": g04, "mixed_integer": mixed_integer}


# -- mixed-integer problems over a property catalogue (parametric CasADi models) --------------------
class CatalogueProblem(TextbookProblem):
    """Integer genes pick a row of a property ``catalogue``, as the mixing arm's material genes do.

    Gene ``s`` (an integer in ``[xl_s, xu_s]``) stands for row ``m_s - xl_s`` of
    ``catalogue`` (shape ``(K, n_prop)``). Subclasses write :meth:`prop_formulas` over the
    continuous columns and the property columns of each integer gene; the problem then has the
    mixing arm's gradient protocol too: :meth:`material_parameters` and
    :meth:`casadi_model_parametric` (the properties as a parameter ``p``).
    """

    catalogue: np.ndarray = np.zeros((1, 1))

    @property
    def n_continuous(self) -> int:
        return int((~self.integrality).sum())

    def prop_formulas(self, xcols, props, lib):
        """``(objectives, constraints)`` from the continuous columns and ``props[s][j]``, property
        ``j`` of integer gene ``s``."""
        raise NotImplementedError

    def _rows(self, s: int, value):
        return np.rint(np.asarray(value, float) - self.xl[self.n_continuous + s]).astype(int)

    def formulas(self, cols, lib):
        nc = self.n_continuous
        props = [[self.catalogue[self._rows(s, v), j] for j in range(self.catalogue.shape[1])]
                 for s, v in enumerate(cols[nc:])]
        return self.prop_formulas(cols[:nc], props, lib)

    def material_parameters(self, materials) -> np.ndarray:
        m = np.atleast_1d(np.asarray(materials, float))
        if m.shape != (self.n_var - self.n_continuous,):
            raise ValueError(f"{self.name}: materials must hold {self.n_var - self.n_continuous} integers, "
                             f"got {materials!r}")
        return np.concatenate([self.catalogue[self._rows(s, v)] for s, v in enumerate(m)])

    def casadi_model_parametric(self, *, smooth=None, condition=None):
        """``(x, p, F, g)`` as :meth:`MixingArmProblem.casadi_model_parametric` (``smooth`` unused)."""
        n_prop = self.catalogue.shape[1]
        n_int = self.n_var - self.n_continuous
        x = ca.SX.sym("x", self.n_continuous)
        p = ca.SX.sym("p", n_int * n_prop)
        props = [[p[s * n_prop + j] for j in range(n_prop)] for s in range(n_int)]
        objs, cons = self.prop_formulas([x[i] for i in range(self.n_continuous)], props, ca)
        return x, p, self.scalar(objs), ca.vertcat(*cons) if cons else ca.SX(0, 1)


class IntegerSphere(CatalogueProblem):
    """:class:`MixedInteger` with the parametric protocol: the catalogue holds the integer values."""

    name = "integer_sphere"
    optimum_x = MixedInteger.optimum_x
    optimum_fitness = 0.0
    fitness_floor = MixedInteger.fitness_floor
    catalogue = np.arange(-3.0, 4.0)[:, None]

    def __init__(self):
        super().__init__([-5.0, -5.0, -5.0, -3.0, -3.0], [5.0, 5.0, 5.0, 3.0, 3.0], n_int=2,
                         baseline_x=[3.0, 3.0, 3.0, 0.0, 0.0])

    def prop_formulas(self, xcols, props, lib):
        vals = list(xcols) + [pr[0] for pr in props]
        return [sum((v - o) ** 2 for v, o in zip(vals, self.optimum_x))], []


class MaterialTrap(CatalogueProblem):
    """Two continuous and two categorical genes where the continuous relaxation misleads.

    Each categorical gene picks one of three "materials" with properties ``(a, b)``:
    ``(0, 0)``, ``(1, 0)``, ``(0, 1)``. Minimised::

        f = d(m0) + (x0 - (a0 - b0))^2 + (x1 - (1 + b0 - a1/2))^2 - (0.3 b1 - 0.2 a1)
        d = (v - t)' W (v - t),  v = (a0, b0),  t = (0.5, 0.4),  W = [[4, 1.5], [1.5, 1]]
        subject to  x1 <= 1.8,   x in [-3, 3]^2

    * Optimum (exhaustive over the 9 assignments; each is a convex QP in x): materials
      (2, 2), x = (-1, 1.8) (the constraint active), f* = 0.46 + 0.04 - 0.3 = 0.20.
    * Runner-up: materials (1, 2), x = (1, 1), f = 0.56 - 0.3 = 0.26.
    * One-hot relaxation (material weights in the simplex, properties their combination; a
      convex problem): gene 0's weights are (0.1, 0.5, 0.4) (``v = t``, f = -0.3), so rounding
      to the largest weight gives material 1: the runner-up, not the optimum. ``W``'s cross
      term makes ``(0, 1)`` nearer to ``t`` than ``(1, 0)`` although ``(1, 0)`` carries more
      weight.
    """

    name = "material_trap"
    constraint_names = ("x1_max",)
    catalogue = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    target = np.array([0.5, 0.4])
    metric = np.array([[4.0, 1.5], [1.5, 1.0]])
    optimum_x = np.array([-1.0, 1.8, 2.0, 2.0])
    optimum_fitness = -0.20
    runner_up = (1.0, 2.0)
    runner_up_fitness = -0.26
    # f <= max d (1.76) + 4^2 + 5^2 + 0.2 over the box
    fitness_floor = -44.0

    def __init__(self):
        super().__init__([-3.0, -3.0, 0.0, 0.0], [3.0, 3.0, 2.0, 2.0], n_int=2, baseline_x=[0.0, 0.0, 0.0, 0.0])

    def _distance(self, a, b):
        da, db = a - self.target[0], b - self.target[1]
        W = self.metric
        return W[0, 0] * da**2 + 2 * W[0, 1] * da * db + W[1, 1] * db**2

    def prop_formulas(self, xcols, props, lib):
        x0, x1 = xcols
        (a0, b0), (a1, b1) = props
        f = self._distance(a0, b0) + (x0 - (a0 - b0)) ** 2 + (x1 - (1 + b0 - a1 / 2)) ** 2 - (0.3 * b1 - 0.2 * a1)
        return [f], [x1 - 1.8]

    def fitness_upper_bound(self, materials) -> float:
        """A sound bound on ``fitness_raw`` over every feasible design with these materials: the
        constraint dropped (a larger set can only raise the maximum) and the squares at 0 (their
        minimum), which the box allows since the centres lie in it."""
        (a0, b0), (a1, b1) = self.material_parameters(materials).reshape(2, 2)
        return -(self._distance(a0, b0) - (0.3 * b1 - 0.2 * a1))


class InfeasibleMixed(CatalogueProblem):
    """No feasible point for any category: ``x^2 + y^2 >= 2.5 + c`` on ``[-1, 1]^2``, ``c >= 0``."""

    name = "infeasible_mixed"
    constraint_names = ("outside_disc",)
    catalogue = np.array([[0.0], [0.5]])
    fitness_floor = -3.0

    def __init__(self):
        super().__init__([-1.0, -1.0, 0.0], [1.0, 1.0, 1.0], n_int=1, baseline_x=[0.5, 0.5, 0.0])

    def prop_formulas(self, xcols, props, lib):
        x1, x2 = xcols
        return [x1**2 + x2**2], [2.5 + props[0][0] - x1**2 - x2**2]


def integer_sphere() -> IntegerSphere:
    return IntegerSphere()


def material_trap() -> MaterialTrap:
    return MaterialTrap()


def infeasible_mixed() -> InfeasibleMixed:
    return InfeasibleMixed()


#: mixed-integer problems with the parametric (material-property) protocol and a known optimum
MIXED_INTEGER_OPTIMA = {"integer_sphere": integer_sphere, "material_trap": material_trap}
