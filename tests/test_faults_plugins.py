"""Fault injection (issue 33): plug-ins that misbehave and run files that are damaged.

Each test injects one fault and asserts what the user gets: a failed run with a one-line
reason (retried by a rerun, never analysed), or a damaged file set aside and recomputed, and no
finished run lost. The plug-ins are module-level functions of this file, named
``test_faults_plugins:<function>`` as a user names theirs; the studies are tiny (the sphere, or
two GA runs of 200 evaluations on the default problem where the command is under test).
"""

from __future__ import annotations

import errno
import json
import re
import signal
import sys
from dataclasses import asdict
from pathlib import Path

import numpy as np
import pytest
from test_faults import fake_record, flaky_sphere, healthy_execute, sphere_study

import mixopt.harness.runner as runner
from benchmarks import compare as compare_cli
from mixopt.harness.records import CODE_VERSION, ok, record_error
from mixopt.harness.runner import Study, Task, task_seed
from mixopt.optimisers import register, run
from mixopt.optimisers.base import STATUS_ERROR, History, RecordMismatch, RunRecord, Stopwatch, best_record, seed_of
from mixopt.optimisers.testproblems import sphere

HERE = "test_faults_plugins"


# -- the plug-ins (module level: pool workers import them by name) ------------------------------
@register("my_search:random")
def random_search(problem, *, budget, rng=None, callback=None):
    """The README's example, verbatim: registered as ``my_search:random``, run by its function's name."""
    clock, gen, history = Stopwatch(), np.random.default_rng(rng), History()
    X = problem.repair(problem.xl + gen.random((budget, problem.n_var)) * (problem.xu - problem.xl))
    fitness = problem.evaluate(X).fitness
    history.record(0, budget, fitness.max(), fitness.mean())
    return best_record(problem, "my_search:random", seed_of(rng), problem.best_x, history, nfev=budget,
                       njev=0, nit=1, wall=clock.elapsed, status=0, message="a random sample", options={})


def _sample(problem, n, rng):
    gen = np.random.default_rng(rng)
    return problem.repair(problem.xl + gen.random((n, problem.n_var)) * (problem.xu - problem.xl))


def forged(problem, *, budget, rng=None, callback=None):
    """Claims a fitness of 99 in one evaluation, evaluating nothing."""
    x = [float(v) for v in (problem.xl + problem.xu) / 2]
    return RunRecord("forged", seed_of(rng), x, 99.0, 99.0, True, 0.0, {}, {}, {}, History([0], [1], [99.0], [99.0]),
                     1, 0, 1, 0.0, 0, True, "", {})


def undercounted(problem, *, budget, rng=None, callback=None):
    """Evaluates 50 designs and says it used one."""
    problem.evaluate(_sample(problem, 50, rng))
    h = History()
    h.record(0, 50, problem.best_fitness, problem.best_fitness)
    rec = best_record(problem, "undercounted", seed_of(rng), problem.best_x, h, nfev=50, njev=0, nit=1, wall=0.0,
                      status=0, message="", options={})
    rec.nfev = 1
    return rec


def nan_fitness(problem, *, budget, rng=None, callback=None):
    rec = random_search(problem, budget=50, rng=rng)
    rec.fitness = float("nan")
    return rec


def empty_history(problem, *, budget, rng=None, callback=None):
    problem.evaluate(_sample(problem, 20, rng))
    return best_record(problem, "empty", seed_of(rng), problem.best_x, History(), nfev=20, njev=0, nit=0, wall=0.0,
                       status=0, message="", options={})


def exits(problem, *, budget, rng=None, callback=None):
    sys.exit(3)


def interrupts(problem, *, budget, rng=None, callback=None):
    raise KeyboardInterrupt


def user_presses_ctrl_c(problem, *, budget, rng=None, callback=None):
    signal.raise_signal(signal.SIGINT)  # what the terminal does on Ctrl-C, in the middle of a run
    raise AssertionError("SIGINT did not interrupt the run")


def plugin_study(root: Path, plugin: str, runs: int = 2) -> Study:
    """GA and the plug-in ``plugin`` (a function of this module) on the sphere."""
    methods = ("ga", f"{HERE}:{plugin}")
    tasks = [Task(m, r, task_seed(5, m, r), 200, {}, {"flag": ""}) for m in methods for r in range(runs)]
    return Study(root, {"study": "plugins", "plugin": plugin}, tasks, flaky_sphere)


# -- HIGH 1: a run's identity is its task's -----------------------------------------------------
def test_the_readme_plugin_is_analysed_under_the_name_it_was_run_by(tmp_path, capsys):
    """Before: the record said ``my_search:random``, the study listed ``...:random_search``; the
    runner counted the runs finished, the analysis called them missing (exit 1) on every rerun."""
    name = f"{HERE}:random_search"
    argv = ["--methods", f"ga,{name}", "--runs", "2", "--budget", "200", "--jobs", "1", "--no-progress",
            "--out", str(tmp_path)]
    assert compare_cli.main(argv) == 0, capsys.readouterr().err
    doc = json.loads((tmp_path / "compare.json").read_text())
    mine = [r for r in doc["runs"] if r["task"]["method"] == name]
    assert len(mine) == 2 and all(r["method"] == name and r["method_label"] == "my_search:random" for r in mine)
    assert doc["per_method"][name]["runs"] == 2
    files = {p: p.stat().st_mtime_ns for p in (tmp_path / "runs").rglob("*-00?.json")}
    assert compare_cli.main(argv) == 0  # the rerun reuses every run and analyses them again
    assert {p: p.stat().st_mtime_ns for p in files} == files


def test_a_run_file_labelled_otherwise_is_read_under_its_task(tmp_path):
    st = sphere_study(tmp_path / "runs")
    st.run(jobs=1, progress=False)
    p = st.path(st.tasks[0])
    rec = json.loads(p.read_text())
    p.write_text(json.dumps({**rec, "method": "some label"}))  # as the code before the fix stored it
    again = sphere_study(tmp_path / "runs")
    got = again.load(again.tasks[0])
    assert got["method"] == again.tasks[0].method and got["method_label"] == "some label"
    assert again.pending() == []


# -- HIGH 2, MEDIUM 1: damaged run files -----------------------------------------------------------
@pytest.mark.parametrize("damage,why", [
    (b"\xff\xfe", "UnicodeDecodeError"),
    ('{{"task": {task}, "status": 0}}', "lacks"),
    ("history null", "history must be a table"),
    ("fitness nan", "fitness must be a finite number"),
])
def test_a_damaged_or_incomplete_run_file_is_set_aside_and_recomputed(tmp_path, damage, why):
    st = sphere_study(tmp_path / "runs")
    st.run(jobs=1, progress=False)
    victim = st.path(st.tasks[1])
    good = json.loads(victim.read_text())
    others = {p.name: p.stat().st_mtime_ns for p in st.folder.glob("*-*.json") if p != victim}
    if damage == "history null":
        victim.write_text(json.dumps({**good, "history": None}))
    elif damage == "fitness nan":
        victim.write_text(json.dumps({**good, "fitness": float("nan")}))
    elif isinstance(damage, bytes):
        victim.write_bytes(damage)
    else:
        victim.write_text(damage.format(task=json.dumps(good["task"])))
    again = sphere_study(tmp_path / "runs")
    with pytest.warns(RuntimeWarning, match=f"damaged run file .*{victim.name}.*{why}"):
        recs = again.run(jobs=1, progress=False)
    assert len(list(st.folder.glob(f"{victim.name}.damaged-*"))) == 1
    assert {p.name: p.stat().st_mtime_ns for p in st.folder.glob("*-*.json") if p != victim} == others
    assert again.missing() == {} and len(recs) == 4
    assert json.loads(victim.read_text())["fitness"] == good["fitness"]  # recomputed, same seed, same run


def test_a_non_utf8_invocation_log_keeps_its_lines(tmp_path):
    st = sphere_study(tmp_path / "runs")
    st.run(jobs=1, progress=False)
    with open(st.folder / runner.INVOCATIONS, "ab") as fh:
        fh.write(b"\xff\xfe")  # no newline: the next line must not be glued to it
    again = sphere_study(tmp_path / "runs")
    again.run(jobs=1, progress=False)
    inv = again.invocations()
    assert [i["runs_computed"] for i in inv] == [4, 0]
    assert again.timing()["computing_invocations"] == 1


def test_the_record_check_passes_a_finished_and_a_failed_record():
    t = Task("ga", 0, 1, 1000)
    assert record_error(fake_record(t)) is None
    assert record_error({"status": STATUS_ERROR, "message": "x", "task": asdict(t)}) is None
    assert "nfev must be a count" in record_error({**fake_record(t), "nfev": 1.5})


# -- HIGH 3, HIGH 4, MEDIUM 2: records that are not data --------------------------------------------
@pytest.mark.parametrize("plugin,why", [
    ("forged", r"claims fitness 99\.0, but its x evaluates to"),
    ("undercounted", r"claims nfev = 1, but the counter saw 50 evaluated designs"),
    ("nan_fitness", r"fitness nan of the record .* must be finite"),
    ("empty_history", r"history is empty"),
])
def test_a_record_that_is_not_what_was_evaluated_is_a_failed_run(tmp_path, plugin, why):
    st = plugin_study(tmp_path / "runs", plugin)
    recs = st.run(jobs=1, progress=False)
    bad = [r for r in recs if r["task"]["method"] != "ga"]
    assert len(bad) == 2 and all(r["status"] == STATUS_ERROR for r in bad)
    missing = st.missing()
    assert sorted(missing) == [f"{HERE}:{plugin}-000", f"{HERE}:{plugin}-001"]
    assert all(len(m.splitlines()) == 1 and re.search(why, m) for m in missing.values()), missing
    assert all(r["status"] != STATUS_ERROR for r in recs if r["task"]["method"] == "ga")


def test_run_refuses_a_forged_record_and_passes_an_honest_one():
    with pytest.raises(RecordMismatch, match="claims fitness 99"):
        run(sphere(3), f"{HERE}:forged", budget=100, rng=1)
    rec = run(sphere(3), f"{HERE}:random_search", budget=100, rng=1)
    assert rec.nfev == 100 and np.isfinite(rec.fitness)


# -- HIGH 6 and LOW: a plug-in's SystemExit and KeyboardInterrupt ------------------------------------
def test_a_plugin_that_calls_sys_exit_is_a_failed_run_and_the_study_goes_on(tmp_path):
    """Before: the whole study ended with no message; with --jobs 2 the runs in flight were lost."""
    st = plugin_study(tmp_path / "runs", "exits")
    recs = st.run(jobs=2, progress=False)
    assert len(recs) == 4
    assert st.missing() == {
        f"{HERE}:exits-000": "failed: SystemExit(3) raised by the method",
        f"{HERE}:exits-001": "failed: SystemExit(3) raised by the method"}
    assert [p.name for p in sorted(st.folder.glob("ga-*.json"))] == ["ga-000.json", "ga-001.json"]


def test_a_failed_run_is_stored_in_the_one_shape_of_a_failed_record(tmp_path):
    """mixopt.harness.records.failed_record: the task's method and seed, the error status and
    message, the wall time and traceback of the failure, the task, and the method's code version."""
    st = plugin_study(tmp_path / "runs", "exits", runs=1)
    st.run(jobs=1, progress=False)
    rec = json.loads(st.path(st.tasks[1]).read_text())
    assert set(rec) == {"method", "seed", "status", "success", "message", "wall_time_s", "traceback", "task",
                        CODE_VERSION}
    assert rec["status"] == STATUS_ERROR and not rec["success"] and not ok(rec)
    assert rec["task"] == asdict(st.tasks[1]) and rec[CODE_VERSION] == st.version(st.tasks[1].method)
    assert "SystemExit" in rec["traceback"]


def test_a_plugins_own_keyboard_interrupt_is_a_failed_run(tmp_path):
    st = plugin_study(tmp_path / "runs", "interrupts", runs=1)
    st.run(jobs=1, progress=False)
    assert st.missing() == {f"{HERE}:interrupts-000": "failed: KeyboardInterrupt raised by the method (not a Ctrl-C "
                                                      "of the study)"}


@pytest.mark.skipif(signal.getsignal(signal.SIGINT) is not signal.default_int_handler,
                    reason="SIGINT is handled by the test runner here")
def test_the_users_ctrl_c_still_stops_a_serial_study(tmp_path):
    st = plugin_study(tmp_path / "runs", "user_presses_ctrl_c", runs=1)
    with pytest.raises(KeyboardInterrupt):
        st.run(jobs=1, progress=False)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # restored
    assert [p.name for p in st.folder.glob("ga-*.json")] == ["ga-000.json"]  # finished before the Ctrl-C


# -- HIGH 8: a repair that returns a population for one design -----------------------------------
class PopulationRepair:
    """pymoo's G1 (CEC 2006) behind the protocol, with a ``repair`` that always returns a
    population, as a wrapper around a library's repair operator does."""

    def __init__(self, shape=None):
        from pymoo.problems.single import G1

        self.g, self.shape = G1(), shape
        self.n_var = self.g.n_var
        self.xl, self.xu = np.asarray(self.g.xl, float), np.asarray(self.g.xu, float)
        self.integrality = np.zeros(self.n_var, bool)
        self.var_names = tuple(f"x{i}" for i in range(self.n_var))
        self.kinds, self.choices = ("continuous",) * self.n_var, (None,) * self.n_var
        self.objective_names, self.constraint_names = ("f",), tuple(f"g{i}" for i in range(self.g.n_ieq_constr))

    def repair(self, X):
        out = np.atleast_2d(np.clip(X, self.xl, self.xu))
        return out if self.shape is None else np.resize(out, self.shape)

    def evaluate(self, X):
        from mixopt.problem.problem import Evaluation

        X = np.atleast_2d(X)
        out = self.g.evaluate(X, return_as_dictionary=True)
        viol = np.maximum(out["G"], 0).sum(1)
        fit = np.where(viol <= 0, -out["F"][:, 0], -1e3 - viol)
        return Evaluation(X, out["F"], out["G"], fit, -out["F"][:, 0], viol <= 0, viol)


@pytest.mark.parametrize("method", ["pso", "de"])
def test_pso_and_de_run_a_problem_whose_repair_returns_a_population(method):
    """Before: TypeError: only 0-dimensional arrays can be converted to Python scalars."""
    pytest.importorskip("pymoo")
    rec = run(PopulationRepair(), method, budget=300, rng=1)
    assert rec.nfev == 300 and len(rec.x) == 13 and np.isfinite(rec.fitness)


def test_a_repair_that_changes_the_shape_is_named():
    pytest.importorskip("pymoo")
    with pytest.raises(ValueError, match=r"PopulationRepair.repair returned an array of shape \(2, 13\) for designs "
                                         r"of shape \(100, 13\): repair must keep the shape"):
        run(PopulationRepair(shape=(2, 13)), "pso", budget=300, rng=1)


# -- MEDIUM 9: a full disk -----------------------------------------------------------------------
CLI_SMALL = ["--methods", "ga", "--runs", "4", "--budget", "1000", "--jobs", "1", "--no-progress"]


class _FullFile:
    """A file on a full disk: opens, but no write goes through."""

    def __init__(self, fd=None, *args, **kw):
        self.fd = fd if isinstance(fd, int) else None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if self.fd is not None:
            import os

            os.close(self.fd)
        return False

    def write(self, data):
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_full_disk_gives_one_line_and_keeps_the_finished_runs(tmp_path, monkeypatch, capsys, recwarn):
    """Before: a chained ENOSPC traceback, and an empty invocations.jsonl."""
    from mixopt.harness import io

    monkeypatch.setattr(runner, "execute", healthy_execute)
    real = runner.write_atomic

    def full_from_run_2(path, data):  # the disk fills up after two runs
        if Path(path).name in ("ga-000.json", "ga-001.json", "settings.json"):
            return real(path, data)
        with pytest.MonkeyPatch.context() as m:  # the real atomic write, its temporary file on a full disk
            m.setattr(io.os, "fdopen", _FullFile)
            return io.atomic_write(path, json.dumps(data))

    monkeypatch.setattr(runner, "write_atomic", full_from_run_2)
    monkeypatch.setattr(runner, "open", _FullFile, raising=False)  # the invocation log cannot be written either
    assert compare_cli.main([*CLI_SMALL, "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "No space left on device" in err[0] and "ga-002.json" in err[0], err
    assert not [w for w in recwarn if "could not log" in str(w.message)]  # the one line says it all
    assert "2 of 4 finished runs are saved" in err[0]
    folder = next((tmp_path / "runs").iterdir())
    assert sorted(p.name for p in folder.glob("*.json")) == ["ga-000.json", "ga-001.json", "settings.json"]
    assert not list(folder.glob(".*.tmp")) and not (folder / runner.INVOCATIONS).exists()
    monkeypatch.undo()  # space is freed: the rerun computes the two missing runs only
    monkeypatch.setattr(runner, "execute", healthy_execute)
    kept = {p.name: p.stat().st_mtime_ns for p in folder.glob("ga-*.json")}
    assert compare_cli.main([*CLI_SMALL, "--out", str(tmp_path)]) == 0
    assert all((folder / n).stat().st_mtime_ns == t for n, t in kept.items())
    assert len((folder / runner.INVOCATIONS).read_text().splitlines()) == 1
