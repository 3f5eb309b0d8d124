"""The working envelope: the conditions a design must serve, and how metrics aggregate over it.

A working condition is a mean mixing resistance ``L`` (N) and a boom angle ``beta`` of the
cycle's nominal pose; the concrete on the paddles weighs the same at every condition. The
envelope is the rectangle ``[L_lo, L_hi] x [beta_lo, beta_hi]`` of ``data/model.toml``
(``[envelope]``, with the reason for each number), sampled on a tensor grid whose size was
chosen by a convergence study (``python3 tasks.py run sampling --envelope-convergence``).

* **Constraints** hold at every grid condition (the worst case over the grid).
* **Metrics** aggregate as the metric table says (``envelope`` of
  ``mixopt/spec/data/metrics.toml``, read by ``mixopt.spec.metrics``): a ``"mean"`` metric by the
  *mean* over the rectangle (composite Simpson weights on an odd grid, trapezoid otherwise:
  the natural reading of the paper's Table 6, which reports each quantity over the
  conditions), or by its *worst* case when the envelope says ``aggregate = "worst"``; a
  ``"worst"`` metric (peaks, deflection, speed, safety factor, natural frequency, reach) by
  its worst case always, the worse end of its sense. An objective aggregates as its metric.

The mean is written once for numpy arrays and lists of CasADi expressions alike
(:func:`weighted_mean`); the gradient model of :mod:`mixopt.problem` uses it.

A working condition has one shape in the API: ``(resistance N, concrete weight N, boom angle
rad)``, :data:`~mixopt.evaluation.model.CONDITION_NAMES`. The per-condition graph takes its
input in another order, ``(boom angle, concrete weight, n_loads resistances)``
(:func:`~mixopt.evaluation.model.condition_input_names`): one column is one pose, and the
graph evaluates all its resistances in one Newton-Euler pass, the torques being affine in the
resistance. :func:`condition_columns` and :func:`grid_columns` are the one translation from
the first to the second, for the evaluator and the gradient model alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, lru_cache

import numpy as np

from ..spec.metrics import ENVELOPE_RULES, facts

#: how the objectives aggregate over the envelope (the model's ``[envelope] aggregate``)
AGGREGATES = ENVELOPE_RULES


def grid_weights(points: int) -> np.ndarray:
    """Quadrature weights (summing to 1) of the mean over an interval sampled at ``points``
    equally spaced nodes, ends included: composite Simpson for an odd count >= 3, trapezoid
    for an even count, 1 for a single point."""
    if points < 1 or int(points) != points:
        raise ValueError(f"points must be a positive integer, got {points!r}")
    if points == 1:
        return np.ones(1)
    if points % 2 == 1:
        w = np.ones(points)
        w[1:-1:2], w[2:-1:2] = 4.0, 2.0
    else:
        w = np.full(points, 2.0)
        w[[0, -1]] = 1.0
    return w / w.sum()


def aggregation(name: str, how: str = "mean") -> str:
    """``"mean"``, ``"min"`` or ``"max"``: how metric ``name`` aggregates over the envelope when
    the objectives aggregate by ``how`` (the metric table's rule,
    ``mixopt.spec.metrics.MetricFacts.aggregation``)."""
    if how not in AGGREGATES:
        raise ValueError(f"aggregate must be one of {AGGREGATES}, got {how!r}")
    return facts(name).aggregation(how)


#: what each constraint depends on: the design only, the boom angle (pose), or the whole condition
_SCOPE_DESIGN = ("torque_limit_", "joint_speed", "material_cost")
_SCOPE_ANGLE = ("deflection", "natural_frequency", "reach", "tip_height")


def constraint_scope(name: str) -> str:
    """``"design"``, ``"angle"`` or ``"condition"``: the conditions at which constraint ``name``
    can differ. A gradient solver gets each constraint once per distinct value (repeating an
    identical row makes the constraint Jacobian rank-deficient)."""
    if name.startswith(_SCOPE_DESIGN):
        return "design"
    if name.startswith(_SCOPE_ANGLE):
        return "angle"
    return "condition"


def condition_columns(conditions, n_loads: int) -> np.ndarray:
    """Conditions ``(n, 3)`` in the API's shape ``(resistance, concrete weight, boom angle)`` ->
    the per-condition graph's input columns ``(n, 2 + n_loads)``: ``(boom angle, concrete weight,
    the resistance n_loads times)`` (see the module docstring: one pose per column)."""
    C = np.asarray(conditions, float)
    return np.column_stack([C[:, 2], C[:, 1], np.repeat(C[:, :1], n_loads, axis=1)])


@lru_cache(maxsize=64)
def grid_columns(loads: tuple[float, ...], angles: tuple[float, ...], weight: float, n_loads: int) -> np.ndarray:
    """One design's input columns of the grid ``angles x loads`` ``(n_angles * n_groups, 2 +
    n_loads)``: ``(boom angle, concrete weight, n_loads loads)`` per angle and group of
    ``n_loads`` loads, the last group padded with the last load (read-only). Cached: a
    population re-uses it, and a single design pays no set-up."""
    n_groups = -(-len(loads) // n_loads)
    lv = np.asarray(loads, float)
    padded = np.concatenate([lv, np.full(n_groups * n_loads - len(lv), lv[-1])]).reshape(n_groups, n_loads)
    A = len(angles)
    block = np.column_stack([np.repeat(np.asarray(angles, float), n_groups), np.full(A * n_groups, weight),
                             np.tile(padded, (A, 1))])
    block.setflags(write=False)
    return block


def weighted_mean(values, weights):
    """``sum_i w_i v_i`` over a sequence of conditions (numpy arrays or CasADi expressions)."""
    return sum(w * v for w, v in zip(weights, values))


@dataclass(frozen=True)
class Envelope:
    """A tensor grid of working conditions and its quadrature weights.

    ``loads_n`` (mean mixing resistances, N) and ``angles_rad`` (boom angles) span the grid;
    ``concrete_weight_n`` is the weight on the paddles at every condition.
    """

    loads_n: tuple[float, ...]
    angles_rad: tuple[float, ...]
    concrete_weight_n: float
    aggregate: str = "mean"

    def __post_init__(self):
        object.__setattr__(self, "loads_n", tuple(float(v) for v in self.loads_n))
        object.__setattr__(self, "angles_rad", tuple(float(v) for v in self.angles_rad))
        for name in ("loads_n", "angles_rad"):
            v = np.asarray(getattr(self, name))
            if v.size == 0 or not np.all(np.isfinite(v)):
                raise ValueError(f"envelope.{name} must be a non-empty list of finite numbers, got {list(v)!r}")
            if np.any(np.diff(v) < 0):
                raise ValueError(f"envelope.{name} must be increasing (did you swap the limits?), got {list(v)!r}")
        if min(self.loads_n) < 0:
            raise ValueError(f"envelope.loads_n must be >= 0, got {list(self.loads_n)!r}")
        if self.aggregate not in AGGREGATES:
            raise ValueError(f"envelope.aggregate must be one of {AGGREGATES}, got {self.aggregate!r}")

    @classmethod
    def grid(cls, load_range_n, angle_range_deg, load_points: int, angle_points: int, concrete_weight_n: float,
             aggregate: str = "mean") -> Envelope:
        lo, hi = (float(v) for v in load_range_n)
        a_lo, a_hi = (math.radians(float(v)) for v in angle_range_deg)
        loads = np.linspace(lo, hi, load_points) if load_points > 1 else np.array([(lo + hi) / 2])
        angles = np.linspace(a_lo, a_hi, angle_points) if angle_points > 1 else np.array([(a_lo + a_hi) / 2])
        return cls(tuple(loads), tuple(angles), concrete_weight_n, aggregate)

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_angles, n_loads)``."""
        return len(self.angles_rad), len(self.loads_n)

    @property
    def size(self) -> int:
        return len(self.angles_rad) * len(self.loads_n)

    @property
    def load_range_n(self) -> tuple[float, float]:
        return min(self.loads_n), max(self.loads_n)

    @property
    def weights(self) -> np.ndarray:
        """``(n_angles, n_loads)`` quadrature weights of the mean over the rectangle (read-only, cached)."""
        return _weights(self.shape)

    def conditions(self) -> np.ndarray:
        """``(n_angles * n_loads, 3)`` rows ``(resistance, concrete weight, boom angle)``, angle-major."""
        return np.array([(L, self.concrete_weight_n, a) for a in self.angles_rad for L in self.loads_n])

    def aggregate_metrics(self, values: np.ndarray, names) -> np.ndarray:
        """``values (n_pop, n_angles, n_loads, n_metrics)`` -> ``(n_pop, n_metrics)``."""
        mean, top, bottom = _partition(tuple(names), self.aggregate)
        out = np.empty((values.shape[0], values.shape[-1]))
        # one einsum over the mean metrics, on a C-ordered copy: then its sum over the grid runs
        # in the order of one einsum per metric, bit for bit (on a strided copy it need not:
        # einsum's loop order follows the memory layout); tests/test_envelope.py checks it
        out[:, mean] = np.einsum("palm,al->pm", np.ascontiguousarray(values[..., mean]), _weights(self.shape))
        out[:, top] = values[..., top].max(axis=(1, 2))
        out[:, bottom] = values[..., bottom].min(axis=(1, 2))
        return out


@cache
def _partition(names: tuple[str, ...], how: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Indices of the metrics that aggregate by the mean, the maximum and the minimum."""
    kinds = [aggregation(n, how) for n in names]
    mean, top, bottom = (np.array([i for i, k in enumerate(kinds) if k == want], dtype=np.intp)
                         for want in ("mean", "max", "min"))
    return mean, top, bottom


@cache
def _weights(shape: tuple[int, int]) -> np.ndarray:
    w = np.outer(grid_weights(shape[0]), grid_weights(shape[1]))
    w.setflags(write=False)
    return w


def worst(values: np.ndarray) -> np.ndarray:
    """Constraint values ``(n_pop, n_angles, n_loads, n_constr)`` -> worst case ``(n_pop, n_constr)``."""
    return values.max(axis=(1, 2))


__all__ = ["AGGREGATES", "Envelope", "aggregation", "condition_columns", "constraint_scope", "grid_columns",
           "grid_weights", "weighted_mean", "worst"]
