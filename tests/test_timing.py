"""A study reports what its runs cost, not what the last invocation happened to take.

``Study.run`` logs each invocation (wall time, runs computed, runs reused) in the study folder;
``Study.timing`` sums the runs' own wall times (their compute time) and the wall time of the
invocations that computed them; a rerun that reuses every run records 0 runs computed and
leaves both sums as they were. ``timing_fields`` falls back on the previous document of the
same study for runs that predate the log, and ``timing_sentence`` writes the three numbers.
"""

from __future__ import annotations

import json
from pathlib import Path

from mixopt.commands.common import timing_fields
from mixopt.harness.io import timing_sentence
from mixopt.harness.runner import INVOCATIONS, Study, Task, task_seed
from mixopt.optimisers.testproblems import sphere


def sphere3():
    return sphere(3)


def small_study(root: Path, runs: int = 2) -> Study:
    tasks = [Task("de", r, task_seed(3, "de", r), 120, {}, {}) for r in range(runs)]
    return Study(root, {"study": "timing", "runs": runs}, tasks, sphere3)


def test_a_reusing_rerun_adds_no_compute_and_no_computing_wall_time(tmp_path):
    st = small_study(tmp_path)
    recs = st.run(jobs=1, progress=False)
    first = st.timing()
    assert [i["runs_computed"] for i in st.invocations()] == [2]
    assert first["compute_time_s"] == sum(r["wall_time_s"] for r in recs) > 0
    assert first["computing_wall_time_s"] >= first["compute_time_s"]  # one job: the runs ran inside it
    again = small_study(tmp_path)
    again.run(jobs=1, progress=False)
    assert [i["runs_computed"] for i in again.invocations()] == [2, 0]
    assert again.invocations()[-1]["runs_reused"] == 2
    assert again.timing() == first  # reused runs cost nothing new


def test_a_resumed_study_sums_the_invocations_that_computed_runs(tmp_path):
    part = small_study(tmp_path, runs=3)
    part.tasks = part.tasks[:1]
    part.run(jobs=1, progress=False)
    rest = small_study(tmp_path, runs=3)
    rest.run(jobs=1, progress=False)
    inv = rest.invocations()
    assert [i["runs_computed"] for i in inv] == [1, 2]
    assert rest.timing()["computing_wall_time_s"] == sum(i["wall_time_s"] for i in inv)


def test_a_damaged_log_line_is_skipped(tmp_path):
    st = small_study(tmp_path)
    st.run(jobs=1, progress=False)
    with open(st.folder / INVOCATIONS, "a") as fh:
        fh.write("{not json\n")
    assert len(st.invocations()) == 1


def test_runs_older_than_the_log_take_the_previous_documents_wall_time(tmp_path):
    st = small_study(tmp_path)
    st.run(jobs=1, progress=False)
    (st.folder / INVOCATIONS).unlink()  # as if the runs predate the log
    st.run(jobs=1, progress=False)  # reuses both
    prev = tmp_path / "compare.json"
    prev.write_text(json.dumps({"study_key": st.key, "study_wall_time_s": 547.0}))  # an old-style document
    t = timing_fields(st, 0.07, prev)
    assert t["computing_wall_time_s"] == 547.0 and t["runs_computed"] == 0 and t["study_wall_time_s"] == 0.07
    prev.write_text(json.dumps({"study_key": "another study", "study_wall_time_s": 547.0}))
    t = timing_fields(st, 0.07, prev)
    assert t["computing_wall_time_s"] is None and "not recorded" in t["computing_wall_time_source"]


def test_the_sentence_gives_compute_time_the_computing_wall_time_and_this_invocation():
    doc = {"compute_time_s": 1331.2, "runs_on_disk": 80, "computing_wall_time_s": 547.0, "study_wall_time_s": 0.07,
           "runs_computed": 0}
    s = timing_sentence(doc, 2)
    assert "compute time of the runs 1331 s (summed over 80 runs)" in s
    assert "wall time of their computation 547 s on 2 CPUs" in s and "reusing every run" in s
    assert timing_sentence({"study_wall_time_s": 12.0}, 2) == "wall time of the study 12 s on 2 CPUs"
