"""A folder of compiled libraries that checks itself before anything is loaded from it.

Each library ``<key>.so`` has a checksum file ``<key>.so.sha256`` beside it (``sha256sum``
format: the digest and the library's file name), written after the library has been renamed
into place. A library is loaded only if its checksum matches: loading a truncated or foreign
shared object crashes Python (a bus error or segfault) with no message, so the check must
come first. A file that fails the check is moved aside (renamed ``<key>.so.bad-<time>``, kept
for inspection, the newest :data:`KEEP_QUARANTINED` of each library) and rebuilt, with one
warning naming it. A build's temporary ``.<key>.<owner>.so.tmp`` carries its owner
(:func:`mixopt.model.orphans.owner_tag`); those of dead builders are removed before a build.

Builders of one key take a file lock (``<key>.so.lock``, the ``filelock`` package), so
processes that start together (pool workers, pytest-xdist) compile each library once: the
others wait, then load what the first one built. A cache folder that cannot be written falls
back to a per-user temporary folder, with a warning, and this is checked before the build, not
after it.

The folder is ``$MIXOPT_CACHE_DIR`` or ``~/.cache/mixopt``.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path

from filelock import FileLock, Timeout

from . import orphans

CHECKSUM_SUFFIX = ".sha256"
#: set-aside copies kept per library (the newest); older ones are deleted
KEEP_QUARANTINED = 3


class CacheWarning(UserWarning):
    """A cached library was rejected, or the cache folder could not be used."""


def configured_dir() -> Path:
    """The cache folder asked for: ``$MIXOPT_CACHE_DIR``, else ``~/.cache/mixopt`` (maybe absent)."""
    return Path(os.environ.get("MIXOPT_CACHE_DIR") or Path.home() / ".cache" / "mixopt")


def fallback_dir() -> Path:
    """The per-user temporary folder used when the configured one cannot be written."""
    return Path(tempfile.gettempdir()) / f"mixopt-cache-{os.getuid() if hasattr(os, 'getuid') else 'user'}"


def unwritable_reason(d: Path) -> str | None:
    """Why files cannot be created in ``d`` (created if missing), or None if they can.

    Tries to create a file rather than reading permission bits: as root the bits say yes on a
    read-only mount, and a path under a regular file fails only when used."""
    try:
        d.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=d, prefix=".write-probe-")
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        return f"{type(e).__name__}: {e.strerror or e}"
    return None


def cache_dir() -> Path:
    """A writable cache folder: the configured one, else :func:`fallback_dir` with a warning."""
    d = configured_dir()
    reason = unwritable_reason(d)
    if reason is None:
        return d
    fb = fallback_dir()
    fb_reason = unwritable_reason(fb)
    if fb_reason is not None:
        raise PermissionError(f"mixopt cache folder {d} cannot be written ({reason}), nor can the fallback {fb} "
                              f"({fb_reason}); set MIXOPT_CACHE_DIR to a writable folder")
    warnings.warn(f"mixopt: cache folder {d} cannot be written ({reason}); using {fb} instead "
                  f"(set MIXOPT_CACHE_DIR to a writable folder to keep compiled libraries)", CacheWarning,
                  stacklevel=3)
    return fb


def checksum_path(so: Path) -> Path:
    return so.with_name(so.name + CHECKSUM_SUFFIX)


def digest(path: Path) -> str:
    """SHA-256 of a file's content (hex)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def check(so: Path) -> str | None:
    """Why the library ``so`` must not be loaded, or None if its checksum file vouches for it.

    A missing library gives ``"missing"``."""
    if not so.exists():
        return "missing"
    try:
        recorded = checksum_path(so).read_text().split()
    except OSError:
        return f"it has no checksum file {checksum_path(so).name}"
    if len(recorded) != 2 or recorded[1] != so.name:
        return f"its checksum file {checksum_path(so).name} names another file: {' '.join(recorded)[:120]!r}"
    actual = digest(so)
    if actual != recorded[0]:
        return f"its content hash {actual[:12]}... does not match the recorded {recorded[0][:12]}..."
    return None


def quarantine(so: Path, reason: str) -> Path | None:
    """Move a rejected library (and its checksum file) aside, with one warning; the new name."""
    stamp = time.strftime("%Y%m%dT%H%M%S")
    moved = so.with_name(f"{so.name}.bad-{stamp}-{os.getpid()}")
    dest: Path | None = moved
    try:
        os.replace(so, moved)
    except FileNotFoundError:  # another process moved it first
        dest = None
    with contextlib.suppress(FileNotFoundError):  # a library written without its checksum file
        os.replace(checksum_path(so), dest.with_name(dest.name + CHECKSUM_SUFFIX) if dest else checksum_path(so))
    if dest is not None:
        prune_quarantined(so)
        warnings.warn(f"mixopt: cached library {so} was rejected because {reason}; moved it to {dest.name} "
                      f"and rebuilding it", CacheWarning, stacklevel=3)
    return dest


def prune_quarantined(so: Path, keep: int = KEEP_QUARANTINED) -> list[Path]:
    """Delete all but the newest ``keep`` set-aside copies ``<key>.so.bad-<time>-<pid>`` of
    ``so`` (and their checksum files); the deleted."""
    copies = sorted((p for p in so.parent.glob(f"{so.name}.bad-*") if not p.name.endswith(CHECKSUM_SUFFIX)),
                    key=lambda p: (p.name.split(".bad-", 1)[1].split("-")[0], p.stat().st_ctime), reverse=True)
    gone = []
    for old in copies[keep:]:
        for f in (old, old.with_name(old.name + CHECKSUM_SUFFIX)):
            with contextlib.suppress(FileNotFoundError):
                f.unlink()
                gone.append(f)
    return gone


def _write_atomic(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    with os.fdopen(fd, "wb") as fh:
        fh.write(data)
    os.chmod(tmp, 0o644)
    os.replace(tmp, path)


def ensure(key: str, build: Callable[[Path], None], *, what: str = "") -> Path:
    """The verified library file ``<key>.so``, built first if it is missing or fails its check.

    Parameters
    ----------
    key : str - the library's cache key (its file name without ``.so``)
    build : callable - ``build(out)`` writes the shared library to the path ``out``
    what : str - a few words for the progress line (e.g. "the evaluation model, about a minute")

    Returns
    -------
    Path of a library whose checksum matches; it may be in :func:`fallback_dir`.
    """
    so = configured_dir() / f"{key}.so"
    if check(so) is None:  # the common case: no lock, no write access needed
        return so
    d = cache_dir()
    so = d / f"{key}.so"
    lock = FileLock(str(so) + ".lock")
    try:
        lock.acquire(timeout=0)
    except Timeout:
        print(f"mixopt: waiting for another process to finish compiling {key}...", file=sys.stderr, flush=True)
        lock.acquire()
    try:
        reason = check(so)
        if reason is None:  # built by the process we waited for
            return so
        if reason != "missing":
            quarantine(so, reason)
        note = f" ({what})" if what else ""
        print(f"mixopt: compiling {key} into {d}{note}...", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        orphans.remove_stale(d, ".*.so.tmp")  # of builders killed mid-build (never a live one's)
        fd, tmp = tempfile.mkstemp(dir=d, prefix=f".{key}.{orphans.owner_tag()}.", suffix=".so.tmp")
        os.close(fd)
        try:
            build(Path(tmp))
            os.chmod(tmp, 0o755)  # mkstemp made it private; a shared cache is read by other users
            hexdigest = digest(Path(tmp))
            os.replace(tmp, so)
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        # Written after the rename: a checksum file always vouches for a complete library.
        _write_atomic(checksum_path(so), f"{hexdigest}  {so.name}\n".encode())
        print(f"mixopt: compiled {key} in {time.perf_counter() - t0:.0f} s", file=sys.stderr, flush=True)
        return so
    finally:
        lock.release()
