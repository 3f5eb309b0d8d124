"""Issue 33, MEDIUM 10 and 11 and LOW items of the study runner: two processes on one study
folder, a Dask scheduler killed mid-study, a host that is no Dask scheduler, damaged copies
that pile up.

Each test injects the fault and asserts what the user gets: one line, the finished runs kept.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from test_faults import _wait_for
from test_faults_compile import _dead_pid

from mixopt.commands.common import check_scheduler, run_interruptible
from mixopt.harness.runner import Study, Task, task_seed
from mixopt.harness.study_lock import KEEP_DAMAGED, StudyBusy, remove_stale_temporaries, study_lock
from mixopt.optimisers.testproblems import Sphere

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


class SlowSphere(Sphere):
    """The sphere, at 5 ms a design: a run of 400 evaluations takes about 2 s."""

    def evaluate(self, X):
        time.sleep(0.005 * np.atleast_2d(np.asarray(X, dtype=float)).shape[0])
        return super().evaluate(X)


def slow_sphere():
    return SlowSphere(3)


def slow_study(root: Path, runs: int = 6, budget: int = 400) -> Study:
    tasks = [Task("de", r, task_seed(9, "de", r), budget, {}, {}) for r in range(runs)]
    return Study(root, {"study": "faults-harness", "runs": runs, "budget": budget}, tasks, slow_sphere)


def _args(**kw) -> argparse.Namespace:
    return argparse.Namespace(**{"jobs": 1, "scheduler": None, "no_progress": True, **kw})


HOLD = """
import sys, time
from pathlib import Path
from mixopt.harness.study_lock import study_lock
with study_lock(Path(sys.argv[1])):
    print("held", flush=True)
    time.sleep(120)
"""


# -- MEDIUM 11: one process per study folder ---------------------------------------------------
def test_a_second_process_on_the_same_folder_gets_one_line_and_computes_nothing(tmp_path, capsys):
    st = slow_study(tmp_path / "study", runs=2)
    st.folder.mkdir(parents=True)
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(st.folder)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        theirs = st.folder / f".{st.path(st.tasks[0]).name}.{holder.pid}.abcdefgh.tmp"
        theirs.write_text("half a run")  # the other process is in the middle of writing it
        with pytest.raises(StudyBusy, match=f"in use by another process \\(pid {holder.pid}\\)"):
            st.run(progress=False)
        assert run_interruptible("compare", st, _args()) == 1
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "compare: error: study folder" in err[0] and str(holder.pid) in err[0], err
        assert theirs.exists(), "the other process's temporary file was deleted"
        assert not [p for p in st.folder.glob("*.json") if p.name != "settings.json"], "runs computed beside the holder"
    finally:
        holder.send_signal(signal.SIGKILL)
        holder.wait()
    # a killed holder leaves no stale lock: the next run takes it, and the dead writer's file goes
    recs = st.run(progress=False)
    assert len(recs) == 2 and all(r["success"] for r in recs)
    assert not theirs.exists()


def test_the_lock_is_reentrant_within_a_process(tmp_path):
    with study_lock(tmp_path), study_lock(tmp_path):
        pass
    with study_lock(tmp_path):  # released: taken again
        pass


def test_remove_stale_temporaries_spares_a_live_writer(tmp_path):
    live = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        files = {"live": tmp_path / f".a.json.{live.pid}.x1y2z3ab.tmp",
                 "dead": tmp_path / f".b.json.{_dead_pid()}.x1y2z3ab.tmp",
                 "mine": tmp_path / f".c.json.{os.getpid()}.x1y2z3ab.tmp",
                 "untagged": tmp_path / ".d.json.x1y2z3ab.tmp"}
        for f in files.values():
            f.write_text("x")
        gone = set(remove_stale_temporaries(tmp_path))
        assert gone == {files["dead"], files["mine"], files["untagged"]}
        assert files["live"].exists()
    finally:
        live.kill()
        live.wait()


def test_damaged_copies_are_pruned_to_the_newest(tmp_path):
    st = slow_study(tmp_path / "study", runs=1, budget=40)
    st.run(progress=False)
    p = st.path(st.tasks[0])
    for k in range(KEEP_DAMAGED + 3):
        p.write_text(f"{{ damaged {k}")
        with pytest.warns(RuntimeWarning, match="damaged run file"):
            assert st.load(st.tasks[0]) is None
    copies = sorted(p.parent.glob(f"{p.name}.damaged-*"))
    assert len(copies) == KEEP_DAMAGED
    kept = {c.read_text() for c in copies}
    assert f"{{ damaged {KEEP_DAMAGED + 2}" in kept and "{ damaged 0" not in kept


# -- MEDIUM 10: a Dask scheduler killed mid-study ------------------------------------------------
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


STUDY = """
import argparse, sys
sys.path.insert(0, {tests!r})
from pathlib import Path
from test_faults_harness import slow_study
from mixopt.commands.common import run_interruptible
st = slow_study(Path(sys.argv[1]))
args = argparse.Namespace(jobs=1, scheduler=sys.argv[2], no_progress=True)
out = run_interruptible("compare", st, args)
sys.exit(out if isinstance(out, int) else 0)
"""


def test_a_killed_dask_scheduler_gives_one_line_and_keeps_the_finished_runs(tmp_path):
    pytest.importorskip("distributed")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(TESTS), str(ROOT), os.environ.get("PYTHONPATH", "")])}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], **quiet)
    worker = None
    try:
        assert _wait_for(lambda: check_scheduler(addr) is None, 60), "the scheduler did not start"
        worker = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", addr, "--nthreads", "1",
                                   "--nworkers", "1", "--no-dashboard"], **quiet)
        folder = tmp_path / "study"
        study = subprocess.Popen([sys.executable, "-c", STUDY.format(tests=str(TESTS)), str(folder), addr],
                                 env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        assert _wait_for(lambda: len(list(folder.rglob("*.json"))) >= 2, 120), "no run finished"  # settings + 1 run
        sched.kill()
        sched.wait()
        try:
            out, err = study.communicate(timeout=120)
        finally:
            study.kill()
    finally:
        for p in (worker, sched):
            if p is not None and p.poll() is None:
                p.kill()
                p.wait()
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert study.returncode == 1, err
    assert "Traceback" not in err, err
    mine = [ln for ln in lines if ln.startswith("compare:")]
    assert len(mine) == 1 and "lost the Dask scheduler" in mine[0], err
    runs = [p for p in folder.rglob("*.json") if p.name != "settings.json"]
    assert runs and all(json.loads(p.read_text())["success"] for p in runs)


# -- LOW: a host that answers but is no Dask scheduler -------------------------------------------
def test_a_host_that_is_no_dask_scheduler_gets_one_line():
    pytest.importorskip("distributed")
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(1)
    port = srv.getsockname()[1]

    def answer():  # an HTTP-ish reply, which Dask would read as an 8-byte message length
        try:
            conn, _ = srv.accept()
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4)
            time.sleep(3)
            conn.close()
        except OSError:
            pass

    t = threading.Thread(target=answer, daemon=True)
    t.start()
    try:
        msg = check_scheduler(f"tcp://127.0.0.1:{port}")
    finally:
        srv.close()
    assert msg is not None and "\n" not in msg and "EiB" not in msg, msg


# -- LOW: outputs get the umask's mode, not mkstemp's 0600 ---------------------------------------
@pytest.mark.parametrize("mask", [0o022, 0o077])
def test_outputs_are_written_with_the_umask_mode(tmp_path, mask):
    from mixopt.harness.io import write_json

    old = os.umask(mask)
    try:
        p = write_json(tmp_path / "out.json", {"a": 1})
    finally:
        os.umask(old)
    assert p.stat().st_mode & 0o777 == 0o666 & ~mask


# -- LOW: another method list or more runs keeps every finished run ------------------------------
def fast_sphere():
    return Sphere(3)


def _composed(root: Path, methods: tuple[str, ...], runs: int, code_note: str = "") -> Study:
    tasks = [Task(m, r, task_seed(3, m, r), 400, {}, {}) for m in methods for r in range(runs)]
    settings = {"study": "composed", "methods": list(methods), "runs": runs, "budget": 400, "note": code_note}
    return Study(root, settings, tasks, fast_sphere, composition=("methods", "runs"))


def test_reordered_methods_and_more_runs_reuse_every_finished_run(tmp_path, monkeypatch):
    import mixopt.harness.runner as runner

    first = _composed(tmp_path, ("ga", "de"), 2)
    assert all(r["success"] for r in first.run(progress=False))
    computed: list[str] = []
    real = runner.execute

    def counting(task, factory):
        computed.append(task.name)
        return real(task, factory)

    monkeypatch.setattr(runner, "execute", counting)
    second = _composed(tmp_path, ("de", "pso", "ga"), 3)
    assert second.folder != first.folder
    recs = second.run(progress=False)
    assert sorted(computed) == ["de-002", "ga-002", "pso-000", "pso-001", "pso-002"]
    assert len(recs) == 9
    for t in first.tasks:  # the same record, byte for byte
        assert second.path(t).read_bytes() == first.path(t).read_bytes()
    # another setting that decides how a run is computed: nothing is shared
    computed.clear()
    third = _composed(tmp_path, ("ga", "de"), 2, code_note="other")
    third.run(progress=False)
    assert len(computed) == 4
    # and a study that declares no composition shares nothing either
    computed.clear()
    tasks = [Task(m, r, task_seed(3, m, r), 400, {}, {}) for m in ("ga",) for r in range(2)]
    plain = Study(tmp_path, {"study": "composed", "methods": ["ga"], "runs": 2, "budget": 400, "note": ""}, tasks,
                  fast_sphere)
    plain.run(progress=False)
    assert len(computed) == 2
