"""Model functions on compiled C: split, compiled in parallel, the same bits as CasADi's VM, built once."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from mixopt.model import compiled, compiled_nlp, csplit, libcache

#: no -march=native: without fused multiply-adds the C computes what the VM computes, bit for bit
PLAIN = ("-O0",)


def _function(name: str = "wide", terms: int = 60) -> ca.Function:
    """A function of a few thousand SX operations, using every helper CasADi generates."""
    x, p = ca.SX.sym("x", 3), ca.SX.sym("p", 2)
    acc = ca.SX(0)
    out = []
    for k in range(terms):
        u = ca.sin(x[k % 3] * (k + 1) + p[0]) ** 2 + ca.fmax(x[0], p[1] * k) - ca.fabs(x[1] - k / 7)
        acc = acc + ca.sign(u - 1) * ca.log1p(ca.exp(-u)) + ca.sqrt(1 + x[2] ** 2) / (1 + u ** 2)
        out.append(acc)
    return ca.Function(name, [x, p], [ca.vertcat(*out), ca.jacobian(acc, x)])


def _statements(src: str) -> int:
    return sum(1 for line in src.split("\n") if line.startswith("  a") or line.startswith("  v["))


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(tmp_path))
    return tmp_path


def test_split_cuts_large_functions_into_parts_and_keeps_small_ones():
    y = ca.SX.sym("y")
    big, small = _function("big"), ca.Function("small", [y], [y * 2])
    cg = ca.CodeGenerator("t.c", {"with_header": False})
    cg.add(big)
    cg.add(small)
    src = cg.dump()
    main, units = csplit.split(src, "t_part", part=100, unit=1000)
    n = _statements(src)
    assert n > 1000  # big enough to make several units
    assert len(units) >= 2
    assert sum(_statements(u) for u in units) + _statements(main) == n  # every statement kept, once
    assert "t_part_casadi_f" in main and "malloc(" in main  # the driver
    body_small = src[src.index("/* small:"):].split("\n}\n")[0]
    assert body_small in main  # the small function is as CasADi wrote it
    for u in units:
        assert "casadi_real a" not in u and "v[" in u


def test_split_leaves_a_function_of_another_form_alone():
    src = ("static int casadi_f0(const casadi_real** arg, casadi_real** res, casadi_int* iw, casadi_real* w, int mem) {\n"
           + "".join(f"  a{k}=a{k};\n" for k in range(10)) + "  if (mem) return 1;\n  return 0;\n}\n")
    main, units = csplit.split(src, "t", part=2)
    assert units == [] and src in main  # an early return: not straight-line code, not rewritten


@pytest.mark.parametrize("part", [50, 400])
def test_split_library_computes_the_virtual_machines_bits(cache, part, monkeypatch):
    f = _function()
    monkeypatch.setattr(csplit, "PART_STATEMENTS", part)
    monkeypatch.setattr(csplit, "UNIT_STATEMENTS", 4 * part)
    fns = compiled_nlp.load_or_build_functions(f"wide{part}", (1,), [], lambda: [f], ["wide"], flags=PLAIN)
    g = fns["wide"]
    rng = np.random.default_rng(3)
    for _ in range(20):
        x, p = rng.normal(size=3) * 3, rng.normal(size=2)
        for a, b in zip(f(x, p), g(x, p)):
            assert np.array_equal(np.array(a), np.array(b))  # bit for bit


def test_split_library_agrees_with_the_fast_build(cache):
    f = _function()
    g = compiled_nlp.load_or_build_functions("widefast", (1,), [], lambda: [f], ["wide"])["wide"]
    rng = np.random.default_rng(4)
    for _ in range(10):
        x, p = rng.normal(size=3), rng.normal(size=2)
        for a, b in zip(f(x, p), g(x, p)):
            np.testing.assert_allclose(np.array(b), np.array(a), rtol=1e-12, atol=1e-14)


def test_functions_are_built_once_and_a_corrupt_library_is_rebuilt(cache):
    calls = []

    def builder():
        calls.append(1)
        return [_function("w2", 5)]

    for _ in range(2):
        compiled_nlp.load_or_build_functions("w2", (1,), [], builder, ["w2"], flags=PLAIN)
    assert len(calls) == 1
    (so,) = cache.glob("w2_*.so")
    libcache.checksum_path(so).write_text("0" * 64 + f"  {so.name}\n")
    with pytest.warns(libcache.CacheWarning, match="rebuilding"):
        g = compiled_nlp.load_or_build_functions("w2", (1,), [], builder, ["w2"], flags=PLAIN)["w2"]
    assert len(calls) == 2 and libcache.check(so) is None
    assert np.isfinite(np.array(g([0.1, 0.2, 0.3], [1, 2])[0])).all()


def test_a_builder_without_the_named_function_is_an_error(cache):
    with pytest.raises(ValueError, match="no function named"):
        compiled_nlp.load_or_build_functions("w3", (1,), [], lambda: [_function("other", 2)], ["w3"], flags=PLAIN)


def test_the_key_separates_names_topologies_and_flags(cache):
    f = _function("w4", 3)
    for topo, flags in (((1,), PLAIN), ((2,), PLAIN), ((1,), ("-O1",))):
        compiled_nlp.load_or_build_functions("w4", topo, [], lambda: [f], ["w4"], flags=flags)
    assert len(list(cache.glob("w4_*.so"))) == 3


def test_a_failing_unit_names_the_compiler_error(cache, tmp_path):
    with pytest.raises(RuntimeError, match="failed"):
        compiled.compile_units(["int ok(void) { return 0; }", "this is not C"], "bad", tmp_path / "bad.so", PLAIN)


def test_nlp_libraries_compile_at_o0_with_the_call_flags(monkeypatch):
    monkeypatch.delenv("MIXOPT_PORTABLE", raising=False)
    assert compiled_nlp.nlp_flags() == ("-O0", *(f for f in compiled.compiler_flags() if f in compiled.CALL_FLAGS))


# -- the gradient model's compiled functions ---------------------------------------------------------
class _NamedTrap:
    """The material-trap test problem with a name for its graph (as MixingArmProblem has)."""

    def __init__(self, key="trap-1"):
        from mixopt.optimisers.testproblems import material_trap

        self._p, self.key = material_trap(), key

    def __getattr__(self, name):
        return getattr(self._p, name)

    def casadi_model_key(self, smooth):
        return self.key


def test_compiled_model_functions_are_the_vm_functions_bit_for_bit(cache, monkeypatch):
    from mixopt.optimisers import gradient_model as gm

    monkeypatch.setattr(compiled_nlp, "nlp_flags", lambda: PLAIN)
    p = _NamedTrap()
    vm = gm.model_functions(p, 100.0)
    comp = gm.model_functions(p, 100.0, route="split")
    assert len(list(cache.glob("mixopt_nlp_z_*.so"))) == 1
    jp_vm, jp_c = gm.parameter_jacobian(p, 100.0, route="vm"), gm.parameter_jacobian(p, 100.0, route="split")
    rng = np.random.default_rng(0)
    for _ in range(5):
        z = rng.random(vm[0].size1_in(0))
        par = p.material_parameters([float(v) for v in p.optimum_x[2:]])
        for f, g in ((vm[0], comp[0]), (vm[1], comp[1]), (jp_vm, jp_c)):
            for a, b in zip(f(z, par), g(z, par)):
                assert np.array_equal(np.array(a), np.array(b))
    gm.compiled_functions(_NamedTrap("trap-2"), 100.0)  # another graph, another library
    assert len(list(cache.glob("mixopt_nlp_z_*.so"))) == 2


def test_a_problem_without_a_key_or_compilation_gets_the_vm_functions(cache):
    from mixopt.optimisers import gradient_model as gm
    from mixopt.optimisers.testproblems import material_trap

    fn, _ = gm.model_functions(material_trap(), 100.0, route="split")
    assert fn.is_a("SXFunction") and not list(cache.glob("*.so"))


def test_the_mixing_arm_key_follows_the_graphs_numbers():
    from mixopt.problem import MixingArmProblem

    base = MixingArmProblem()
    k = base.casadi_model_key(100.0)
    assert k == MixingArmProblem().casadi_model_key(100.0)
    assert k != base.casadi_model_key(1000.0)
    w = np.array(base.weights)
    w[0], w[1] = w[0] + 0.01, w[1] - 0.01
    assert MixingArmProblem(weights=w).casadi_model_key(100.0) != k
    assert MixingArmProblem(compiled=False).casadi_model_key(100.0) is None
