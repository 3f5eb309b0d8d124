"""NLP solvers on compiled C: CasADi's ``nlpsol`` built from a cached shared library.

An ``nlpsol`` built on an SX graph runs the objective, the constraints and their derivatives
on CasADi's virtual machine, and building it (deriving the gradient, the constraint Jacobian
and, for an exact Hessian, the Hessian of the Lagrangian) takes seconds for the mixing-arm
model, in every process. Here the solver is built once from the graph; the functions it uses
(the oracle ``nlp`` and whichever of ``nlp_grad_f``, ``nlp_jac_g``, ``nlp_hess_l``... its
plugin and options need) are generated as C with CasADi's code generator, compiled with the
flags of :mod:`mixopt.model.compiled`, and stored in the self-checking cache of
:mod:`mixopt.model.libcache`. Later builds load that library,
``ca.nlpsol(name, plugin, "<library>.so", opts)``, without building the graph at all.

The cache key is made of what the caller names (``topology``: every number baked into the
graph, e.g. weights, normalisation, working condition, model constants; ``sources``: the
files that derive it), the plugin, the ``derivative_options`` and the compiler flags, so the
graph itself is built only on a miss.

NLP libraries are compiled at ``-O1`` (with ``-march=native`` unless the build is portable),
not ``-O3``: the mixing-arm NLP's functions are about 40 MB of C (the constraint Jacobian alone
18 MB), which gcc 12 compiled at ``-O1`` in 33 min and 5.3 GB on the loaded 2-core machine,
while ``-O3`` had not finished after 44 min; at ``-O1`` IPOPT's per-solve time equals that on
the SX virtual machine, so what the library saves is the solver's build time. On today's
envelope model, ``-O0`` is no way out: ``python -m benchmarks.perf_nlp --flags=-O0`` had gcc
killed for want of memory at 22.6 GB, after 4.5 min. (Nor is CasADi's serialisation: the
SX-based IPOPT solver saves to 1.77 GB and took 20 s to load against 18 s to build, both on a
busy machine.) So nothing in the package builds its solvers here yet; the route is a graph
whose cycle is a per-sample function mapped over the samples, whose derivatives stay mapped
and small.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from pathlib import Path

import casadi as ca

from . import libcache
from .compiled import compile_c, compiler_flags, library_key

__all__ = ["load_or_build_nlpsol", "nlp_flags", "nlp_source"]


def nlp_flags() -> tuple[str, ...]:
    """Compiler flags of NLP libraries: ``-O1``, plus ``-march=native`` where the fast build uses
    it, and the build's :data:`~mixopt.model.compiled.CALL_FLAGS`."""
    return ("-O1", *(f for f in compiler_flags() if not f.startswith("-O")))


def nlp_source(solver: ca.Function) -> str:
    """C source of the functions an ``nlpsol`` instance calls: its oracle and every function it built."""
    cg = ca.CodeGenerator("mixopt_nlp.c", {"with_header": False})
    cg.add(solver.oracle())
    for name in solver.get_function():
        cg.add(solver.get_function(name))
    return cg.dump()


def load_or_build_nlpsol(name: str, plugin: str, topology: Iterable, sources: Iterable[str | Path],
                         nlp_builder: Callable[[], dict], opts: dict | None = None, *,
                         derivative_options: dict | None = None, flags: Sequence[str] | None = None) -> ca.Function:
    """An ``nlpsol`` whose NLP functions are compiled C, cached on disk.

    Parameters
    ----------
    name : str - the solver's name (also the library's name prefix)
    plugin : str - the ``nlpsol`` plugin, e.g. ``"ipopt"`` or ``"sqpmethod"``
    topology : iterable - every value the NLP graph depends on beyond ``sources`` (part of the key)
    sources : iterable of paths - the Python files that derive the graph (hashed into the key)
    nlp_builder : callable - returns the NLP dict ``{"x", "p", "f", "g"}``; called only on a miss
    opts : dict, optional - options of the returned solver that do not change which functions
        it needs (iteration limits, tolerances, print levels, callbacks); not in the key
    derivative_options : dict, optional - options that decide which derivative functions the
        solver builds, e.g. ``{"ipopt.hessian_approximation": "limited-memory"}`` (no Hessian)
        or ``{"hessian_approximation": "exact"}`` for ``sqpmethod``; in the key, and given to
        both the building and the returned solver
    flags : sequence of str, optional - compiler flags (default :func:`nlp_flags`)

    Returns
    -------
    casadi.Function - the solver, called like any ``nlpsol``
    """
    dopts = dict(derivative_options or {})
    flags = tuple(nlp_flags() if flags is None else flags)
    key = library_key(f"{name}_nlp", (plugin, repr(sorted(dopts.items())), *topology), sources, flags)

    def build(out: Path) -> None:
        # The caller's options keep the building solver as quiet as the returned one (e.g. no
        # qpOASES banner); its iteration callback is left out: that solver never runs.
        bopts = {k: v for k, v in (opts or {}).items() if k != "iteration_callback"}
        solver = ca.nlpsol(f"{name}_codegen", plugin, nlp_builder(), {**bopts, **dopts})
        compile_c(nlp_source(solver), key, out, flags)

    so = libcache.ensure(key, build, what="C code of an NLP's functions and derivatives")
    try:
        return ca.nlpsol(name, plugin, str(so), {**dopts, **(opts or {})})
    except RuntimeError as e:  # checksum fine, yet CasADi cannot load it here: rebuild once
        if "load" not in str(e).lower() and "symbol" not in str(e).lower():
            raise
        libcache.quarantine(so, f"CasADi cannot load it: {str(e).splitlines()[0][:200]}")
        so = libcache.ensure(key, build, what="C code of an NLP's functions and derivatives")
        return ca.nlpsol(name, plugin, str(so), {**dopts, **(opts or {})})
