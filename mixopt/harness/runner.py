"""Layer 7: a resumable, parallel runner of independent optimiser runs.

A *study* is a list of :class:`Task` (method, run index, seed, options). Each finished run is
written at once to its own JSON file in the study folder (temporary file, then rename); a
rerun of the same study skips the files that exist. The folder's name is a hash of the
study's settings, so a changed setting never mixes with old runs. Each run file carries the
code version of its method (:func:`~mixopt.harness.code_versions.method_version`: its module,
the optimiser kit, the problem), and a run whose version is not its method's current one is not
a run of this code: a rerun recomputes it (and replaces its file), and keeps the runs of every
method whose code did not change. Runs execute serially, in a process pool (default) or on a
Dask cluster; the result of a run depends only on its task, so every schedule gives the same
files.

A worker that raises is recorded as a failed run (status ``STATUS_ERROR`` with the error);
a worker process that dies loses only the runs in flight, which are retried once in a new
pool and otherwise recorded as failed. A failed run is not finished: a rerun retries it. A
damaged run file (empty, truncated, not a run record) is named in a warning, renamed aside
to ``<name>.json.damaged-<time>`` (kept for inspection, never read again) and rerun.

Ctrl-C (``KeyboardInterrupt``) cancels the queued runs at once and terminates the worker
processes, so the runs in flight are cancelled too (their partial work is lost: an optimiser
run cannot be checkpointed halfway); every finished run is already on disk and is kept. The
workers ignore SIGINT themselves (the parent decides) and die with their parent: on Linux
the kernel sends them SIGKILL when it exits (``PR_SET_PDEATHSIG``), elsewhere a watchdog
thread polls the parent's pid.
"""

from __future__ import annotations

import contextlib
import ctypes
import hashlib
import json
import multiprocessing
import os
import signal
import sys
import threading
import time
import traceback
import warnings
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..optimisers import run
from .cluster import SchedulerLost, is_connection_error, quiet_client_log
from .code_versions import method_version, study_code_version
from .io import atomic_write
from .records import CODE_VERSION, failed_record, ok, record_error, run_name, with_task_identity
from .records import missing as missing_runs
from .siblings import Siblings
from .study_lock import remove_stale_temporaries, set_aside, study_lock


@dataclass(frozen=True)
class Task:
    """One optimiser run of a study."""

    method: str
    run: int
    seed: int
    budget: int
    options: dict = field(default_factory=dict)
    problem: dict = field(default_factory=dict)  # keyword arguments of the problem factory

    @property
    def name(self) -> str:
        return run_name(self.method, self.run)


def code_version() -> str:
    """The code version of a whole study, every optimiser and the problem
    (:func:`~mixopt.harness.code_versions.study_code_version`): the header of a study document.
    Whether a finished run is reused is decided by its method's version (:meth:`Study.version`);
    the studies' own analysis and figure code is in neither, so editing a report never
    invalidates finished runs."""
    return study_code_version()


def task_seed(base_seed: int, method: str, run: int) -> int:
    """Independent, reproducible seed of one run (SeedSequence over the study seed, method, run)."""
    words = [int(base_seed), run, *method.encode()]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0] % (2**63 - 1))


def study_key(settings: dict) -> str:
    """The study folder's name: a hash of the settings (the code versions are the runs', not the folder's)."""
    blob = json.dumps(settings, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def write_atomic(path: Path, data: dict) -> None:
    atomic_write(path, json.dumps(data))


def _parse(data: bytes, task: Task) -> tuple[dict, str | None]:
    """``(record, None)`` for the bytes of a run file of ``task``, else ``({}, why)``."""
    try:
        rec = json.loads(data.decode("utf-8"))
        why = record_error(rec)
        if why is None and not (isinstance(rec.get("task"), dict) and Task(**rec["task"]).name == task.name):
            why = "not a run record of this task"
    except (ValueError, TypeError) as e:  # UnicodeDecodeError is a ValueError
        return {}, f"{type(e).__name__}: {e}"
    return (with_task_identity(rec, rec["task"]), None) if why is None else ({}, why)


_PROBLEMS: dict = {}
#: one JSON line per Study.run in the study folder (not ``*.json``: it is no run file)
INVOCATIONS = "invocations.jsonl"


def execute(task: Task, factory: Callable) -> dict:
    """Run one task in this process (the problem is built once per process and reused).

    Whatever the method does, the result is a record of this task: an exception, a
    ``SystemExit`` or a ``KeyboardInterrupt`` of the method's own (not the user's Ctrl-C, see
    :func:`user_interrupted`) is a failed run, and so is a record that fails
    :func:`~mixopt.harness.records.record_error` (a NaN fitness, an empty history): its record
    is :func:`~mixopt.harness.records.failed_record`'s. The record's ``method`` is the task's
    (:func:`~mixopt.harness.records.with_task_identity`)."""
    key = (factory.__module__, factory.__qualname__, json.dumps(task.problem, sort_keys=True))
    t0 = time.perf_counter()
    try:
        if key not in _PROBLEMS:
            _PROBLEMS[key] = factory(**task.problem)
        rec = run(_PROBLEMS[key], task.method, budget=task.budget, rng=task.seed, **task.options).to_json()
        why = record_error(rec)
        if why is not None:
            rec = _failure(task, f"the method returned an invalid run record: {why}", t0, rejected=rec)
    except KeyboardInterrupt:
        if user_interrupted():
            raise
        rec = _failure(task, "KeyboardInterrupt raised by the method (not a Ctrl-C of the study)", t0)
    except SystemExit as e:  # a plug-in's sys.exit() must not end the study
        rec = _failure(task, f"SystemExit({e.code!r}) raised by the method", t0)
    except Exception as e:  # noqa: BLE001 - a failed run is recorded, the study goes on
        rec = _failure(task, f"{type(e).__name__}: {e}", t0)
    rec["task"] = asdict(task)
    return with_task_identity(rec, rec["task"])


def _failure(task: Task, message: str, t0: float, rejected: dict | None = None) -> dict:
    """The failed run of ``task`` after ``t0`` (inside an ``except``: with its traceback)."""
    tb = traceback.format_exc(limit=20) if sys.exc_info()[0] is not None else None
    return failed_record(asdict(task), message, wall_time_s=time.perf_counter() - t0, traceback=tb, rejected=rejected)


#: set by the SIGINT handler :meth:`Study.run` installs: the user pressed Ctrl-C
_SIGINT = threading.Event()


def user_interrupted() -> bool:
    """Whether a ``KeyboardInterrupt`` caught now is the user's Ctrl-C. In a pool worker
    (SIGINT ignored) it never is: the method raised it. Under the handler of :meth:`Study.run`
    it is if that handler saw SIGINT. Elsewhere it cannot be told apart, and is taken as the
    user's."""
    handler = signal.getsignal(signal.SIGINT)
    if handler == signal.SIG_IGN:
        return False
    return _SIGINT.is_set() if handler is _on_sigint else True


def _on_sigint(signum, frame) -> None:
    _SIGINT.set()
    raise KeyboardInterrupt


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def _worker_init(parent: int) -> None:
    """Pool worker set-up: leave SIGINT to the parent, and die when the parent dies."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    armed = False
    if sys.platform.startswith("linux"):
        try:
            armed = ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL) == 0
        except (OSError, AttributeError):
            armed = False
    if not armed:
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True, name="parent-watchdog").start()
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


def _watch_parent(parent: int, interval: float = 1.0) -> None:
    while os.getppid() == parent:
        time.sleep(interval)
    os._exit(1)


class Study:
    """A folder of run files for one set of settings."""

    def __init__(self, root: str | Path, settings: dict, tasks: Iterable[Task], factory: Callable, *,
                 composition: Iterable[str] = ()):
        """``composition``: the settings keys that say which runs the study holds (its method
        list, its runs per method), not how any one run is computed. A run this study lacks is
        then taken from a sibling study folder (same ``root``) whose settings differ only in
        those keys, whose run file is a finished run of the same task with this study's code
        version of its method (:class:`~mixopt.harness.siblings.Siblings`): reordering the
        methods, adding one or raising the runs keeps every finished run. Without
        ``composition`` only a folder of an older runner with the same settings is a sibling."""
        self.settings = settings
        self.key = study_key(settings)
        self.folder = Path(root) / self.key
        self.composition = frozenset(composition)
        self._versions: dict[str, str] = {}
        self._siblings = Siblings(self.folder, settings, self.composition, self.version)
        self.tasks = list(tasks)
        self._stored = 0  # runs stored by this object's run() calls (computed, not reused)
        self.factory = factory
        names = [t.name for t in self.tasks]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise ValueError(f"a study lists the same run twice: {dup}")

    def path(self, task: Task) -> Path:
        return self.folder / f"{task.name}.json"

    def version(self, method: str) -> str:
        """The code version of ``method``'s runs in this study
        (:func:`~mixopt.harness.code_versions.method_version` with the study's problem factory),
        hashed once per study object: a run file holding another version is not a run of this code."""
        if method not in self._versions:
            self._versions[method] = method_version(method, self.factory)
        return self._versions[method]

    def load(self, task: Task) -> dict | None:
        """The record of ``task``'s run file; None if there is none, or if it was run by other code
        than today's (its method's code version differs: the file stays until the rerun replaces
        it), unless a sibling folder supplies the run (see ``composition``). A damaged file (not
        UTF-8 JSON, not a run record, another task's, or a finished record that lacks what the
        analyses read: :func:`~mixopt.harness.records.record_error`) is renamed aside with a
        warning naming it, and counts as no file."""
        p = self.path(task)
        try:
            data = p.read_bytes()
        except FileNotFoundError:
            data = None
        if data is not None:
            rec, why = _parse(data, task)
            if why is None:
                if rec.get(CODE_VERSION) == self.version(task.method):
                    return rec
            else:
                self._set_aside(p, data, why)
                return None
        donor = self._siblings.supply(asdict(task), task.name)
        if donor is None:
            return None
        self.folder.mkdir(parents=True, exist_ok=True)
        atomic_write(p, donor.decode("utf-8"))
        return _parse(donor, task)[0]

    def _set_aside(self, p: Path, data: bytes, why: str) -> None:
        aside = set_aside(p)
        if aside is not None:  # None: another process moved it first
            warnings.warn(f"damaged run file {p} ({len(data)} bytes; {why}) moved to {aside.name}; the run will be "
                          "redone", RuntimeWarning, stacklevel=3)

    def pending(self) -> list[Task]:
        """Tasks without a finished run of today's code: no run file, a damaged one, one of other
        code, or a failed run."""
        out = []
        for t in self.tasks:
            rec = self.load(t)
            if rec is None or not ok(rec):
                out.append(t)
        return out

    def results(self) -> list[dict]:
        """The records of every run of today's code on disk, finished or failed (damaged files set aside)."""
        return [rec for t in self.tasks if (rec := self.load(t)) is not None]

    def missing(self) -> dict[str, str]:
        """Runs of the study with no finished result, name -> why (no file, or the error):
        :func:`~mixopt.harness.records.missing` over its tasks."""
        return missing_runs([t.name for t in self.tasks], self.results())

    def _store(self, rec: dict) -> None:
        task = Task(**rec["task"])
        write_atomic(self.path(task), {**rec, CODE_VERSION: self.version(task.method)})
        self._stored += 1

    def invocations(self) -> list[dict]:
        """Every :meth:`run` of this study so far, oldest first: its wall time, the runs it
        computed (the others it found on disk), its jobs and when it ended (one JSON line each
        in ``invocations.jsonl``; a line that does not parse is skipped)."""
        out: list[dict] = []
        try:  # a byte that is not UTF-8 spoils its line only
            lines = (self.folder / INVOCATIONS).read_bytes().decode("utf-8", errors="replace").splitlines()
        except FileNotFoundError:
            return out
        for line in lines:
            try:
                rec = json.loads(line)
            except ValueError:
                continue
            if isinstance(rec, dict) and {"wall_time_s", "runs_computed"} <= set(rec):
                out.append(rec)
        return out

    def timing(self) -> dict:
        """What the study's runs cost: ``compute_time_s``, the sum of the runs' own wall times
        (whichever invocation ran them), and ``computing_wall_time_s``, the summed wall time of
        the invocations that computed at least one run (None when none is recorded: the runs
        predate ``invocations.jsonl``). A run reused from disk costs this invocation nothing,
        so neither number is the wall time of an invocation that only reused runs."""
        recs = self.results()
        computing = [i for i in self.invocations() if i["runs_computed"] > 0]
        return {"compute_time_s": float(sum(r.get("wall_time_s") or 0.0 for r in recs)), "runs": len(recs),
                "computing_wall_time_s": float(sum(i["wall_time_s"] for i in computing)) if computing else None,
                "computing_invocations": len(computing)}

    def run(self, *, jobs: int = 1, scheduler: str | None = None, progress: bool = True) -> list[dict]:
        """Execute the pending tasks (failed runs included) and return every result on disk.

        ``KeyboardInterrupt`` propagates after the queued and in-flight runs are cancelled;
        the finished ones are on disk already. The study folder is locked for the call
        (:func:`~mixopt.harness.study_lock.study_lock`): a second process on the same folder
        gets :class:`~mixopt.harness.study_lock.StudyBusy` at once, and computes nothing. A
        Dask scheduler lost mid-study gives :class:`~mixopt.harness.cluster.SchedulerLost`; the
        finished runs are kept."""
        self.folder.mkdir(parents=True, exist_ok=True)
        with study_lock(self.folder):
            return self._run_locked(jobs, scheduler, progress)

    def _run_locked(self, jobs: int, scheduler: str | None, progress: bool) -> list[dict]:
        if not (self.folder / "settings.json").exists():
            write_atomic(self.folder / "settings.json", {"settings": self.settings})
        remove_stale_temporaries(self.folder)  # half-written files of runs that were in flight
        todo = self.pending()
        bar = _progress(len(self.tasks), len(self.tasks) - len(todo), progress)
        t0, stored0 = time.perf_counter(), self._stored
        previous = _watch_sigint()
        try:
            if scheduler:
                self._run_dask(todo, scheduler, bar)
            elif jobs <= 1:
                for t in todo:
                    self._store(execute(t, self.factory))
                    bar.update(1)
            else:
                self._run_pool(todo, jobs, bar)
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
            bar.close()
            # appended even when interrupted: the runs stored so far cost this much wall time
            self._log_invocation({"wall_time_s": time.perf_counter() - t0, "runs_computed": self._stored - stored0,
                                  "runs_reused": len(self.tasks) - len(todo), "jobs": jobs, "scheduler": scheduler,
                                  "ended": time.strftime("%Y-%m-%dT%H:%M:%S%z")})
        return self.results()

    def _log_invocation(self, line: dict) -> None:
        """Append ``line`` to ``invocations.jsonl``. The log is a record of timings, not of
        results: if it cannot be written (a full disk) it is left as it was, and the error that
        stopped the study is the one the caller sees (a warning says so if none did)."""
        path = self.folder / INVOCATIONS
        size = path.stat().st_size if path.exists() else None
        try:
            with open(path, "ab") as fh:
                lead = b"\n" if size and _last_byte(path) != b"\n" else b""  # a line spoilt by a damaged end
                fh.write(lead + (json.dumps(line) + "\n").encode())
        except OSError as e:
            try:  # no half-written line left behind (and no empty file where there was none)
                if size is None:
                    path.unlink(missing_ok=True)
                else:
                    os.truncate(path, size)
            except OSError:
                pass
            if e.__context__ is None:  # no error of the study's own is on its way to the caller: say it here
                warnings.warn(f"could not log this invocation in {path} ({e.strerror or e})", RuntimeWarning,
                              stacklevel=3)

    def _run_pool(self, todo: list[Task], jobs: int, bar, retried: bool = False) -> None:
        lost: list[Task] = []
        others = {p.pid for p in multiprocessing.active_children()}  # not ours to stop
        pool = ProcessPoolExecutor(max_workers=jobs, initializer=_worker_init, initargs=(os.getpid(),))
        try:
            futures = {pool.submit(execute, t, self.factory): t for t in todo}
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for f in done:
                    try:
                        self._store(f.result())
                        bar.update(1)
                    except BrokenProcessPool:
                        lost.append(futures[f])
        except BaseException:  # Ctrl-C (or a failure to store): cancel the queue, stop the workers
            pool.shutdown(wait=False, cancel_futures=True)
            for proc in multiprocessing.active_children():
                if proc.pid not in others:
                    proc.terminate()
            raise
        pool.shutdown(wait=True)
        if lost and not retried:
            self._run_pool(lost, jobs, bar, retried=True)
        elif lost:
            for t in lost:
                self._store(failed_record(asdict(t), "worker process died (twice)"))
                bar.update(1)

    def _run_dask(self, todo: list[Task], address: str, bar) -> None:
        from distributed import Client, as_completed

        with quiet_client_log(), Client(address, timeout="10s") as client:
            futures = client.map(execute, todo, factory=self.factory, pure=False)
            try:
                for f in as_completed(futures):
                    try:
                        rec = f.result()
                    except Exception as e:  # execute() returns a record for any failure of a run: this is the cluster's
                        if client.status != "running" or f.status == "cancelled" or is_connection_error(e):
                            raise SchedulerLost(address, e) from e
                        raise
                    self._store(rec)
                    bar.update(1)
            except BaseException:
                with contextlib.suppress(Exception):  # a scheduler that is gone cannot cancel anything
                    client.cancel(futures)
                raise


def _last_byte(path: Path) -> bytes:
    with open(path, "rb") as fh:
        fh.seek(-1, os.SEEK_END)
        return fh.read(1)


def _watch_sigint():
    """Install the SIGINT handler that marks a Ctrl-C as the user's (:func:`user_interrupted`)
    when Python's default one is in place in the main thread; the handler it replaced, or None."""
    _SIGINT.clear()
    if threading.current_thread() is not threading.main_thread() or \
            signal.getsignal(signal.SIGINT) is not signal.default_int_handler:
        return None
    return signal.signal(signal.SIGINT, _on_sigint)


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def _progress(total: int, initial: int, enabled: bool):
    if not enabled:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, unit="run", desc="runs", dynamic_ncols=True)
