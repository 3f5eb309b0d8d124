"""Compiler flags: a fast native build and a portable one, keyed apart, computing the same."""

from __future__ import annotations

import shutil
import subprocess

import casadi as ca
import numpy as np
import pytest

from benchmarks.perf_eval import condition_columns, evaluation_function
from benchmarks.perf_eval import main as perf_eval_main
from mixopt.evaluation.evaluator import condition_function
from mixopt.model import compiled
from mixopt.problem import MixingArmProblem


def test_portable_build_is_chosen_by_the_environment(monkeypatch):
    monkeypatch.delenv("MIXOPT_PORTABLE", raising=False)
    fast = compiled.compiler_flags()
    assert fast[0] == "-O3"
    cc = compiled.c_compiler()
    if cc in ("gcc", "cc", "clang") and compiled._accepts(cc, "-march=native"):
        assert fast == ("-O3", "-march=native", *compiled.CALL_FLAGS)
    for on in ("1", "yes", "true"):
        monkeypatch.setenv("MIXOPT_PORTABLE", on)
        assert compiled.compiler_flags() == (*compiled.PORTABLE_FLAGS, *compiled.CALL_FLAGS)
        assert compiled.PORTABLE_FLAGS == ("-O2",)
    for off in ("", "0", "false", "no"):
        monkeypatch.setenv("MIXOPT_PORTABLE", off)
        assert compiled.compiler_flags() == fast


def test_a_compiler_that_rejects_march_native_gets_plain_o3(monkeypatch):
    monkeypatch.delenv("MIXOPT_PORTABLE", raising=False)
    assert not compiled._accepts("false", "-march=native")
    assert compiled.compiler_flags("false") == ("-O3",)


def test_the_key_holds_the_flags_and_for_native_builds_the_cpu(monkeypatch):
    native, portable = ("-O3", "-march=native"), compiled.PORTABLE_FLAGS
    k_native = compiled.library_key("k", (1,), [], native)
    k_portable = compiled.library_key("k", (1,), [], portable)
    assert k_native != k_portable != compiled.library_key("k", (1,), [], ("-O3",))
    monkeypatch.setattr(compiled, "cpu_features", lambda: "x86_64|sse2")  # another CPU on a shared cache
    assert compiled.library_key("k", (1,), [], native) != k_native
    assert compiled.library_key("k", (1,), [], portable) == k_portable  # portable code runs on both


def test_cpu_features_lists_instruction_set_flags():
    arch, _, feats = compiled.cpu_features().partition("|")
    assert arch and feats
    if arch == "x86_64":
        assert "sse2" in feats.split()


def test_fast_and_portable_builds_of_a_small_function_agree(tmp_path, monkeypatch):
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(tmp_path))
    x = ca.SX.sym("x", 4)
    f = ca.Function("flags_small", [x], [ca.vertcat(ca.sum1(x * x) * ca.exp(-x[0]), x[1] * x[2] + x[3])])
    libs = {p: compiled.load_or_build("flags_small", (), [], lambda: {"flags_small": f},
                                      flags=compiled.compiler_flags(portable=p)) for p in (False, True)}
    assert libs[False].path != libs[True].path
    X = np.random.default_rng(0).normal(size=(4, 200))
    a, b = (libs[p]["flags_small"](X)[0] for p in (False, True))
    np.testing.assert_allclose(a, b, rtol=1e-13, atol=0)


@pytest.mark.slow  # compiles the per-condition graph twice on a cold cache (a few minutes)
def test_fast_and_portable_evaluations_agree_on_1000_random_designs():
    problem = MixingArmProblem()
    ev = problem.evaluator
    fast, portable = evaluation_function(ev, portable=False), evaluation_function(ev, portable=True)
    assert fast.path == condition_function(ev.n_seg, ev.config.samples, ev.n_loads, None, True).path  # evaluate()'s
    assert portable.path != fast.path
    D = problem.space.to_evaluation(problem.space.latin_hypercube(1000, seed=2024))
    cols, n = condition_columns(ev, D)
    for out_fast, out_port in zip(fast(*cols, N=n), portable(*cols, N=n)):
        assert np.all(np.isfinite(out_fast) == np.isfinite(out_port))
        ok = np.isfinite(out_fast)
        # Relative to each output's scale over the batch: an output that crosses zero (a
        # constraint near its limit) has no meaningful elementwise relative error.
        scale = np.max(np.abs(np.where(ok, out_port, 0.0)), axis=1, keepdims=True)
        err = np.abs(np.where(ok, out_fast - out_port, 0.0)) / np.where(scale > 0, scale, 1.0)
        assert err.max() <= 1e-12, f"max relative difference {err.max():.2e}"


@pytest.mark.parametrize("value", ["1,8", "8,x", ""])
def test_perf_eval_refuses_bad_sample_counts_before_any_work(value, capsys):
    """``--sample-counts`` is checked by the parser: one line naming the option, exit 2, nothing built."""
    with pytest.raises(SystemExit) as stop:
        perf_eval_main(["--sample-counts", value])
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "--sample-counts" in err and repr(value) in err


def _helper_function() -> ca.Function:
    """A function whose generated C calls every CasADi helper the evaluation graphs use."""
    x = ca.SX.sym("x", 4)
    y = ca.vertcat(ca.fmax(x[0], x[1]) ** 2, ca.fabs(x[2]) * ca.sign(x[3]), ca.sqrt(ca.fabs(x[0] * x[3]) + 1),
                   ca.sumsqr(x) / (1 + ca.fmax(x[2] * x[3], 0)))
    return ca.Function("flags_helpers", [x], [y])


def _plt_calls(path: str, helper: str) -> int | None:
    """Calls to ``helper`` through the procedure linkage table in the library (None: no objdump)."""
    objdump = shutil.which("objdump")
    if objdump is None:
        return None
    asm = subprocess.run([objdump, "-d", path], check=True, capture_output=True, text=True).stdout
    return sum(1 for line in asm.splitlines() if "call" in line and f"_{helper}@plt>" in line)


def test_call_flags_inline_casadis_helpers_and_change_no_value(tmp_path, monkeypatch):
    """The portable build (with :data:`CALL_FLAGS`) computes bit for bit what plain ``-O2``
    computes, without calling CasADi's helpers through the linkage table; plain ``-O2`` does
    call them that way, so the inlining check can fail."""
    cc = compiled.c_compiler()
    if cc is None or not all(compiled._accepts(cc, f) for f in compiled.CALL_FLAGS):
        pytest.skip("no C compiler taking the call flags")
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(tmp_path))
    f = _helper_function()
    portable = compiled.compiler_flags(portable=True)
    assert portable == ("-O2", *compiled.CALL_FLAGS)
    libs = {flags: compiled.load_or_build("flags_helpers", (), [], lambda: {"flags_helpers": f}, flags=flags)
            for flags in (("-O2",), portable)}
    X = np.random.default_rng(1).normal(size=(4, 500)) * 10
    plain, called = (libs[k]["flags_helpers"](X)[0] for k in (("-O2",), portable))
    assert np.array_equal(plain, called)  # bit for bit
    np.testing.assert_allclose(called, np.asarray(f(X)), rtol=1e-15, atol=0)
    n_plain, n_flags = (_plt_calls(str(libs[k].path), "sq") for k in (("-O2",), portable))
    if n_plain is None:
        pytest.skip("no objdump to read the machine code")
    assert n_plain > 0  # the check sees linkage-table calls where they are
    assert n_flags == 0
