"""The gradient solvers' compiled model functions (mixopt.optimisers.tangent_model).

They must be the SX graph's functions (CasADi's virtual machine on the inlined graph, another
code path through CasADi's own AD) to rounding, their derivatives must be the derivatives of
their own values (central differences), and a process must get them without deriving any graph.
"""

from __future__ import annotations

import numpy as np
import pytest

from mixopt.evaluation import tangents
from mixopt.optimisers import gradient_model as gm
from mixopt.optimisers.tangent_model import NumericFunction
from mixopt.problem import MixingArmProblem


@pytest.fixture(scope="module")
def problem():
    return MixingArmProblem()


def _points(problem, n: int, seed: int):
    rng = np.random.default_rng(seed)
    n_z = int((~np.asarray(problem.integrality, bool)).sum())
    for _ in range(n):
        yield rng.random(n_z), problem.material_parameters([int(m) for m in rng.integers(0, 4, problem.space.n_seg)])


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def test_a_compiled_smooth_problem_gets_the_compiled_functions(problem):
    fn, jac = gm.model_functions(problem, 100.0)
    assert isinstance(fn, NumericFunction) and isinstance(jac, NumericFunction)
    assert isinstance(gm.parameter_jacobian(problem, 100.0), NumericFunction)
    assert gm.default_route(problem, 100.0) == "tangents"
    assert gm.default_route(problem, None) == "vm"  # exact maxima: no smooth derivative to compile
    assert gm.default_route(MixingArmProblem(compiled=False), 100.0) == "vm"
    with pytest.raises(ValueError, match="route must be one of"):
        gm.model_functions(problem, 100.0, route="gpu")


@pytest.mark.parametrize("condition", [None, (3000.0, 4000.0, 0.4)])
@pytest.mark.parametrize("smooth", [100.0, 1e4])
def test_values_and_derivatives_are_the_sx_graphs(condition, smooth):
    problem = MixingArmProblem(condition=condition)
    fn, jac = gm.model_functions(problem, smooth)
    jac_p = gm.parameter_jacobian(problem, smooth)
    vm_fn, vm_jac = gm.model_functions(problem, smooth, route="vm")
    vm_jac_p = gm.parameter_jacobian(problem, smooth, route="vm")
    for z, p in _points(problem, 3, int(smooth)):
        for mine, theirs, tol in ((fn, vm_fn, 1e-13), (jac, vm_jac, 1e-11), (jac_p, vm_jac_p, 1e-11)):
            for a, b in zip(mine(z, p), theirs(z, p)):
                assert np.asarray(a).shape == np.asarray(b).shape
                assert _rel(a, np.asarray(b.full())) < tol


def test_derivatives_are_those_of_the_compiled_values(problem):
    fn, jac = gm.model_functions(problem, 100.0)
    jac_p = gm.parameter_jacobian(problem, 100.0)
    (z, p), = _points(problem, 1, 7)
    z = np.clip(z, 0.1, 0.9)
    dF, dg = (np.asarray(a) for a in jac(z, p))
    dFp, dgp = (np.asarray(a) for a in jac_p(z, p))
    for i in range(len(z)):
        h = 1e-6
        e = np.zeros_like(z)
        e[i] = h
        (Fp, gp), (Fm, gm_) = fn(z + e, p), fn(z - e, p)
        assert abs((float(Fp) - float(Fm)) / (2 * h) - dF[0, i]) < 1e-5 * max(1.0, abs(dF[0, i]))
        assert np.allclose((np.asarray(gp) - np.asarray(gm_)).ravel() / (2 * h), dg[:, i], rtol=1e-5, atol=1e-6)
    for i in np.nonzero(p)[0][:4]:
        h = 1e-6 * abs(p[i])
        e = np.zeros_like(p)
        e[i] = h
        (Fp, _), (Fm, _) = fn(z, p + e), fn(z, p - e)
        assert abs((float(Fp) - float(Fm)) / (2 * h) - dFp[0, i]) < 1e-5 * max(1e-12, abs(dFp[0, i])) + 1e-12
    assert dgp.shape == (dg.shape[0], len(p))


def test_a_process_gets_the_functions_without_deriving_a_graph(problem, monkeypatch):
    gm.model_functions(problem, 100.0)  # the library exists on disk now
    tangents.tangent_library.cache_clear()

    def refuse(*a, **k):
        raise AssertionError("the graph was built")

    monkeypatch.setattr(tangents, "build", refuse)
    fresh = MixingArmProblem()  # another problem object: nothing of the first one's cache
    fn, _ = gm.model_functions(fresh, 1e3)  # another rho: the same library
    (z, p), = _points(fresh, 1, 1)
    assert np.isfinite(float(fn(z, p)[0]))
