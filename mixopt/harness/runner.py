"""Layer 7: a resumable, parallel runner of independent optimiser runs.

A *study* is a list of :class:`Task` (method, run index, seed, options). Each finished run is
written at once to its own JSON file in the study folder (temporary file, then rename); a
rerun of the same study skips the files that exist. The folder's name is a hash of the
study's settings and the code version, so a changed setting or changed code never mixes
with old runs. Runs execute serially, in a process pool (default) or on a Dask cluster; the
result of a run depends only on its task, so every schedule gives the same files.

A worker that raises is recorded as a failed run (status ``STATUS_ERROR`` with the error);
a worker process that dies loses only the runs in flight, which are retried once in a new
pool and otherwise recorded as failed; Ctrl-C loses only the runs in flight.
"""

from __future__ import annotations

import hashlib
import json
import time
import traceback
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from .io import atomic_write
from ..optimisers import run
from ..optimisers.base import STATUS_ERROR
from ..spec.provenance import source_hash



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
        return f"{self.method}-{self.run:03d}"


#: what a run's numbers depend on: the optimisers (every module: they register by name) and
#: the default problem, with everything they import and their packages' data files (the
#: studies' own analysis and figure code is not among them: editing a report never
#: invalidates finished runs)
RUN_PACKAGES = ("mixopt.optimisers", "mixopt.problem")


def code_version() -> str:
    """Hash of every source and data file the runs depend on (:data:`RUN_PACKAGES`, followed
    through their imports by :func:`mixopt.spec.provenance.source_hash`)."""
    return source_hash((), packages=RUN_PACKAGES, with_package_data=True)


def task_seed(base_seed: int, method: str, run: int) -> int:
    """Independent, reproducible seed of one run (SeedSequence over the study seed, method, run)."""
    words = [int(base_seed), run, *method.encode()]
    return int(np.random.SeedSequence(words).generate_state(1, dtype=np.uint64)[0] % (2**63 - 1))


def study_key(settings: dict) -> str:
    blob = json.dumps({**settings, "code": code_version()}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def write_atomic(path: Path, data: dict) -> None:
    atomic_write(path, json.dumps(data))


_PROBLEMS: dict = {}


def execute(task: Task, factory: Callable) -> dict:
    """Run one task in this process (the problem is built once per process and reused)."""
    key = (factory.__module__, factory.__qualname__, json.dumps(task.problem, sort_keys=True))
    t0 = time.perf_counter()
    try:
        if key not in _PROBLEMS:
            _PROBLEMS[key] = factory(**task.problem)
        rec = run(_PROBLEMS[key], task.method, budget=task.budget, rng=task.seed, **task.options).to_json()
    except Exception as e:  # recorded, the study goes on
        rec = {"method": task.method, "seed": task.seed, "status": STATUS_ERROR, "success": False,
               "message": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc(limit=20),
               "wall_time_s": time.perf_counter() - t0}
    rec["task"] = asdict(task)
    return rec


class Study:
    """A folder of run files for one set of settings."""

    def __init__(self, root: str | Path, settings: dict, tasks: Iterable[Task], factory: Callable):
        self.settings = settings
        self.key = study_key(settings)
        self.folder = Path(root) / self.key
        self.tasks = list(tasks)
        self.factory = factory

    def path(self, task: Task) -> Path:
        return self.folder / f"{task.name}.json"

    def pending(self) -> list[Task]:
        return [t for t in self.tasks if not self.path(t).exists()]

    def results(self) -> list[dict]:
        out = []
        for t in self.tasks:
            p = self.path(t)
            if p.exists():
                out.append(json.loads(p.read_text()))
        return out

    def _store(self, rec: dict) -> None:
        write_atomic(self.folder / f"{Task(**rec['task']).name}.json", rec)

    def run(self, *, jobs: int = 1, scheduler: str | None = None, progress: bool = True) -> list[dict]:
        """Execute the pending tasks and return every result (finished before or now)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        if not (self.folder / "settings.json").exists():
            write_atomic(self.folder / "settings.json", {"settings": self.settings, "code": code_version()})
        for stale in self.folder.glob(".*.tmp"):  # half-written files of runs that were in flight
            stale.unlink(missing_ok=True)
        todo = self.pending()
        bar = _progress(len(self.tasks), len(self.tasks) - len(todo), progress)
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
            bar.close()
        return self.results()

    def _run_pool(self, todo: list[Task], jobs: int, bar, retried: bool = False) -> None:
        lost: list[Task] = []
        with ProcessPoolExecutor(max_workers=jobs) as pool:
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
        if lost and not retried:
            self._run_pool(lost, jobs, bar, retried=True)
        elif lost:
            for t in lost:
                self._store({"method": t.method, "seed": t.seed, "status": STATUS_ERROR, "success": False,
                             "message": "worker process died (twice)", "task": asdict(t)})
                bar.update(1)

    def _run_dask(self, todo: list[Task], address: str, bar) -> None:
        from distributed import Client, as_completed

        with Client(address, timeout="10s") as client:
            futures = client.map(execute, todo, factory=self.factory, pure=False)
            for f in as_completed(futures):
                self._store(f.result())
                bar.update(1)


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
