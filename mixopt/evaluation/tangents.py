"""The evaluation graphs with their forward derivatives, compiled for the gradient solvers.

A gradient solver needs the model at one point and its derivatives along a few directions
(one per continuous gene, or per material property). :func:`tangent_library` compiles, for
one topology, four lane-vectorised functions with the KS parameter ``smooth`` as an input
(one library serves every rho of a continuation):

* ``ks_sizing(design, sizing, constants, smooth) -> rated`` and
  ``ks_condition(design, rated, condition, constants, smooth) -> (metrics, constraints)``: the
  graphs of :mod:`mixopt.evaluation.model`;
* ``tangent_sizing(..., d_design) -> (rated, d_rated)`` and
  ``tangent_condition(..., d_design, d_rated) -> (metrics, constraints, d_metrics,
  d_constraints)``: the same values and their forward derivatives along one direction
  (``casadi.jtimes``).

The directions are the batch: a call evaluates one direction per column, and the lanes of a
pass hold directions at one point, whose values (and libm calls, see
:mod:`mixopt.model.lanes`) they share. The tangent graphs are about 300,000 and 460,000
instructions, so the library compiles every lane body in parts (about 3 minutes on this
2-core machine, once; later loads take a fraction of a second).
"""

from __future__ import annotations

from functools import cache

import casadi as ca

from ..model import compiled as _compiled
from ..model import lanes as _lanes
from ..spec.provenance import source_files
from . import model
from .mechanics import DEFAULT_LAYOUT, Layout

__all__ = ["NAMES", "SOURCES", "build", "library_for", "tangent_library"]

#: the library's functions, in the order :func:`build` returns them
NAMES = ("ks_sizing", "ks_condition", "tangent_sizing", "tangent_condition")
#: what the library's code comes from: the graphs, the compiler and this module
SOURCES = source_files(["mixopt.evaluation.model", "mixopt.model.compiled", __name__], with_inits=False)


def build(n_seg: int, samples: int, n_angles: int, n_loads: int, layout: Layout = DEFAULT_LAYOUT) -> dict[str, ca.Function]:
    """The four functions of the module docstring, as SX functions."""
    rho = ca.SX.sym("smooth")
    fs = model.build_sizing(n_seg, samples, n_angles, smooth=rho, layout=layout)
    fc = model.build_condition(n_seg, samples, n_loads, smooth=rho, layout=layout)
    d, s, k, r = fs.sx_in()
    rated = fs(d, s, k, r)
    dd = ca.SX.sym("d_design", d.shape[0])
    sizing = ca.Function("ks_sizing", [d, s, k, r], [rated], ["design", "sizing", "constants", "smooth"],
                         ["rated_torque"], {"cse": True})
    t_sizing = ca.Function("tangent_sizing", [d, s, k, r, dd], [rated, ca.jtimes(rated, d, dd)],
                           ["design", "sizing", "constants", "smooth", "d_design"], ["rated_torque", "d_rated_torque"],
                           {"cse": True})
    d, rt, c, k, r = fc.sx_in()
    m, g = fc(d, rt, c, k, r)
    dd, dr = ca.SX.sym("d_design", d.shape[0]), ca.SX.sym("d_rated", rt.shape[0])
    both = ca.jtimes(ca.vertcat(m, g), ca.vertcat(d, rt), ca.vertcat(dd, dr))
    names = ["design", "rated", "condition", "constants", "smooth"]
    condition = ca.Function("ks_condition", [d, rt, c, k, r], [m, g], names, ["metrics", "constraints"], {"cse": True})
    t_condition = ca.Function("tangent_condition", [d, rt, c, k, r, dd, dr],
                              [m, g, both[:m.shape[0]], both[m.shape[0]:]], [*names, "d_design", "d_rated"],
                              ["metrics", "constraints", "d_metrics", "d_constraints"], {"cse": True})
    return dict(zip(NAMES, (sizing, condition, t_sizing, t_condition)))


@cache
def tangent_library(n_seg: int, samples: int, n_angles: int, n_loads: int, layout: Layout = DEFAULT_LAYOUT):
    """The compiled functions of :data:`NAMES` (batched), from the disk cache, built on a miss."""
    shape: tuple = ("tangents", n_seg, samples, n_angles, n_loads)
    topology = shape if layout == DEFAULT_LAYOUT else (*shape, layout.key())
    lib = _compiled.load_or_build(
        "mixopt_tangents", topology, SOURCES, lambda: build(n_seg, samples, n_angles, n_loads, layout),
        what="the evaluation graphs and their derivatives for the gradient solvers, about 3 minutes",
        split_above=_lanes.LARGE_INSTRUCTIONS)
    return {name: lib[name] for name in NAMES}


def library_for(evaluator) -> dict:
    """:func:`tangent_library` of the topology of ``evaluator`` (an :class:`~mixopt.evaluation.evaluator.Evaluator`)."""
    return tangent_library(evaluator.n_seg, evaluator.config.samples, len(evaluator.envelope.angles_rad),
                           evaluator.n_loads, evaluator.layout)
