"""NLP solvers on compiled C: same answers as on the SX graph, built once, loaded after."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mixopt.model import compiled, compiled_nlp, libcache

QUIET = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"}


def _nlp():
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 2)
    f = (x[0] - p[0]) ** 2 + 10 * (x[1] - x[0] ** 2) ** 2 + ca.exp(0.1 * x[1])
    return {"x": x, "p": p, "f": f, "g": ca.vertcat(x[0] + x[1] - p[1], x[0] * x[1])}


def _solve(solver, p):
    r = solver(x0=[0.1, 0.2], p=p, lbx=-5, ubx=5, lbg=[-np.inf, -1.0], ubg=[0.0, 4.0])
    return np.array(r["x"]).ravel(), float(r["f"]), solver.stats()


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(tmp_path))
    return tmp_path


@pytest.mark.parametrize("hessian", ["exact", "limited-memory"])
def test_compiled_ipopt_matches_the_sx_solver_and_is_built_once(cache, hessian):
    dopts = {"ipopt.hessian_approximation": hessian}
    calls = []

    def builder():
        calls.append(1)
        return _nlp()

    reference = ca.nlpsol("ref", "ipopt", _nlp(), {**QUIET, **dopts})
    solvers = [compiled_nlp.load_or_build_nlpsol("tiny", "ipopt", (1,), [], builder, QUIET, derivative_options=dopts)
               for _ in range(2)]
    assert len(calls) == 1  # the second solver came from the cached library
    libs = list(cache.glob("tiny_nlp_*.so"))
    assert len(libs) == 1 and libcache.check(libs[0]) is None
    for p in ([1.5, 2.0], [0.3, 0.5]):
        x_ref, f_ref, _ = _solve(reference, p)
        for s in solvers:
            x, f, stats = _solve(s, p)
            assert stats["success"], stats["return_status"]
            np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12)
            assert f == pytest.approx(f_ref, rel=1e-12)
            assert ("n_call_nlp_hess_l" in stats) == (hessian == "exact")  # the compiled Hessian is used


@pytest.mark.parametrize("hessian", ["exact", "limited-memory"])
def test_compiled_sqpmethod_matches_the_sx_solver(cache, hessian):
    opts = {"print_time": False, "print_header": False, "print_iteration": False, "print_status": False,
            "error_on_fail": False, "qpsol": "qrqp",
            "qpsol_options": {"print_iter": False, "print_header": False, "error_on_fail": False}}
    dopts = {"hessian_approximation": hessian}
    reference = ca.nlpsol("ref", "sqpmethod", _nlp(), {**opts, **dopts})
    solver = compiled_nlp.load_or_build_nlpsol("tiny_sqp", "sqpmethod", (1,), [], _nlp, opts, derivative_options=dopts)
    x_ref, f_ref, st_ref = _solve(reference, [1.5, 2.0])
    x, f, stats = _solve(solver, [1.5, 2.0])
    assert stats["success"] and st_ref["success"]
    np.testing.assert_allclose(x, x_ref, rtol=1e-9, atol=1e-12)
    assert stats["n_call_nlp_jac_fg"] == st_ref["n_call_nlp_jac_fg"]  # the same iterations


def test_the_key_separates_derivative_options(cache):
    for hessian in ("exact", "limited-memory"):
        compiled_nlp.load_or_build_nlpsol("tiny2", "ipopt", (1,), [], _nlp, QUIET,
                                          derivative_options={"ipopt.hessian_approximation": hessian})
    assert len(list(cache.glob("tiny2_nlp_*.so"))) == 2


def test_a_corrupt_nlp_library_is_rebuilt(cache):
    calls = []

    def builder():
        calls.append(1)
        return _nlp()

    compiled_nlp.load_or_build_nlpsol("tiny3", "ipopt", (1,), [], builder, QUIET)
    (so,) = cache.glob("tiny3_nlp_*.so")
    # A recorded hash that does not match (the file itself is left intact: it is mapped here).
    libcache.checksum_path(so).write_text("0" * 64 + f"  {so.name}\n")
    with pytest.warns(libcache.CacheWarning, match="rebuilding"):
        s = compiled_nlp.load_or_build_nlpsol("tiny3", "ipopt", (1,), [], builder, QUIET)
    assert len(calls) == 2 and libcache.check(so) is None
    assert _solve(s, [1.5, 2.0])[2]["success"]


def test_nlp_libraries_compile_at_o1_native_unless_portable(monkeypatch):
    monkeypatch.delenv("MIXOPT_PORTABLE", raising=False)
    assert compiled_nlp.nlp_flags()[0] == "-O1"
    assert ("-march=native" in compiled_nlp.nlp_flags()) == ("-march=native" in compiled_nlp.compiler_flags())
    monkeypatch.setenv("MIXOPT_PORTABLE", "1")
    assert compiled_nlp.nlp_flags() == ("-O1", *(f for f in compiled.CALL_FLAGS if f in compiled.compiler_flags()))
