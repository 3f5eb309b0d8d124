"""The compiled-library cache checks itself: faults injected one at a time.

Each test uses its own cache folder and a tiny ``casadi.Function`` (compiles in well under a
second), never the evaluation graph. A library is never loaded into this process before its
file is damaged: a damaged file that is already mapped crashes whoever maps it, which is the
very fault the cache guards against at load time.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from mixopt.model import compiled, libcache

ROOT = Path(__file__).resolve().parents[1]


def _tiny(tag: str) -> dict[str, ca.Function]:
    x = ca.SX.sym("x", 3)
    p = ca.SX.sym("p", 2)
    return {f"tiny_{tag}": ca.Function(f"tiny_{tag}", [x, p], [ca.sin(x) * p[0] + p[1], ca.sum1(x * x)])}


def _expected(x: np.ndarray, p: np.ndarray):
    return np.sin(x) * p[0] + p[1], np.sum(x * x, axis=0, keepdims=True)


@pytest.fixture
def cache(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(d))
    monkeypatch.setattr(libcache.tempfile, "tempdir", str(tmp_path / "tmp"))  # where a fallback would go
    (tmp_path / "tmp").mkdir()
    return d


def _build_only(tag: str) -> Path:
    """Build the tiny library into the cache without loading it into this process."""
    key = compiled.library_key(f"tiny_{tag}", (), [])
    return libcache.ensure(key, lambda out: compiled.compile_functions(list(_tiny(tag).values()), key, out))


def _load_and_check(tag: str):
    lib = compiled.load_or_build(f"tiny_{tag}", (), [], lambda: _tiny(tag))
    x, p = np.random.default_rng(1).normal(size=(3, 5)), np.array([2.0, -0.5])
    y, s = lib[f"tiny_{tag}"](x, p)
    ey, es = _expected(x, p)
    np.testing.assert_allclose(y, ey, rtol=1e-14)
    np.testing.assert_allclose(s, es, rtol=1e-14)
    return lib


def test_a_fresh_library_has_a_matching_checksum_and_loads(cache, capfd):
    so = _build_only("fresh")
    assert so.parent == cache
    assert libcache.check(so) is None
    digest, name = libcache.checksum_path(so).read_text().split()
    assert name == so.name and digest == libcache.digest(so)
    assert "mixopt: compiling tiny_fresh_" in capfd.readouterr().err  # a build says what it is doing
    _load_and_check("fresh")


@pytest.mark.parametrize("fault", ["truncate", "wrong_hash", "foreign_file", "no_checksum", "checksum_of_other"])
def test_a_damaged_library_is_quarantined_and_rebuilt(cache, fault):
    so = _build_only(f"bad_{fault}")
    side = libcache.checksum_path(so)
    if fault == "truncate":  # the crash of the issue: `truncate -s 1000` of the cached .so
        os.truncate(so, 1000)
    elif fault == "wrong_hash":
        side.write_text("0" * 64 + f"  {so.name}\n")
    elif fault == "foreign_file":  # another (loadable) library put in its place, checksum left as it was
        so.write_bytes(_build_only(f"other_{fault}").read_bytes())
    elif fault == "no_checksum":
        side.unlink()
    else:  # a consistent pair copied from another library
        other = so.with_name("other.so")
        other.write_bytes(b"not ours")
        side.write_text(f"{libcache.digest(other)}  other.so\n")
        so.write_bytes(b"not ours")
    reason = libcache.check(so)
    assert reason is not None and reason != "missing"
    with pytest.warns(libcache.CacheWarning, match=rf"{so.name}.*moved it to {so.name}\.bad-") as rec:
        _load_and_check(f"bad_{fault}")
    assert len([w for w in rec if issubclass(w.category, libcache.CacheWarning)]) == 1  # one message
    assert libcache.check(so) is None  # rebuilt (and _load_and_check ran it)
    assert len(list(cache.glob(f"{so.name}.bad-*"))) == 1 + (fault != "no_checksum")  # library (+ checksum) kept aside


def test_check_accepts_only_the_recorded_content(cache):
    so = _build_only("check")
    assert libcache.check(so) is None
    data = bytearray(so.read_bytes())
    data[len(data) // 2] ^= 0xFF  # one flipped byte, size unchanged
    so.write_bytes(bytes(data))
    assert "does not match" in libcache.check(so)
    assert libcache.check(cache / "absent.so") == "missing"


def test_an_unwritable_cache_falls_back_to_a_temporary_folder_before_building(tmp_path, cache, monkeypatch):
    # Tests run as root, for whom permission bits do not stop a write: a folder under a
    # regular file cannot be created by anyone.
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(blocker / "cache"))
    built = []

    def builder():
        built.append(libcache.configured_dir())
        return _tiny("fallback")

    with pytest.warns(libcache.CacheWarning, match=r"cannot be written .* using .*mixopt-cache-"):
        lib = compiled.load_or_build("tiny_fallback", (), [], builder)
    assert lib.path.parent == libcache.fallback_dir() and lib.path.parent.is_relative_to(tmp_path / "tmp")
    assert libcache.check(lib.path) is None and len(built) == 1


def test_the_writability_check_fails_on_a_path_under_a_file(tmp_path):
    f = tmp_path / "f"
    f.write_text("")
    assert libcache.unwritable_reason(f / "sub") is not None
    assert libcache.unwritable_reason(tmp_path / "ok" / "sub") is None


def test_a_failing_compiler_names_cc(cache, monkeypatch):
    monkeypatch.setenv("CC", "false")
    with pytest.raises(RuntimeError, match=r"(?s)exit 1.*set CC to a working C compiler.*compiled=False") as e:
        compiled.load_or_build("tiny_cc", (), [], lambda: _tiny("cc"))
    assert "'false'" in str(e.value)
    assert [p.name for p in cache.iterdir() if not p.name.endswith(".lock")] == []  # nothing half-built left


_WORKER = textwrap.dedent("""
    import sys, time
    import casadi as ca, numpy as np
    from mixopt.model import compiled
    counter = sys.argv[1]
    def builder():
        with open(counter, "a") as fh:
            fh.write("compiled\\n")
        time.sleep(2.0)  # hold the lock long enough for the other process to arrive
        x = ca.SX.sym("x", 2)
        return {"tiny_race": ca.Function("tiny_race", [x], [2 * x])}
    lib = compiled.load_or_build("tiny_race", (), [], builder)
    print(lib["tiny_race"](np.array([[1.0], [2.0]]))[0].ravel().tolist())
""")


def test_concurrent_builders_compile_once(cache, tmp_path):
    counter = tmp_path / "compiles.log"
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MIXOPT_CACHE_DIR": str(cache)}
    procs = [subprocess.Popen([sys.executable, "-c", _WORKER, str(counter)], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [o[1] for o in outs]
    assert [o[0].strip() for o in outs] == ["[2.0, 4.0]"] * 2
    assert counter.read_text().splitlines() == ["compiled"]  # one compile for two processes
    errs = "".join(o[1] for o in outs)
    assert errs.count("mixopt: compiling tiny_race_") == 1
    assert "waiting for another process to finish compiling tiny_race_" in errs
