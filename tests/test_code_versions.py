"""Code versions per method (issue 32, item 3): a run's version covers the code its method runs.

The versions are hashed on a copy of the package (``pkg`` below), edited the way a developer
edits the real one: an edit to ``ga.py`` must change the versions of GA (and of ``memetic``,
which imports it) and no other; a new adapter or a new built-in optimiser, with its entries in
``optimisers/base.py``'s tables, must change none. The studies at the end run on the sphere with
the copy's versions (``runner.method_version`` pointed at the copy), so a study is shown
rerunning exactly the runs whose method changed.
"""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import pytest

import mixopt.harness.runner as runner
from mixopt.harness.code_versions import method_module, method_version
from mixopt.harness.records import CODE_VERSION
from mixopt.harness.runner import Study, Task, task_seed
from mixopt.optimisers.base import BUILTIN_MODULES, PEER_METHODS
from mixopt.optimisers.testproblems import Sphere
from mixopt.spec.provenance import PACKAGE_ROOT

BUILTINS = ("ga", "pso", "de", "sqp", "nsga2", "ipopt-enum", "minlp", "memetic")
EVERY_METHOD = (*BUILTINS, *PEER_METHODS)


@pytest.fixture
def pkg(tmp_path) -> Path:
    """A copy of the package's sources and data files (what the versions read)."""
    copy = tmp_path / "mixopt"
    shutil.copytree(PACKAGE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.so", "*.c", "*.o"))
    return copy


def versions(root: Path, methods=EVERY_METHOD) -> dict[str, str]:
    return {m: method_version(m, root=root) for m in methods}


def changed(before: dict[str, str], after: dict[str, str]) -> set[str]:
    return {m for m in before if before[m] != after[m]}


def append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert text.count(old) == 1, f"{path.name} no longer has {old!r} once: the test's edit must follow the file"
    path.write_text(text.replace(old, new))


# -- which module is each method's --------------------------------------------------------------
def test_every_method_is_found_in_its_own_module():
    assert {method_module(m) for m in BUILTINS} == {f"mixopt.optimisers.{m}" for m in BUILTIN_MODULES}
    assert method_module("ga") == "mixopt.optimisers.ga"
    assert method_module("ipopt-enum") == "mixopt.optimisers.ipopt_enum"
    assert method_module("pymoo:DE") == method_module("pymoo:GA") == "mixopt.optimisers.peers.with_pymoo"
    assert method_module("nlopt:SLSQP") == "mixopt.optimisers.peers.with_nlopt"
    assert method_module("mixopt.optimisers.testproblems:anything") == "mixopt.optimisers.testproblems"
    # a plug-in named by its module (tests/ is on the path here, as a user's module is on theirs)
    assert method_module("test_faults_plugins:random_search") == "test_faults_plugins"
    assert method_module("no_such_module_anywhere:f") is None


# -- what changes a version -----------------------------------------------------------------------
def test_an_edit_to_ga_changes_the_versions_of_ga_and_memetic_only(pkg):
    before = versions(pkg)
    assert len(set(before.values())) == len(before)  # each method has its own version
    append(pkg / "optimisers" / "ga.py", "\n# an edit to the GA\n")
    assert changed(before, versions(pkg)) == {"ga", "memetic"}  # memetic imports ga's operators


def test_an_edit_to_an_adapter_module_changes_its_librarys_methods_only(pkg):
    before = versions(pkg)
    append(pkg / "optimisers" / "peers" / "with_cma.py", "\n# an edit to the cma adapter\n")
    assert changed(before, versions(pkg)) == {"cma:bipop"}


def test_a_new_adapter_file_with_its_registry_entries_changes_no_version(pkg):
    """What a developer adds for a new library: its adapter module, its prefix in PEER_MODULES
    and its names in PEER_METHODS (optimisers/base.py, the kit every method runs inside)."""
    before = versions(pkg)
    (pkg / "optimisers" / "peers" / "with_newlib.py").write_text(
        '"""Adapter to newlib."""\n\nfrom ..base import register\nfrom . import Objective, finish\n\n\n'
        '@register("newlib:Search")\ndef search(problem, *, budget, rng=None, callback=None):\n'
        '    raise NotImplementedError\n')
    base = pkg / "optimisers" / "base.py"
    edit(base, 'PEER_MODULES = {"pymoo": "peers.with_pymoo",',
         'PEER_MODULES = {"newlib": "peers.with_newlib", "pymoo": "peers.with_pymoo",')
    edit(base, 'PEER_METHODS = ("pymoo:GA",', 'PEER_METHODS = ("newlib:Search", "pymoo:GA",')
    after = versions(pkg)
    assert changed(before, after) == set()
    assert method_module("newlib:Search", pkg) == "mixopt.optimisers.peers.with_newlib"
    assert method_version("newlib:Search", root=pkg) not in after.values()


def test_a_new_builtin_optimiser_changes_no_version_and_its_table_entry_is_its_own(pkg):
    """CONTRIBUTING's new optimiser: its file and its name in BUILTIN_MODULES; then an edit
    to one method's entry of CONSTRAINT_HANDLING changes that method's version only."""
    before = versions(pkg)
    (pkg / "optimisers" / "newsearch.py").write_text(
        'from .base import register\n\n\n@register("newsearch")\ndef newsearch(problem, *, budget, rng=None, '
        'callback=None):\n    raise NotImplementedError\n')
    base = pkg / "optimisers" / "base.py"
    edit(base, 'BUILTIN_MODULES = ("ga",', 'BUILTIN_MODULES = ("newsearch", "ga",')
    assert changed(before, versions(pkg)) == set()
    assert method_module("newsearch", pkg) == "mixopt.optimisers.newsearch"
    edit(base, '"pso": "penalty"', '"pso": "native"')
    assert changed(before, versions(pkg)) == {"pso"}


def test_an_edit_to_the_kit_or_to_the_problem_changes_every_version(pkg):
    v0 = versions(pkg)
    append(pkg / "optimisers" / "protocol.py", "\n# an edit to the budget counter's module\n")
    v1 = versions(pkg)
    assert changed(v0, v1) == set(EVERY_METHOD)
    edit(pkg / "optimisers" / "base.py", "DEFAULT_BUDGET = 15_000", "DEFAULT_BUDGET = 15_001")  # outside the tables
    v2 = versions(pkg)
    assert changed(v1, v2) == set(EVERY_METHOD)
    append(pkg / "evaluation" / "model.py", "\n# an edit to the evaluation\n")
    v3 = versions(pkg)
    assert changed(v2, v3) == set(EVERY_METHOD)
    append(pkg / "spec" / "data" / "materials.toml", "\n# an edit to the catalogue\n")
    assert changed(v3, versions(pkg)) == set(EVERY_METHOD)


def test_a_module_ga_starts_to_import_is_followed_after_the_edit(pkg):
    """The imports are cached per file text: an edited file is read anew, and what it imports
    now is in its version from then on."""
    ga = pkg / "optimisers" / "ga.py"
    (pkg / "optimisers" / "helper.py").write_text("X = 1\n")
    v0 = method_version("ga", root=pkg)
    (pkg / "optimisers" / "helper.py").write_text("X = 2\n")
    assert method_version("ga", root=pkg) == v0  # ga does not import it yet
    append(ga, "\nfrom . import helper  # noqa: E402\n")
    v1 = method_version("ga", root=pkg)
    assert v1 != v0
    (pkg / "optimisers" / "helper.py").write_text("X = 3\n")
    assert method_version("ga", root=pkg) != v1


def test_a_plugin_file_outside_the_package_is_its_methods_code(tmp_path, monkeypatch):
    plugin = tmp_path / "my_plugin_for_versions.py"
    plugin.write_text("from mixopt.optimisers.base import best_record\n\ndef search(problem, *, budget, rng=None):\n"
                      "    return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    v0, ga = method_version("my_plugin_for_versions:search"), method_version("ga")
    append(plugin, "# edited\n")
    assert method_version("my_plugin_for_versions:search") != v0
    assert method_version("ga") == ga


# -- the studies: a run is rerun when its method's code changed, and only then -------------------
def small_sphere():
    return Sphere(3)


def sphere_tasks(methods=("ga", "de"), runs=2) -> list[Task]:
    return [Task(m, r, task_seed(11, m, r), 200, {}, {}) for m in methods for r in range(runs)]


@pytest.fixture
def counted(pkg, monkeypatch) -> list[str]:
    """The names of the runs computed from now on; the versions are the copy's."""
    monkeypatch.setattr(runner, "method_version", lambda method, factory=None: method_version(method, factory, root=pkg))
    computed: list[str] = []
    real = runner.execute

    def counting(task, factory):
        computed.append(task.name)
        return real(task, factory)

    monkeypatch.setattr(runner, "execute", counting)
    return computed


def test_a_study_reruns_the_runs_of_the_edited_method_only(tmp_path, pkg, counted):
    settings = {"study": "versions", "methods": ["ga", "de"], "runs": 2}
    first = Study(tmp_path / "runs", settings, sphere_tasks(), small_sphere)
    first.run(progress=False)
    assert sorted(counted) == ["de-000", "de-001", "ga-000", "ga-001"]
    de_files = {t.name: first.path(t).read_bytes() for t in first.tasks if t.method == "de"}
    assert all(json.loads(b)[CODE_VERSION] == first.version("de") for b in de_files.values())

    (pkg / "optimisers" / "peers" / "with_unused.py").write_text("X = 1\n")  # an unrelated new file
    counted.clear()
    again = Study(tmp_path / "runs", settings, sphere_tasks(), small_sphere)
    assert again.folder == first.folder and again.pending() == []
    again.run(progress=False)
    assert counted == []

    append(pkg / "optimisers" / "ga.py", "\n# an edit to the GA\n")
    counted.clear()
    edited = Study(tmp_path / "runs", settings, sphere_tasks(), small_sphere)
    assert [t.name for t in edited.pending()] == ["ga-000", "ga-001"]
    recs = edited.run(progress=False)
    assert sorted(counted) == ["ga-000", "ga-001"]
    assert {t.name: edited.path(t).read_bytes() for t in edited.tasks if t.method == "de"} == de_files
    assert {r[CODE_VERSION] for r in recs if r["method"] == "ga"} == {edited.version("ga")} != {first.version("ga")}


def test_composition_takes_a_siblings_run_only_with_its_methods_version(tmp_path, pkg, counted):
    def composed(methods, runs):
        return Study(tmp_path / "runs", {"study": "composed", "methods": list(methods), "runs": runs},
                     sphere_tasks(methods, runs), small_sphere, composition=("methods", "runs"))

    composed(("ga", "de"), 1).run(progress=False)
    append(pkg / "optimisers" / "ga.py", "\n# an edit to the GA\n")
    counted.clear()
    more = composed(("de", "ga"), 2)
    more.run(progress=False)
    # de-000 comes from the sibling (its code did not change); ga-000 is GA's old code: rerun
    assert sorted(counted) == ["de-001", "ga-000", "ga-001"]


def legacy_key(settings: dict, whole: str) -> str:
    """The folder name of the runner before per-method versions: settings and the whole code version."""
    blob = json.dumps({**settings, "code": whole}, sort_keys=True, default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


@pytest.mark.parametrize("same_code", [True, False])
def test_a_folder_of_the_older_runner_supplies_its_runs_while_its_code_version_is_todays(tmp_path, monkeypatch,
                                                                                         same_code):
    computed: list[str] = []
    real = runner.execute
    monkeypatch.setattr(runner, "execute", lambda task, factory: computed.append(task.name) or real(task, factory))
    settings = {"study": "legacy", "methods": ["ga"], "runs": 2}
    st = Study(tmp_path / "new", settings, sphere_tasks(("ga",)), small_sphere)
    st.run(progress=False)
    whole = runner.code_version() if same_code else "0123456789abcdef"
    old = tmp_path / "runs" / legacy_key(settings, whole)  # as the older runner left it
    old.mkdir(parents=True)
    (old / "settings.json").write_text(json.dumps({"settings": settings, "code": whole}))
    for t in st.tasks:
        rec = json.loads(st.path(t).read_text())
        del rec[CODE_VERSION]
        (old / f"{t.name}.json").write_text(json.dumps(rec))
    computed.clear()
    new = Study(tmp_path / "runs", settings, sphere_tasks(("ga",)), small_sphere)
    assert new.folder != old
    recs = new.run(progress=False)
    assert computed == ([] if same_code else ["ga-000", "ga-001"])
    assert all(r[CODE_VERSION] == new.version("ga") for r in recs) and len(recs) == 2


def test_a_suite_run_keeps_its_version_through_an_edit_to_the_suite_or_the_league(pkg):
    """The suite's runs are computed across sessions: their version covers the problem factory's
    module (mixopt.studies.suite_problems) and the problems, not the suite's analysis."""
    from mixopt.studies.suite_problems import suite_problem

    methods = ("de", "ga", "ipopt-enum")

    def suite_versions() -> dict[str, str]:
        return {m: method_version(m, suite_problem, root=pkg) for m in methods}

    before = suite_versions()
    assert before != versions(pkg, methods)  # the factory's module is part of it
    for f in ("suite.py", "league.py", "suite_report.py", "answer.py"):
        append(pkg / "studies" / f, "\n# an edit to the suite's analysis or report\n")
    assert changed(before, suite_versions()) == set()
    append(pkg / "studies" / "suite_problems.py", "\n# an edit to the suite's problems\n")
    assert changed(before, suite_versions()) == set(methods)
