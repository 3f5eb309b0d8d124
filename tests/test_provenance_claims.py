"""The code hash that discovers its sources, and the claims file every study reads."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from mixopt.fitness.provenance import MODEL_DATA, MODEL_MODULES, model_fingerprint
from mixopt.harness.runner import code_version
from mixopt.spec.provenance import PACKAGE_ROOT, package_modules, source_files, source_hash
from mixopt.studies.claims import claim, claims, rules

PAPER_FACTS = Path("/work/shared/PAPER_FACTS.md")


def _package(root: Path, files: dict[str, str]) -> Path:
    pkg = root / "pkg"
    for rel, text in files.items():
        p = pkg / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    return pkg


def test_source_files_follow_imports_transitively_and_nothing_else(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "",
        "a/__init__.py": "",
        "a/top.py": "from .mid import f\n",
        "a/mid.py": "def f():\n    from ..b import leaf\n",   # inside a function: still followed
        "b/__init__.py": "",
        "b/leaf.py": "import pkg.b.deep\n",
        "b/deep.py": "X = 1\n",
        "b/unrelated.py": "Y = 2\n",
    })
    found = sorted(p.relative_to(pkg).as_posix() for p in source_files(["pkg.a.top"], pkg, "pkg"))
    assert found == ["__init__.py", "a/__init__.py", "a/mid.py", "a/top.py", "b/__init__.py", "b/deep.py",
                     "b/leaf.py"]
    assert package_modules("pkg.b", pkg, "pkg") == ["pkg.b", "pkg.b.deep", "pkg.b.leaf", "pkg.b.unrelated"]


def test_the_hash_changes_with_an_imported_file_and_not_with_an_unrelated_one(tmp_path):
    pkg = _package(tmp_path, {"__init__.py": "", "m.py": "from .n import x\n", "n.py": "x = 1\n",
                              "other.py": "z = 0\n", "data/t.toml": "a = 1\n"})
    h0 = source_hash(["pkg.m"], ["data/t.toml"], root=pkg, package="pkg")
    (pkg / "other.py").write_text("z = 1\n")
    assert source_hash(["pkg.m"], ["data/t.toml"], root=pkg, package="pkg") == h0
    (pkg / "n.py").write_text("x = 2\n")
    h1 = source_hash(["pkg.m"], ["data/t.toml"], root=pkg, package="pkg")
    assert h1 != h0
    (pkg / "data/t.toml").write_text("a = 2\n")
    assert source_hash(["pkg.m"], ["data/t.toml"], root=pkg, package="pkg") != h1
    with pytest.raises(FileNotFoundError, match="missing.toml"):
        source_hash(["pkg.m"], ["data/missing.toml"], root=pkg, package="pkg")
    with pytest.raises(ValueError, match="'other.m' is not a module of 'pkg'"):
        source_hash(["other.m"], root=pkg, package="pkg")


def test_the_package_hashes_cover_what_they_claim():
    model = {p.relative_to(PACKAGE_ROOT).as_posix() for p in source_files(MODEL_MODULES)}
    # the evaluation graph, the symbolic model it is built on, the genes and the fitness
    assert {"evaluation/model.py", "evaluation/evaluator.py", "model/symbolic.py", "problem/design_space.py",
            "fitness/fitness.py", "spec/mixing_arm.py"} <= model
    assert not any(p.startswith(("studies/", "harness/", "optimisers/")) for p in model)
    assert all((PACKAGE_ROOT / d).is_file() for d in MODEL_DATA)
    assert len(model_fingerprint()) == 16 and len(code_version()) == 16


def test_every_claim_names_its_place_in_the_paper():
    c = claims()
    ids = [k for k in c if k != "rules"]
    assert ids and all(re.fullmatch(r"C\d+", k) for k in ids)
    assert all(c[k].get("where") and c[k].get("claim") for k in ids)
    assert all(r.get("why") or any(k.startswith("why") for k in r) or "verdict" in r for r in c["rules"].values())


@pytest.mark.skipif(not PAPER_FACTS.exists(), reason="the shared paper facts are not on this machine")
def test_the_claims_file_agrees_with_paper_facts():
    facts = PAPER_FACTS.read_text()
    rows = dict(re.findall(r"^\| (C\d+) \| .*? \| (.*?) \|$", facts, flags=re.M))
    for cid in (k for k in claims() if k != "rules"):
        assert cid in rows, f"{cid} is not in PAPER_FACTS.md"
        assert rows[cid].replace(" ", "") == claim(cid)["where"].replace(" ", "").replace(";", ","), cid


def test_an_unknown_claim_or_study_is_a_clear_error():
    with pytest.raises(KeyError, match="claim 'C99' is not in mixopt/studies/data/claims.toml"):
        claim("C99")
    with pytest.raises(KeyError, match=r"no \[rules.nosuch\]"):
        rules("nosuch")


def test_without_inits_only_the_code_a_module_runs(tmp_path):
    pkg = _package(tmp_path, {
        "__init__.py": "def __getattr__(name):\n    from .app import App\n",  # a lazy re-export
        "lib/__init__.py": "from .graph import g\n",
        "lib/graph.py": "from ..core import k\n",
        "core.py": "k = 1\n",
        "app.py": "from .lib import graph\n",
    })
    full = sorted(p.relative_to(pkg).as_posix() for p in source_files(["pkg.lib.graph"], pkg, "pkg"))
    assert "app.py" in full  # through the package's lazy __init__
    bare = sorted(p.relative_to(pkg).as_posix() for p in source_files(["pkg.lib.graph"], pkg, "pkg", with_inits=False))
    assert bare == ["core.py", "lib/graph.py"]


def test_the_evaluation_library_key_leaves_out_the_problem_and_the_fitness():
    from mixopt.evaluation.evaluator import GRAPH_SOURCES

    names = {p.relative_to(PACKAGE_ROOT).as_posix() for p in GRAPH_SOURCES}
    assert {"evaluation/model.py", "evaluation/mechanics.py", "model/symbolic.py", "model/compiled.py"} <= names
    assert not any(n.startswith(("problem/", "fitness/", "optimisers/", "studies/")) for n in names)
