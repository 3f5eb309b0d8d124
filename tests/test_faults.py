"""Fault injection (issue 13): failed runs, damaged run files, Ctrl-C, killed parents, bad
arguments, quick studies over committed results, a broken set-up, bad arm files.

Each test injects one fault and asserts what the user gets: no crash, no lost finished run,
no statistic computed from missing data, and the documented exit status. The studies are
tiny (textbook problems, or a stand-in for the optimiser run where only the harness is
under test) so the file runs in seconds.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest

import mixopt.harness.runner as runner
from benchmarks import compare as compare_cli
from mixopt.commands.common import QUICK_RESULTS, RESULTS, check_out, output_folder, quick_input_error
from mixopt.harness.records import failed_record, missing, ok, run_names
from mixopt.harness.runner import Study, Task, task_seed
from mixopt.optimisers.base import STATUS_ERROR
from mixopt.optimisers.testproblems import sphere
from mixopt.spec import SpecError
from mixopt.spec.config import load_arm
from mixopt.studies.compare import MissingRuns, analyse

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent


# -- helpers (module level: pool workers and child processes import them) ---------------------
def flaky_sphere(flag: str = ""):
    """The sphere problem, or an error while the file ``flag`` exists (a transient fault)."""
    if flag and Path(flag).exists():
        raise RuntimeError(f"injected fault ({flag} exists)")
    return sphere(3)


def sphere_study(root: Path, flag: str = "", runs: int = 2) -> Study:
    methods = ("ga", "de")
    tasks = [Task(m, r, task_seed(5, m, r), 200, {}, {"flag": flag}) for m in methods for r in range(runs)]
    return Study(root, {"study": "faults", "methods": list(methods), "runs": runs, "flag": flag}, tasks,
                 flaky_sphere)


def fake_record(task: Task, final: float = 0.7) -> dict:
    """A finished run record of the comparison's shape (what ``execute`` returns); its fitness is
    below F_ref, since a study fails when a run beats the reference."""
    nfev = np.linspace(100, task.budget, 10).astype(int)
    best = final - np.geomspace(0.2, 1e-6, 10)
    best[-1] = final
    return {"method": task.method, "seed": task.seed, "fitness": final, "fitness_raw": final, "feasible": True,
            "success": True, "status": 0, "nfev": task.budget, "njev": 0, "nit": 10, "wall_time_s": 0.01,
            "message": "", "x": [0.0],
            "objectives": {"mass_kg": 600.0, "stiffness_n_per_mm": 900.0, "strength_margin_mpa": 300.0,
                           "efficiency_pct": 60.0},
            "history": {"gen": list(range(10)), "nfev": nfev.tolist(), "best": best.tolist(),
                        "mean": (best - 0.1).tolist(), "extra": {}},
            "task": asdict(task)}


def failing_execute(task: Task, factory) -> dict:
    """Stand-in for ``runner.execute``: run 1 of every method fails, the others finish."""
    if task.run == 1:
        return failed_record(asdict(task), "RuntimeError: injected fault")
    return fake_record(task, 0.7 - 0.01 * task.run)


def healthy_execute(task: Task, factory) -> dict:
    return fake_record(task, 0.7 - 0.01 * task.run)


def slow_execute(task: Task, factory) -> dict:
    """Run 0 finishes at once; every other run takes a minute (what Ctrl-C must not wait for)."""
    time.sleep(0.1 if task.run == 0 else 60.0)
    return fake_record(task)


def _strip_times(rec: dict) -> dict:
    return {k: v for k, v in rec.items() if "wall_time" not in k and k != "eval_time_s"}


def _children(pid: int) -> list[int]:
    """Live (not zombie) child processes of ``pid``, from /proc."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# -- 1. runs that fail are not finished ------------------------------------------------------
def test_failed_runs_are_retried_by_a_rerun(tmp_path):
    flag = tmp_path / "fault"
    flag.touch()
    st = sphere_study(tmp_path / "runs", str(flag))
    recs = st.run(jobs=1, progress=False)
    assert len(recs) == 4 and all(r["status"] == STATUS_ERROR for r in recs)
    assert sorted(st.missing()) == sorted(t.name for t in st.tasks)
    assert all("injected fault" in why for why in st.missing().values())
    assert len(st.pending()) == 4  # failed runs are not finished
    flag.unlink()  # the fault is repaired
    again = sphere_study(tmp_path / "runs", str(flag))
    recs = again.run(jobs=1, progress=False)
    assert len(recs) == 4 and all(r["status"] != STATUS_ERROR for r in recs)
    assert again.missing() == {} and again.pending() == []


@pytest.mark.parametrize("damage", ["truncated", "empty", "braces", "other task"])
def test_a_damaged_run_file_is_named_quarantined_and_rerun(tmp_path, damage):
    st = sphere_study(tmp_path / "runs")
    ref = {r["task"]["method"] + str(r["task"]["run"]): _strip_times(r) for r in st.run(jobs=1, progress=False)}
    victim = st.path(st.tasks[1])
    good = {p.name: p.stat().st_mtime_ns for p in st.folder.glob("*-*.json") if p != victim}
    text = victim.read_text()
    victim.write_text({"truncated": text[: len(text) // 2], "empty": "", "braces": "{}",
                       "other task": st.path(st.tasks[0]).read_text()}[damage])
    again = sphere_study(tmp_path / "runs")
    with pytest.warns(RuntimeWarning, match=f"damaged run file .*{victim.name}"):
        recs = again.run(jobs=1, progress=False)
    aside = list(st.folder.glob(f"{victim.name}.damaged-*"))
    assert len(aside) == 1  # kept for inspection, not deleted
    for name, t in good.items():  # no finished run was recomputed
        assert (st.folder / name).stat().st_mtime_ns == t
    assert {r["task"]["method"] + str(r["task"]["run"]): _strip_times(r) for r in recs} == ref
    assert again.missing() == {}


def test_damaged_file_is_not_read_as_a_result(tmp_path):
    st = sphere_study(tmp_path / "runs")
    st.run(jobs=1, progress=False)
    st.path(st.tasks[0]).write_text("{trunc")
    with pytest.warns(RuntimeWarning, match="damaged run file"):
        assert len(st.results()) == 3
    assert list(st.missing()) == [st.tasks[0].name]


def test_analyse_refuses_missing_or_failed_runs():
    tasks = [Task("ga", r, r, 1000) for r in range(3)]
    settings = {"methods": ["ga"], "runs": 3, "budget": 1000, "seed": 1}
    recs = [failing_execute(t, None) for t in tasks]
    with pytest.raises(MissingRuns, match="ga-001") as e:
        analyse(recs, settings)
    assert e.value.missing == {"ga-001": "failed: RuntimeError: injected fault"}
    with pytest.raises(MissingRuns, match="ga-002"):
        analyse([healthy_execute(t, None) for t in tasks[:2]], settings)
    assert analyse([healthy_execute(t, None) for t in tasks], settings)["per_method"]["ga"]["runs"] == 3


def test_the_study_and_both_analyses_list_missing_runs_with_one_function(tmp_path, monkeypatch):
    """One ``missing`` and one ``ok`` (mixopt.harness.records) for the runner, the comparison and the league."""
    from mixopt.studies import league

    monkeypatch.setattr(runner, "execute", failing_execute)
    st = sphere_study(tmp_path / "runs")
    recs = [r for r in st.run(jobs=1, progress=False) if r["task"]["run"] == 1 or r["method"] == "ga"]  # no de-000
    assert [ok(r) for r in recs] == [True, False, False]
    why = "failed: RuntimeError: injected fault"
    want = {"ga-001": why, "de-000": "not run", "de-001": why}
    assert missing(run_names(["ga", "de"], 2), recs) == want
    assert st.missing() == {"ga-001": why, "de-001": why}
    with pytest.raises(MissingRuns) as e:
        analyse(recs, {"methods": ["ga", "de"], "runs": 2, "budget": 200})
    assert e.value.missing == want
    with pytest.raises(ValueError, match=r"^3 runs have no finished result \(ga-001, de-000, de-001\)"):
        league.analyse(recs, {"methods": ["ga", "de"], "runs": {"ga": 2, "de": 2}}, reference=None)


CLI_SMALL = ["--methods", "ga,pso", "--runs", "3", "--budget", "1000", "--jobs", "1", "--no-progress"]


def test_compare_exits_1_and_names_missing_runs_then_a_rerun_finishes(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(runner, "execute", failing_execute)
    assert compare_cli.main([*CLI_SMALL, "--out", str(tmp_path)]) == 1
    cap = capsys.readouterr()
    assert "ga-001: failed: RuntimeError: injected fault" in cap.err and "pso-001" in cap.err
    # no statistic, no verdict, no study document from missing data
    assert "median fitness" not in cap.out and "verdict" not in cap.out and "C9" not in cap.out
    assert not (tmp_path / "compare.json").exists()
    finished = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*-000.json")}
    assert len(finished) == 2
    # the fault is gone: the rerun redoes only the failed runs and reports
    monkeypatch.setattr(runner, "execute", healthy_execute)
    assert compare_cli.main([*CLI_SMALL, "--out", str(tmp_path)]) == 0
    cap = capsys.readouterr()
    assert "median fitness" in cap.out and "C9" in cap.out
    for p in (tmp_path / "runs").rglob("*-000.json"):
        assert p.stat().st_mtime_ns == finished[p.name]
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert len(doc["runs"]) == 6 and doc["quick"] is True


# -- 2. interruption -------------------------------------------------------------------------
_CHILD = """
import faulthandler, signal, sys
faulthandler.register(signal.SIGUSR1)  # the test dumps every thread's stack here if the child hangs
sys.path[:0] = [{tests!r}, {root!r}]
import test_faults, mixopt.harness.runner as runner
runner.execute = test_faults.slow_execute
from benchmarks.compare import main
sys.exit(main({argv!r}))
"""


def _start_compare(tmp_path: Path, jobs: int = 2) -> subprocess.Popen:
    argv = ["--methods", "ga", "--runs", "6", "--budget", "1000", "--jobs", str(jobs), "--no-progress",
            "--out", str(tmp_path)]
    code = _CHILD.format(tests=str(TESTS), root=str(ROOT), argv=argv)
    # SIGINT as a terminal gives it: an ignored SIGINT is inherited through exec, and a test
    # process (a pytest-xdist worker, after some library set it) may have it ignored
    return subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))


def _wait_for(cond, timeout: float) -> bool:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if cond():
            return True
        time.sleep(0.05)
    return cond()


def test_ctrl_c_cancels_queued_and_in_flight_runs_keeps_finished_ones_and_exits_130(tmp_path):
    proc = _start_compare(tmp_path)
    try:
        def first():
            return next((tmp_path / "runs").rglob("ga-000.json"), None)

        assert _wait_for(lambda: first() is not None and len(_children(proc.pid)) >= 2, 60), proc.stderr.read()
        saved = first().read_text()
        workers = _children(proc.pid)
        t0 = time.monotonic()
        proc.send_signal(signal.SIGINT)
        try:
            _, err = proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:  # say where it hangs: every thread's stack, then fail
            proc.send_signal(signal.SIGUSR1)
            time.sleep(1.0)
            proc.kill()
            _, err = proc.communicate(timeout=10)
            raise AssertionError(f"no exit 20 s after SIGINT; the child's threads:\n{err[-8000:]}") from None
        elapsed = time.monotonic() - t0
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert elapsed < 10  # the in-flight runs take 60 s: they were cancelled, not awaited
    assert "1 of 6 finished runs are saved" in err and "Traceback" not in err
    assert first().read_text() == saved  # the finished run is intact
    assert [p.name for p in (tmp_path / "runs").rglob("ga-*.json")] == ["ga-000.json"]
    assert _wait_for(lambda: not any(_alive(w) for w in workers), 5)


def test_workers_die_with_a_killed_parent(tmp_path):
    proc = _start_compare(tmp_path)
    try:
        assert _wait_for(lambda: len(_children(proc.pid)) >= 2, 60), proc.stderr.read()
        workers = _children(proc.pid)
        proc.kill()  # SIGKILL: the parent can do nothing about its workers
        proc.wait(10)
        assert _wait_for(lambda: not any(_alive(w) for w in workers), 5), [w for w in workers if _alive(w)]
    finally:
        proc.kill()
        for w in _children(proc.pid):  # only if the check failed: leave no orphan behind
            os.kill(w, signal.SIGKILL)


def test_worker_init_arms_the_parent_death_signal():
    """The kernel's record of the signal (``/proc/<pid>/status`` has no field for it, so ask
    ``prctl(PR_GET_PDEATHSIG)`` in a child that ran the initializer)."""
    code = (f"import ctypes, os, signal, sys; sys.path.insert(0, {str(ROOT)!r}); import mixopt.harness.runner as r; "
            "r._worker_init(os.getppid()); libc = ctypes.CDLL(None); v = ctypes.c_int(0); "
            "libc.prctl(2, ctypes.byref(v)); print(v.value, signal.getsignal(signal.SIGINT) == signal.SIG_IGN)")
    out = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    assert out.stdout.split() == [str(int(signal.SIGKILL)), "True"], out.stderr
    plain = subprocess.run([sys.executable, "-c", "import ctypes; v = ctypes.c_int(0); "
                            "ctypes.CDLL(None).prctl(2, ctypes.byref(v)); print(v.value)"],
                           check=False, capture_output=True, text=True, timeout=60)
    assert plain.stdout.split() == ["0"]  # without the initializer nothing is armed


# -- 3. committed results are safe -----------------------------------------------------------
def test_quick_goes_to_its_own_folder():
    assert output_folder(None, quick=True) == QUICK_RESULTS != RESULTS
    assert output_folder(None, quick=False) == RESULTS
    assert output_folder("elsewhere", quick=True) == Path("elsewhere")


def test_a_quick_study_never_overwrites_a_full_one(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(runner, "execute", healthy_execute)
    full = {"quick": False, "settings": {"runs": 20}}
    (tmp_path / "compare.json").write_text(json.dumps(full))
    assert compare_cli.main(["--quick", "--out", str(tmp_path), "--no-progress", "--jobs", "1"]) == 2
    assert "holds a full study" in capsys.readouterr().err
    assert json.loads((tmp_path / "compare.json").read_text()) == full
    assert not (tmp_path / "runs").exists()  # refused before any run


def test_readers_refuse_a_quick_study_unless_told(tmp_path):
    p = tmp_path / "compare.json"
    p.write_text(json.dumps({"quick": True}))
    assert "--allow-quick" in quick_input_error(p, allow_quick=False)
    assert quick_input_error(p, allow_quick=True) is None
    p.write_text(json.dumps({"quick": False}))
    assert quick_input_error(p, allow_quick=False) is None


def test_figures_command_skips_a_quick_comparison(tmp_path):
    (tmp_path / "compare.json").write_text(json.dumps({"quick": True}))
    cmd = [sys.executable, "-m", "benchmarks.figures", "--results", str(tmp_path)]
    res = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)
    assert res.returncode == 1 and "quick (smoke-test) study" in res.stdout, res.stdout + res.stderr
    assert not (tmp_path / "compare.md").exists()


def test_before_after_refuses_a_quick_comparison(tmp_path):
    (tmp_path / "compare.json").write_text(json.dumps({"quick": True}))
    cmd = [sys.executable, "-m", "benchmarks.before_after", "--out", str(tmp_path), "--optimised", "compare"]
    res = subprocess.run(cmd, cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)
    assert res.returncode == 2 and "--allow-quick" in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "before_after.json").exists()


# -- 4. arguments ----------------------------------------------------------------------------
@pytest.mark.parametrize("args,msg", [
    (["--seed", "-1"], "--seed must be >= 0, got -1"),
    (["--methods", "ga,pso,ga"], "--methods lists ['ga'] more than once"),
    (["--out", "{file}"], "is a file, not a folder"),
    (["--out", "{file}/sub"], "is not a writable folder"),
])
def test_bad_compare_arguments_exit_2_in_one_line_before_any_run(args, msg, tmp_path):
    (tmp_path / "f").write_text("x")
    args = [a.replace("{file}", str(tmp_path / "f")) for a in args]
    res = subprocess.run([sys.executable, "-m", "benchmarks.compare", "--out", str(tmp_path / "out"), *args],
                         cwd=ROOT, check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stderr
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0] and "Traceback" not in res.stderr
    assert not list(tmp_path.rglob("runs"))


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_unwritable_out_is_refused(tmp_path):
    d = tmp_path / "ro"
    d.mkdir()
    d.chmod(0o555)
    assert "not a writable folder" in check_out(d)


def test_jobs_default_follows_the_cpu_affinity():
    code = (f"import os, sys; sys.path.insert(0, {str(ROOT)!r}); os.sched_setaffinity(0, {{min(os.sched_getaffinity(0))}}); "
            "from benchmarks.compare import parser; print(parser().get_default('jobs'), os.cpu_count())")
    out = subprocess.run([sys.executable, "-c", code], check=False, capture_output=True, text=True, timeout=60)
    jobs, cpus = out.stdout.split()
    if int(cpus) == 1:
        pytest.skip("one CPU: the affinity and the CPU count cannot differ here")
    assert jobs == "1", out.stderr  # not os.cpu_count()


def test_a_study_refuses_duplicate_tasks(tmp_path):
    t = Task("ga", 0, 1, 200)
    with pytest.raises(ValueError, match="ga-000"):
        Study(tmp_path, {}, [t, t], flaky_sphere)


# -- 5. set-up -------------------------------------------------------------------------------
def _tasks_module(tmp_path, monkeypatch):
    sys.path.insert(0, str(ROOT))
    try:
        import tasks
    finally:
        sys.path.remove(str(ROOT))
    venv = tmp_path / ".venv"
    monkeypatch.setattr(tasks, "VENV", venv)
    monkeypatch.setattr(tasks, "PY", venv / "bin" / "python")
    monkeypatch.setattr(tasks, "STAMP", venv / ".mixopt-installed")
    monkeypatch.setattr(tasks, "PENDING", venv / ".mixopt-installing")
    return tasks


def test_tasks_refuses_an_old_python_before_creating_anything(tmp_path, monkeypatch, capsys):
    tasks = _tasks_module(tmp_path, monkeypatch)
    monkeypatch.setattr(tasks.sys, "version_info", (3, 10, 14, "final", 0))
    assert tasks.main(["test"]) == 2
    assert "Python 3.11 or newer" in capsys.readouterr().err
    assert not tasks.VENV.exists()


def test_tasks_finds_a_broken_venv(tmp_path, monkeypatch):
    tasks = _tasks_module(tmp_path, monkeypatch)
    assert tasks.venv_problem() is None  # no .venv: nothing to repair, it will be created
    tasks.PY.parent.mkdir(parents=True)
    assert "missing" in tasks.venv_problem()
    tasks.PY.write_text("#!/bin/sh\nexit 1\n")
    tasks.PY.chmod(0o755)
    assert "does not run" in tasks.venv_problem()
    tasks.PY.unlink()
    tasks.PY.symlink_to(sys.executable)
    assert tasks.venv_problem() is None
    tasks.PENDING.write_text("")  # an install that never finished
    assert "did not finish" in tasks.venv_problem()


def test_tasks_rebuilds_a_broken_venv(tmp_path, monkeypatch):
    tasks = _tasks_module(tmp_path, monkeypatch)
    tasks.PY.parent.mkdir(parents=True)
    (tasks.VENV / "leftover").write_text("from python3.10")
    tasks.PY.write_text("#!/bin/sh\nexit 1\n")
    tasks.PY.chmod(0o755)
    created, installs = [], []

    class FakeBuilder:
        def __init__(self, **kw):
            pass

        def create(self, path):
            created.append(Path(path))
            tasks.PY.parent.mkdir(parents=True)
            tasks.PY.symlink_to(sys.executable)

    monkeypatch.setattr(tasks.venv, "EnvBuilder", FakeBuilder)
    monkeypatch.setattr(tasks.subprocess, "check_call", lambda cmd, **kw: installs.append(cmd))
    tasks.bootstrap()
    assert created == [tasks.VENV] and not (tasks.VENV / "leftover").exists()
    assert installs and tasks.STAMP.read_text() == tasks._fingerprint() and not tasks.PENDING.exists()


def test_a_failed_install_leaves_no_stamp_and_is_redone(tmp_path, monkeypatch):
    tasks = _tasks_module(tmp_path, monkeypatch)
    tasks.PY.parent.mkdir(parents=True)
    tasks.PY.symlink_to(sys.executable)

    def fail(cmd, **kw):
        raise subprocess.CalledProcessError(1, cmd)

    monkeypatch.setattr(tasks.subprocess, "check_call", fail)
    with pytest.raises(subprocess.CalledProcessError):
        tasks.bootstrap()
    assert not tasks.STAMP.exists() and tasks.PENDING.exists()
    assert "did not finish" in tasks.venv_problem()


# -- 6. arm files ----------------------------------------------------------------------------
ARM = """
name = "one link"
[[link]]
name = "upper"
a_m = 1.0
mass_kg = {mass}
com_m = [-0.5, 0.0, 0.0]
inertia_kg_m2 = [0.1, 0.9, 0.9, 0.0, 0.0, 0.0]
"""


@pytest.mark.parametrize("mass,what", [("true", "True"), ('"10"', "'10'"), ("[1.0]", "[1.0]")])
def test_load_arm_rejects_booleans_and_strings_where_numbers_go(tmp_path, mass, what):
    p = tmp_path / "arm.toml"
    p.write_text(ARM.format(mass=mass))
    with pytest.raises(SpecError) as e:
        load_arm(p)
    msg = str(e.value)
    assert str(p) in msg and "mass_kg" in msg and what in msg


@pytest.mark.parametrize("line,field", [("a_m = false", "a_m"), ('alpha_deg = "90"', "alpha_deg"),
                                        ("com_m = [true, 0.0, 0.0]", "com_m")])
def test_load_arm_names_the_file_and_field_of_any_non_number(tmp_path, line, field):
    text = ARM.format(mass="10.0")
    key = line.split(" =")[0]
    text = "\n".join(line if ln.startswith(key + " ") else ln for ln in text.splitlines())
    if key not in ARM:
        text += "\n" + line
    p = tmp_path / "arm.toml"
    p.write_text(text)
    with pytest.raises(SpecError, match=field) as e:
        load_arm(p)
    assert str(p) in str(e.value)


def test_load_arm_still_accepts_integers(tmp_path):
    p = tmp_path / "arm.toml"
    p.write_text(ARM.format(mass="10"))
    assert load_arm(p).links[0].inertial.mass_kg == 10.0


# -- bad working conditions and batches (the evaluation layer) ---------------------------------------
@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_working_condition_is_refused_with_its_name(bad):
    """Before: a NaN condition gave F = -8e6 silently. After: one error naming the field."""
    from mixopt.problem import MixingArmProblem

    p = MixingArmProblem()
    with pytest.raises(ValueError, match="mixing_resistance_mean_n"):
        p.evaluate(p.baseline_x[None], condition=[bad, 147.0, 0.5])


def test_empty_batch_gives_an_empty_record():
    """Before: a (0 x 13) batch raised a cryptic reshape error. After: an empty record."""
    from mixopt.problem import MixingArmProblem

    p = MixingArmProblem()
    e = p.evaluate(np.empty((0, p.n_var)))
    assert e.fitness.shape == (0,) and e.metrics.shape == (0, len(e.metric_names))
