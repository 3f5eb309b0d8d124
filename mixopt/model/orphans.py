"""What a build leaves behind when its process is killed: compilers, temporary files, folders.

A ``kill -9`` of a process that is compiling gives it no chance to clean up. Two things
make that harmless:

* :func:`run_tied` runs a command (the C compiler) in its own process group, watched by a
  small shell that holds the read end of a pipe whose write end only this process has. When
  this process dies, however it dies, the pipe closes and the watcher kills the whole group:
  the compiler driver and the ``cc1`` / ``as`` / ``ld`` it started. (``PR_SET_PDEATHSIG``
  would reach only the driver, and ``cc1`` is the one that runs for minutes. The watcher's
  ``kill -KILL -<group>`` has no ``--``: dash, the usual ``/bin/sh``, refuses it.)
* Temporary files and folders carry their owner in their name (:func:`owner_tag`: the pid
  and a hash of the host name). :func:`remove_stale` removes those whose owner is a dead
  process on this host, and never those of a live one, so a concurrent builder's files are
  never touched. Files from before the tag (no owner in the name) are removed once a day old.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import re
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

_TAG = re.compile(r"pid(\d+)-([0-9a-f]{8})")
LEGACY_AGE_S = 86400.0  # untagged leftovers older than this are removed
SCRATCH_PREFIX = "mixopt_cg_"


def _host() -> str:
    return hashlib.sha256(socket.gethostname().encode()).hexdigest()[:8]


def owner_tag(pid: int | None = None) -> str:
    """``pid<pid>-<host hash>``: names a temporary file's owner (default: this process)."""
    return f"pid{os.getpid() if pid is None else pid}-{_host()}"


def pid_alive(pid: int) -> bool:
    """Whether a process ``pid`` exists on this host (another user's counts as alive)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def is_stale(path: Path, now: float | None = None) -> bool:
    """Whether ``path`` is a leftover: its owner is dead (or, untagged, it is a day old)."""
    m = _TAG.search(path.name)
    if m is None:
        try:
            return (now or time.time()) - path.lstat().st_mtime > LEGACY_AGE_S
        except OSError:
            return False
    return m.group(2) == _host() and not pid_alive(int(m.group(1)))


def remove_stale(folder: Path, pattern: str) -> list[Path]:
    """Remove the entries of ``folder`` matching the glob ``pattern`` that :func:`is_stale`; the removed."""
    removed = []
    for p in folder.glob(pattern):
        if not is_stale(p):
            continue
        with contextlib.suppress(OSError):  # gone already, or not ours to remove
            if p.is_dir() and not p.is_symlink():
                shutil.rmtree(p)
            else:
                p.unlink()
            removed.append(p)
    return removed


@contextlib.contextmanager
def scratch_dir() -> Iterator[str]:
    """A temporary folder ``mixopt_cg_<owner>_*`` for one build, after removing dead builders' ones."""
    tmp = Path(tempfile.gettempdir())
    remove_stale(tmp, f"{SCRATCH_PREFIX}*")
    with tempfile.TemporaryDirectory(prefix=f"{SCRATCH_PREFIX}{owner_tag()}_") as d:
        yield d


def _kill_group(pgid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, signal.SIGKILL)


def run_tied(cmd: Sequence[str]) -> subprocess.CompletedProcess:
    """``subprocess.run(cmd, capture_output=True, text=True)``, but the command and everything it
    starts are killed when this process dies or the call is interrupted (POSIX; elsewhere a
    plain run)."""
    if os.name != "posix" or not os.path.exists("/bin/sh"):
        return subprocess.run(list(cmd), check=False, capture_output=True, text=True)
    r, w = os.pipe()  # both ends close-on-exec: no other child inherits the write end
    try:
        # first the watcher (in its own session: a Ctrl-C in the terminal does not end it), then
        # the command; the watcher reads the command's group, then waits for "done" or for EOF
        watcher = subprocess.Popen(
            ["/bin/sh", "-c", 'read g; read x; [ "$x" = done ] || [ -z "$g" ] || kill -KILL "-$g" 2>/dev/null'],
            stdin=r, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    except BaseException:
        os.close(w)
        raise
    finally:
        os.close(r)
    proc = None
    try:
        proc = subprocess.Popen(list(cmd), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        os.write(w, f"{proc.pid}\n".encode())
        out, err = proc.communicate()
    except BaseException:
        if proc is not None:
            _kill_group(proc.pid)
            proc.wait()
        raise
    finally:
        with contextlib.suppress(OSError):
            os.write(w, b"done\n" if proc is not None else b"\ndone\n")
        os.close(w)
        with contextlib.suppress(subprocess.TimeoutExpired):
            watcher.wait(timeout=10)
    return subprocess.CompletedProcess(list(cmd), proc.returncode, out, err)
