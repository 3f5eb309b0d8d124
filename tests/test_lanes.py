"""Lane-vectorised batch loops (mixopt.model.lanes) against CasADi's own virtual machine.

The lane loop evaluates 8 samples per pass with vector types. Its arithmetic, sqrt and libm
calls are correctly rounded or lane-by-lane scalar calls, so on functions without fused
multiply-adds to pick (no ``a*b + c``) it must equal CasADi's VM bit for bit, NaNs and
signed zeros included, wherever a sample sits in a batch.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mixopt.model import compiled, dynamics, lanes


def _every_op() -> ca.Function:
    """One output per operation CasADi's C code uses (the lane module's table), none of which
    leaves the compiler an FMA to fuse."""
    x, y = ca.SX.sym("x", 3), ca.SX.sym("y", 2)
    e = [ca.fmax(x[0], y[0]), ca.fmin(x[1], y[1]), ca.sign(x[2]), ca.fabs(x[0] - y[1]), ca.sqrt(x[1]),
         ca.sqrt(ca.fabs(x[1])), ca.exp(x[0]), ca.log(ca.fabs(x[1]) + 1), ca.atan2(x[0], y[0]), x[0] ** y[1],
         ca.if_else(x[0] > y[0], x[1], 0), x[0] < y[1], x[0] <= y[1], x[0] == y[0], ca.logic_not(x[2]), 2 * x[0],
         x[1] / 3, x[0] - 2.5, 1 / x[2], -x[1], ca.tanh(x[2]), ca.sin(x[0]), ca.cos(x[0]), ca.sin(x[1]) / y[1],
         ca.floor(x[1]), ca.constpow(x[1], 3), x[2] * x[2], ca.log1p(ca.fabs(x[0])), ca.expm1(y[1])]
    return ca.Function("lanes_every_op", [x, y], [ca.vertcat(*e)])


@pytest.fixture(scope="module")
def every_op(tmp_path_factory):
    f = _every_op()
    libs = {}
    for lane in (True, False):
        out = tmp_path_factory.mktemp(f"lanes_{lane}") / "lib.so"
        compiled.compile_functions([f], f"lanes_every_op_{lane}", out, lanes=lane)
        libs[lane] = compiled.Library(out)[f.name()]
    return f, libs


@pytest.fixture(scope="module")
def every_op_split(tmp_path_factory):
    """The same function compiled in parts of 3 statements (most values cross a part)."""
    f = _every_op()
    mp = pytest.MonkeyPatch()
    mp.setattr(lanes, "PART_STATEMENTS", 3)
    mp.setattr(lanes, "UNIT_PARTS", 4)
    try:
        out = tmp_path_factory.mktemp("lanes_split") / "lib.so"
        compiled.compile_functions([f], "lanes_every_op_split", out, split_above=0)
    finally:
        mp.undo()
    return f, compiled.Library(out)[f.name()]


def _inputs(N: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    X, Y = rng.normal(size=(3, N)), rng.normal(size=(2, N))
    # the edge cases of the selects: zeros of both signs, ties, NaN in either operand
    specials = [(0, 0.0), (1, -0.0), (2, np.nan)]
    for k, (row, v) in enumerate(specials):
        if k < N:
            X[row, k] = v
    if N > 3:
        Y[:, 3] = X[:2, 3]
    if N > 4:
        Y[0, 4] = np.nan
    return X, Y


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal bit for bit, NaN included (and +0 / -0 told apart)."""
    a, b = np.ascontiguousarray(a), np.ascontiguousarray(b)
    return a.shape == b.shape and bool(np.all((a.view(np.int64) == b.view(np.int64)) | (np.isnan(a) & np.isnan(b))))


def test_the_lane_loop_is_generated_for_every_op():
    assert lanes.batch_source(_every_op()) is not None


@pytest.mark.parametrize("N", [1, 7, 8, 9, 37])
def test_lane_loop_equals_casadi_vm_bit_for_bit(every_op, N):
    f, libs = every_op
    X, Y = _inputs(N, N)
    vm = np.asarray(f.map(N)(X, Y))
    for lane in (True, False):
        (out,) = libs[lane](X, Y)
        assert _same(out, vm), f"lanes={lane}: rows {np.nonzero(~np.all(out == vm, axis=1))[0]} differ"


@pytest.mark.parametrize("N", [1, 9, 37])
def test_the_split_lane_loop_equals_casadi_vm_bit_for_bit(every_op_split, N):
    f, lib = every_op_split
    assert compiled.cpu_features() and lanes.split_source(f, 3) is not None
    X, Y = _inputs(N, N + 100)
    (out,) = lib(X, Y)
    assert _same(out, np.asarray(f.map(N)(X, Y)))


def test_split_parts_keep_only_crossing_values_in_the_work_array():
    lines = ["a1=VB(1.);", "a2=(a1*a1);", "a1=(a2+a2);", "a3=(a1-a2);", "*(mixopt_vd*)(T0+0*MIXOPT_LANES)=a3;"]
    parts = lanes._split(lines, 2, {"a1": 0, "a2": 1, "a3": 2})
    # a2 is read in parts 0 and 1: stored once, read back; a1's second value stays in part 1
    assert parts[0][1] == ["a1=VB(1.);", "a2=(a1*a1);", "v[1]=a2;"]
    assert parts[1][1] == ["a1=(v[1]+v[1]);", "a3=(a1-v[1]);", "v[2]=a3;"]
    assert parts[2][1] == ["*(mixopt_vd*)(T0+0*MIXOPT_LANES)=v[2];"]


def test_lanes_holding_the_same_bits_share_one_libm_call(every_op):
    """Lanes equal to lane 0 take its result (a shared point, or a padded pass); lanes whose
    bits differ (+0 and -0, another NaN payload) still get their own call."""
    f, libs = every_op
    X, Y = _inputs(16, 5)
    X[:, 1:8], Y[:, 1:8] = X[:, :1], Y[:, :1]  # lanes 0-7 one point
    X[0, 9], X[0, 10] = 0.0, -0.0
    (out,) = libs[True](X, Y)
    assert _same(out, np.asarray(f.map(16)(X, Y)))


def test_a_shared_input_is_broadcast_to_every_lane(every_op):
    f, libs = every_op
    X, _ = _inputs(11, 3)
    y = np.array([0.25, -1.5])
    (out,) = libs[True](X, y)
    assert _same(out, np.asarray(f.map(11)(X, np.tile(y[:, None], (1, 11)))))


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 40), st.data())
def test_a_sample_does_not_depend_on_its_place_in_the_batch(every_op, N, data):
    """The last, partial group of lanes is padded: a sample alone, first, last or anywhere in
    a batch of any size gets the same bits."""
    _, libs = every_op
    X, Y = _inputs(N, 7)
    k = data.draw(st.integers(0, N - 1))
    (batch,) = libs[True](X, Y)
    (alone,) = libs[True](X[:, k:k + 1], Y[:, k:k + 1])
    assert _same(batch[:, k:k + 1], alone)


def test_an_unknown_statement_keeps_the_scalar_loop(tmp_path):
    """A function whose C the lane module does not know (here a logical and, ``a&&b``) gets no
    lane loop, and its library still works through the scalar loop."""
    x = ca.SX.sym("x", 2)
    f = ca.Function("lanes_unknown", [x], [ca.logic_and(x[0], x[1]) + x[0]])
    assert lanes.batch_source(f) is None
    assert lanes.batch_source(_every_op()) is not None  # the same check does accept a known body
    compiled.compile_functions([f], "lanes_unknown", tmp_path / "u.so")
    X = np.array([[0.0, 0.5, -0.25], [1.0, 0.0, 2.0]])
    (out,) = compiled.Library(tmp_path / "u.so")[f.name()](X)
    np.testing.assert_array_equal(out, np.asarray(f.map(3)(X)))


def test_an_mx_function_keeps_the_scalar_loop():
    x = ca.MX.sym("x", 2)
    assert lanes.batch_source(ca.Function("lanes_mx", [x], [ca.sin(x)])) is None


def test_every_dynamics_function_of_the_reference_arm_gets_a_lane_loop():
    """The dynamics' speed (perf_dynamics) comes from the lane loops: none falls back."""
    fns = dynamics.symbolic_functions(4)
    missing = [name for name in dynamics.FUNCTION_NAMES if lanes.batch_source(fns[name]) is None]
    assert missing == []


def test_large_lane_libraries_compile_at_the_large_level_and_small_ones_keep_their_flags():
    small = _every_op()
    x = ca.SX.sym("x", 4)
    e = x
    for _ in range(lanes.LARGE_INSTRUCTIONS // 8 + 1):  # grow a body past the threshold
        e = ca.sin(e) * x + e
    large = ca.Function("lanes_large", [x], [e])
    assert large.n_instructions() > lanes.LARGE_INSTRUCTIONS >= small.n_instructions()
    flags = ("-O3", "-march=native", "-fno-semantic-interposition")
    assert lanes.build_flags(flags, [small]) == flags
    assert lanes.build_flags(flags, [small, large]) == (lanes.LARGE_OPT, "-march=native", "-fno-semantic-interposition")
    assert lanes.build_flags(flags, []) == flags


def test_lane_and_scalar_dynamics_agree(tmp_path):
    """The reference arm's inverse dynamics through the lane loop and through the scalar loop,
    same flags: equal to about 1e-16 relative (FMA contraction may pick other pairs)."""
    f = dynamics.symbolic_function(4, "inverse_dynamics")
    out = {}
    rng = np.random.default_rng(5)
    args = [rng.uniform(-1.5, 1.5, (4, 50)) for _ in range(3)] + [np.zeros((6, 50)), rng.uniform(0.1, 2.0, 66)]
    for lane in (True, False):
        compiled.compile_functions([f], f"lanes_id_{lane}", tmp_path / f"{lane}.so", lanes=lane)
        (out[lane],) = compiled.Library(tmp_path / f"{lane}.so")[f.name()](*args)
    np.testing.assert_allclose(out[True], out[False], rtol=1e-13, atol=1e-13 * np.abs(out[False]).max())


def test_lane_loops_apply_to_native_builds_on_avx_cpus_only():
    native, portable = ("-O3", "-march=native"), ("-O2",)
    assert lanes.applies(native, "x86_64|avx avx2 fma sse2")
    assert not lanes.applies(portable, "x86_64|avx avx2 fma sse2")
    assert not lanes.applies(native, "x86_64|sse2 sse4_2")
    assert not lanes.applies(native, "aarch64|fp asimd")
