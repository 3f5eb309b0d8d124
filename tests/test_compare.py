"""The comparison harness: outputs, resume, determinism across schedules, bad options, CI ranking."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from mixopt.studies.compare import analyse, build_study, document, write_outputs

ROOT = Path(__file__).resolve().parents[1]
SMALL = dict(methods=("ga", "pso", "de"), runs=2, budget=300, seed=7)
TIMING_KEYS = {"wall_time_s", "eval_time_s", "study_wall_time_s", "machine", "jobs", "scheduler"}


def _strip(d):
    """compare.json without timing fields (wall times differ between any two executions)."""
    if isinstance(d, dict):
        return {k: _strip(v) for k, v in d.items() if k not in TIMING_KEYS and "wall_time" not in k}
    if isinstance(d, list):
        return [_strip(v) for v in d]
    return d


def _study(tmp, **kw):
    return build_study(tmp / "runs", **{**SMALL, **kw})


def _compare_json(tmp, records, study):
    write_outputs(document(analyse(records, study.settings), records, quick=True, study_key=study.key), tmp)
    return _strip(json.loads((tmp / "compare.json").read_text()))


def test_quick_command_writes_every_output(tmp_path, built_libraries):
    res = subprocess.run([sys.executable, "-m", "benchmarks.compare", "--quick", "--out", str(tmp_path), "--jobs",
                          "2", "--no-progress"], cwd=ROOT, check=False, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    for name in ("compare.json", "compare.csv", "compare.md", "compare_convergence.png", "compare_boxplots.png",
                 "compare_ecdf.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    md = (tmp_path / "compare.md").read_text()
    for claim in ("C9", "C10", "C11"):
        assert f"**{claim}**" in md
    doc = json.loads((tmp_path / "compare.json").read_text())
    assert list(doc)[:4] == ["code_version", "machine", "settings", "quick"]  # the header (harness.io.header)
    assert {"per_method", "pairwise", "ranking", "claims", "runs"} <= set(doc)
    assert len(doc["runs"]) == 3 * 4


def test_interrupted_study_resumes_and_matches_an_uninterrupted_one(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    full = _study(a)
    ref = _compare_json(a, full.run(jobs=1, progress=False), full)
    # "kill halfway": only some runs finished, plus a stray temporary file of a run in flight
    part = _study(b)
    part.tasks = part.tasks[::2]
    part.run(jobs=1, progress=False)
    (part.folder / ".ga-001.json.123.tmp").write_text("{trunc")
    resumed = _study(b)
    todo = resumed.pending()
    assert len(todo) == len(resumed.tasks) - len(part.tasks)
    mtimes = {p.name: p.stat().st_mtime_ns for p in resumed.folder.glob("*.json")}
    recs = resumed.run(jobs=1, progress=False)
    for name, t in mtimes.items():  # finished runs were not recomputed
        assert (resumed.folder / name).stat().st_mtime_ns == t
    assert _compare_json(b, recs, resumed) == ref


def test_changed_setting_never_mixes_with_old_runs(tmp_path):
    s1, s2 = _study(tmp_path), _study(tmp_path, budget=400)
    assert s1.folder != s2.folder


def test_jobs_1_and_2_and_dask_give_identical_results(tmp_path):
    distributed = pytest.importorskip("distributed")
    outs = []
    for i, kw in enumerate([{"jobs": 1}, {"jobs": 2}, "dask"]):
        d = tmp_path / str(i)
        st = _study(d, methods=("ga", "de"))
        if kw == "dask":
            with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                          dashboard_address=None) as cluster:
                recs = st.run(scheduler=cluster.scheduler_address, progress=False)
        else:
            recs = st.run(progress=False, **kw)
        outs.append(_compare_json(d, recs, st))
    assert outs[0] == outs[1] == outs[2]


@pytest.mark.parametrize("args,msg", [
    (["--runs", "-1"], "--runs must be >= 1"),
    (["--methods", "ga,nope"], "unknown method"),
    (["--scheduler", "tcp://127.0.0.1:1"], "cannot reach Dask scheduler"),
    (["--budget", "x"], "invalid int value"),
])
def test_bad_options_exit_2_with_one_line(args, msg, tmp_path):
    res = subprocess.run([sys.executable, "-m", "benchmarks.compare", "--out", str(tmp_path), *args], cwd=ROOT,
                         check=False, capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and msg in lines[0] and "Traceback" not in res.stderr


def test_a_raising_worker_is_recorded_and_the_study_goes_on(tmp_path):
    st = _study(tmp_path, methods=("ga",), options={"ga": {"no_such_option": 1}})
    recs = st.run(jobs=1, progress=False)
    assert len(recs) == 2 and all(r["status"] == 3 and "no_such_option" in r["message"] for r in recs)
    out = analyse(recs, st.settings, allow_missing=True)
    assert out["per_method"]["ga"]["failed"] == 2
