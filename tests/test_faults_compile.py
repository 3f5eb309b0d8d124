"""Issue 33, MEDIUM 13: ``kill -9`` during a compile leaves no compiler running and no file
behind that the next build does not remove.

The compiler is stood in for by a script that starts a long ``sleep`` (as ``gcc`` starts
``cc1``) and waits: the test kills the Python process that runs the build, then looks for the
``sleep`` by its unique argument.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from test_faults import _wait_for

from mixopt.model import libcache, orphans

pytestmark = pytest.mark.skipif(os.name != "posix", reason="process groups and kill -9 are POSIX")

MARK = "313.25"  # the stand-in compiler's sleep: no other process sleeps this long

BUILD = """
import sys
from mixopt.model import compiled, libcache
key = sys.argv[1]
src = "double f(double x) { return 2.0 * x; }\\n"
libcache.ensure(key, lambda out: compiled.compile_c(src, key, out, flags=("-O0",)))
print("built")
"""


def _marked() -> list[int]:
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                args = (d / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if b"sleep" in args[0] and MARK.encode() in args:
                pids.append(int(d.name))
    return pids


@pytest.fixture
def folders(tmp_path, monkeypatch):
    cache, tmp = tmp_path / "cache", tmp_path / "tmp"
    cache.mkdir()
    tmp.mkdir()
    fake = tmp_path / "fakecc"
    fake.write_text(f"#!/bin/sh\nsleep {MARK} &\nwait\n")
    fake.chmod(0o755)
    env = {**os.environ, "MIXOPT_CACHE_DIR": str(cache), "TMPDIR": str(tmp)}
    monkeypatch.setenv("MIXOPT_CACHE_DIR", str(cache))
    return cache, tmp, fake, env


@pytest.mark.skipif(shutil.which("gcc") is None and shutil.which("cc") is None, reason="needs a C compiler")
def test_kill_9_during_a_compile_leaves_no_compiler_and_the_next_build_cleans_up(folders):
    cache, tmp, fake, env = folders
    key = "faultlib_0123456789abcdef"
    proc = subprocess.Popen([sys.executable, "-c", BUILD, key], env={**env, "CC": str(fake)},
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        assert _wait_for(lambda: bool(_marked()), 60), "the stand-in compiler never started"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    # the compiler (and what it started) dies with the process that ran it
    assert _wait_for(lambda: not _marked(), 10), f"orphan compiler processes left: {_marked()}"
    # what the killed build left: its temporary library and its scratch folder
    left_tmp = list(cache.glob(".*.so.tmp"))
    left_dirs = list(tmp.glob(f"{orphans.SCRATCH_PREFIX}*"))
    assert left_tmp and left_dirs, (left_tmp, left_dirs)
    assert all(f"pid{proc.pid}-" in p.name for p in left_tmp + left_dirs)
    # the next build (a real compiler) removes them and builds the library
    done = subprocess.run([sys.executable, "-c", BUILD, key], check=False, env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert not list(cache.glob(".*.so.tmp")), list(cache.glob(".*.so.tmp"))
    assert not list(tmp.glob(f"{orphans.SCRATCH_PREFIX}*")), list(tmp.glob("*"))
    assert libcache.check(cache / f"{key}.so") is None


def _dead_pid() -> int:
    p = subprocess.Popen(["true"])
    p.wait()
    return p.pid


def test_remove_stale_removes_dead_owners_files_only(tmp_path):
    dead, host = _dead_pid(), orphans.owner_tag().split("-", 1)[1]
    files = {
        "dead": tmp_path / f".k.pid{dead}-{host}.abc.so.tmp",
        "live": tmp_path / f".k.{orphans.owner_tag()}.abc.so.tmp",
        "other_host": tmp_path / f".k.pid{dead}-00000000.abc.so.tmp",
        "untagged_new": tmp_path / ".k.abc.so.tmp",
        "untagged_old": tmp_path / ".k.old.so.tmp",
    }
    for f in files.values():
        f.write_bytes(b"x")
    old = time.time() - 2 * orphans.LEGACY_AGE_S
    os.utime(files["untagged_old"], (old, old))
    if host == "00000000":
        pytest.skip("this host hashes to the other host's tag")
    removed = set(orphans.remove_stale(tmp_path, ".*.so.tmp"))
    assert removed == {files["dead"], files["untagged_old"]}
    assert all(files[k].exists() for k in ("live", "other_host", "untagged_new"))


def test_quarantined_copies_are_pruned_to_the_newest(tmp_path):
    so = tmp_path / "lib_0123.so"
    for k in range(6):
        bad = tmp_path / f"{so.name}.bad-20000101T0000{k:02d}-1"
        bad.write_bytes(b"x")
        (tmp_path / (bad.name + libcache.CHECKSUM_SUFFIX)).write_text("x")
    so.write_bytes(b"truncated")
    with pytest.warns(libcache.CacheWarning):
        libcache.quarantine(so, "a test")
    kept = sorted(p.name for p in tmp_path.glob("*.bad-*") if not p.name.endswith(libcache.CHECKSUM_SUFFIX))
    assert len(kept) == libcache.KEEP_QUARANTINED
    assert "bad-20000101T000005-1" in kept[-2]  # the newest old copy survives, the oldest do not
    assert not (tmp_path / f"{so.name}.bad-20000101T000000-1").exists()
    assert not (tmp_path / f"{so.name}.bad-20000101T000000-1{libcache.CHECKSUM_SUFFIX}").exists()


def test_run_tied_returns_what_run_returns():
    res = orphans.run_tied(["sh", "-c", "echo out; echo err >&2; exit 3"])
    assert (res.returncode, res.stdout, res.stderr) == (3, "out\n", "err\n")
