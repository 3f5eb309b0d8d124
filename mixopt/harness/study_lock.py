"""One process per study folder: the lock :meth:`mixopt.harness.runner.Study.run` holds.

Two processes on the same study folder would both compute every pending run (each writes the
same files, the second one's work is wasted), and the start-up clean-up of half-written
temporary files could delete a file the other process is writing. So a study folder is
locked (``filelock``: an ``flock`` on ``<folder>/.lock``, released by the kernel when the
holder dies, so a killed process leaves no stale lock) for as long as a process runs its
study, and the holder's pid is written beside it (``<folder>/.lock.owner``) for the message
the second process gets.

The second process does not wait: it fails at once with :class:`StudyBusy`. Waiting would
block a command for as long as the other study takes (hours for a full one) without a word,
and once the wait ended there would be nothing left to compute; failing says at once what is
going on, and the user chooses (wait and rerun, which then reuses every run, or another
``--out``).
"""

from __future__ import annotations

import os
import re
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from filelock import FileLock, Timeout

from ..model.orphans import pid_alive

LOCK = ".lock"
OWNER = ".lock.owner"

#: the process id that :func:`mixopt.harness.io.atomic_write` puts into a temporary file's name
#: (``.<name>.<pid>.<random>.tmp``)
_TMP_PID = re.compile(r"\.(\d+)\.[^.]+\.tmp$")


#: one FileLock per lock file in this process (re-entrancy needs the same object)
_LOCKS: dict[str, FileLock] = {}
_REGISTRY_LOCK = threading.Lock()


class StudyBusy(RuntimeError):
    """Another process holds the study folder's lock; the message is one line for the user."""

    def __init__(self, folder: Path, pid: int | None):
        self.folder, self.pid = folder, pid
        who = f" (pid {pid})" if pid is not None else ""
        super().__init__(f"study folder {folder} is in use by another process{who}; wait for it or use another --out")


def _owner(folder: Path) -> int | None:
    try:
        return int((folder / OWNER).read_text().strip())
    except (OSError, ValueError):
        return None


@contextmanager
def study_lock(folder: Path) -> Iterator[None]:
    """Hold ``folder``'s lock for the body; :class:`StudyBusy` at once if another process holds it.

    Re-entrant within a process (one ``FileLock`` object per lock file, kept in ``_LOCKS``), so a study whose
    ``run`` calls itself (the pool's retry) does not lock itself out."""
    with _REGISTRY_LOCK:
        lock = _LOCKS.setdefault(str(Path(folder).resolve() / LOCK), FileLock(folder / LOCK, timeout=0))
    try:
        lock.acquire()
    except Timeout:
        raise StudyBusy(folder, _owner(folder)) from None
    try:
        if lock.lock_counter == 1:
            (folder / OWNER).write_text(f"{os.getpid()}\n")
        yield
    finally:
        lock.release()


def remove_stale_temporaries(folder: Path) -> list[Path]:
    """Delete the half-written temporary files (``.*.tmp``) in ``folder`` whose writer is gone;
    the files deleted. Call it holding :func:`study_lock` (no other runner writes then).

    A temporary file whose name carries the pid of a live process other than this one is left
    alone: a writer that does not take the lock (another tool, an older version) may be in the
    middle of it. One without a pid in its name is stale under the lock."""
    gone = []
    for tmp in folder.glob(".*.tmp"):
        m = _TMP_PID.search(tmp.name)
        if m is not None and int(m.group(1)) != os.getpid() and pid_alive(int(m.group(1))):
            continue
        tmp.unlink(missing_ok=True)
        gone.append(tmp)
    return gone


#: how many set-aside copies of one damaged run file are kept (the newest)
KEEP_DAMAGED = 5


def set_aside(path: Path) -> Path | None:
    """Rename the damaged file ``path`` to ``<name>.damaged-<time>-<pid>`` (kept for inspection,
    never read again; the newest :data:`KEEP_DAMAGED` copies of it stay) and return the new
    path; None if another process moved it first."""
    stamp = f"{time.strftime('%Y%m%dT%H%M%S')}.{time.time_ns() // 1000 % 10**6:06d}"  # two in a second differ
    aside = path.with_name(f"{path.name}.damaged-{stamp}-{os.getpid()}")
    try:
        os.replace(path, aside)
    except FileNotFoundError:
        return None
    prune_damaged(path)
    return aside


def prune_damaged(run_file: Path, keep: int = KEEP_DAMAGED) -> int:
    """Delete all but the newest ``keep`` set-aside copies ``<run file>.damaged-<time>-<pid>``
    of ``run_file``; how many were deleted. Newest by the time in the name (when the copy was
    set aside; the file's own mtime is the damaged file's)."""
    copies = sorted(run_file.parent.glob(f"{run_file.name}.damaged-*"), key=_aside_order, reverse=True)
    for old in copies[keep:]:
        old.unlink(missing_ok=True)
    return max(0, len(copies) - keep)


def _aside_order(p: Path) -> tuple[str, float]:
    stamp = p.name.rsplit(".damaged-", 1)[1]
    try:
        ctime = p.stat().st_ctime  # the rename: two copies set aside within one second
    except OSError:
        ctime = time.time()
    return stamp.split("-")[0], ctime
