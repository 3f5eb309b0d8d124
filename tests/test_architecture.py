"""The package's architecture, read from its source with :mod:`ast`.

* Imports point down the layers (``LAYERS``, the order of ``../shared/DESIGN.md``): a module
  imports only from its own layer or the layers before it.
* No import circle between modules, counting imports inside functions too (an import moved
  into a function hides a circle from Python, not from this test).
* Package-internal imports sit at module level; a function-level import of a package module
  is allowed only where ``LAZY_INTERNAL`` states why.
* No private name (``_x``, or a private module) is borrowed from another module.
* No module is over ``MAX_LINES`` lines unless ``LONG_MODULES`` states the reason.
* Every study module follows the study contract (:mod:`mixopt.harness.contract`): a module of
  the study layers (``STUDY_LAYERS``) declares ``STUDY = StudyContract(name=..., analysis=...,
  report=...)`` if it writes or redraws a study document, and writes none itself: its
  ``write_outputs`` and ``figures_from_results`` are the contract's; and every study the
  catalogue finds keeps it.
* No JSON writer and no study-document header outside the harness: above it, no module calls
  ``json.dump``/``json.dumps`` (they write through ``harness.io.write_json``) or writes a
  ``code_version``/``machine`` key by hand (the header is ``harness.io.header``). The layers
  below the harness cannot import it, so their own JSON (a run record's round trip in
  ``optimisers/base.py``, the normalisation cache) is theirs.

The second half of the file shows that each check fails on a synthetic package that breaks it.
"""

from __future__ import annotations

import ast
import importlib
import inspect
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE_DIR = Path(__file__).resolve().parents[1] / "mixopt"

#: layer order, lowest first; a module may import from its own layer and the ones before it.
#: ``interop`` (URDF into MuJoCo) sits beside ``model``; the package facade ``mixopt`` (its
#: ``__init__``) re-exports spec and problem names; ``commands`` are the CLI's subcommands and
#: ``cli`` the ``mixopt`` console script that dispatches to them.
LAYERS: tuple[tuple[str, ...], ...] = (
    ("spec",),
    ("model", "interop"),
    ("evaluation",),
    ("fitness",),
    ("problem",),
    ("optimisers",),
    ("harness",),
    ("validation",),
    ("studies",),
    ("",),  # the facade, mixopt/__init__.py
    ("commands",),
    ("cli",),
)

#: (importer, imported) edges that break the rules on purpose, with the reason.
ALLOWED_EDGES: dict[tuple[str, str], str] = {
    ("mixopt.spec.arm", "mixopt.model"):
        "ArmSpec.dynamics() is the public entry to the compiled model (DESIGN.md's API: "
        "arm.dynamics()); imported when called, so loading a spec never loads CasADi",
}

#: modules whose package-internal imports may sit inside functions, with the reason.
LAZY_INTERNAL: dict[str, str] = {
    "mixopt": "the facade loads MixingArmProblem (CasADi, the compiled model) on first use, so "
              "`import mixopt` for specs and URDF stays fast",
    "mixopt.spec.arm": "see ALLOWED_EDGES: ArmSpec.dynamics()",
    "mixopt.cli": "parses the subcommand first and imports only that command's module",
}
LAZY_INTERNAL_PREFIX = ("mixopt.commands.",)
LAZY_INTERNAL_PREFIX_REASON = ("each command parses its options before it imports the model stack, so "
                               "`--help` and a bad option answer at once without loading CasADi")

#: private modules other packages may import, with the reason.
SHARED_PRIVATE: dict[str, str] = {}

MAX_LINES = 500
#: modules allowed over MAX_LINES lines (path inside mixopt/ -> reason).
LONG_MODULES: dict[str, str] = {
    "studies/surfaces.py": "the surface study and its C14/C15 readings (about 520 lines since the as-built grid and "
                           "the mixing-condition reading moved in); its C14 reading belongs in its own module next",
}


@dataclass(frozen=True)
class Import:
    importer: str      # dotted module name
    imported: str      # dotted module name inside the package
    names: tuple[str, ...]
    in_function: bool
    line: int


def module_name(path: Path, root: Path, package: str) -> str:
    rel = path.relative_to(root).with_suffix("")
    parts = [package, *rel.parts]
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules(root: Path, package: str) -> dict[str, Path]:
    return {module_name(p, root, package): p for p in sorted(root.rglob("*.py"))}


def _resolve(importer: str, is_package: bool, level: int, module: str | None) -> str:
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    if level > 1:
        base = base[:len(base) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def imports(root: Path, package: str) -> list[Import]:
    """Every import of a package module in the package under ``root`` (named ``package``)."""
    mods = _modules(root, package)
    out: list[Import] = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"

        def visit(node, in_fn: bool, name: str = name, is_pkg: bool = is_pkg):  # this module's, bound now
            for child in ast.iter_child_nodes(node):
                fn = in_fn or isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda))
                if isinstance(child, ast.ImportFrom):
                    target = (_resolve(name, is_pkg, child.level, child.module) if child.level
                              else child.module or "")
                    if target == package or target.startswith(package + "."):
                        plain = []
                        for a in child.names:
                            sub = f"{target}.{a.name}"
                            if sub in mods:  # ``from . import structure``: the submodule itself
                                out.append(Import(name, sub, (), fn, child.lineno))
                            else:
                                plain.append(a.name)
                        if plain or not child.names:
                            out.append(Import(name, target, tuple(plain), fn, child.lineno))
                elif isinstance(child, ast.Import):
                    for a in child.names:
                        if a.name == package or a.name.startswith(package + "."):
                            out.append(Import(name, a.name, (), fn, child.lineno))
                visit(child, fn)

        visit(tree, False)
    return [i for i in out if i.imported != i.importer]


def _owner(module: str, mods) -> str:
    """The module an import names: the module itself, or the package it sits in."""
    while module not in mods and "." in module:
        module = module.rsplit(".", 1)[0]
    return module


def layer_rank(module: str, package: str) -> int:
    parts = module.split(".")
    sub = parts[1] if len(parts) > 1 else ""
    for rank, names in enumerate(LAYERS):
        if sub in names:
            return rank
    raise AssertionError(f"{module}: its folder {sub!r} is in no layer of LAYERS; add it there")


def upward_imports(edges: list[Import], package: str, allowed=ALLOWED_EDGES) -> list[str]:
    bad = []
    for e in edges:
        if any(e.importer == a and (e.imported == b or e.imported.startswith(b + ".")) for a, b in allowed):
            continue
        if layer_rank(e.importer, package) < layer_rank(e.imported, package):
            bad.append(f"{e.importer} (line {e.line}) imports {e.imported}: upward")
    return bad


def circles(edges: list[Import], mods, allowed=ALLOWED_EDGES) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan), over every edge."""
    graph: dict[str, set[str]] = {m: set() for m in mods}
    for e in edges:
        if any(e.importer == a and (e.imported == b or e.imported.startswith(b + ".")) for a, b in allowed):
            continue
        graph[e.importer].add(_owner(e.imported, mods))
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return found


def lazy_internal_imports(edges: list[Import], lazy=LAZY_INTERNAL, prefixes=LAZY_INTERNAL_PREFIX) -> list[str]:
    return [f"{e.importer} (line {e.line}) imports {e.imported} inside a function"
            for e in edges if e.in_function and e.importer not in lazy and not e.importer.startswith(prefixes)]


def borrowed_private_names(edges: list[Import], mods, shared=SHARED_PRIVATE) -> list[str]:
    bad = []
    for e in edges:
        parts = e.imported.split(".")
        private = [i for i, p in enumerate(parts) if p.startswith("_") and not p.startswith("__")]
        private_names = [n for n in e.names if n.startswith("_") and not n.startswith("__")]
        # a private module is its package's own: siblings may use it, other packages may not
        home = ".".join(parts[:private[0]]) if private else ""
        if private and e.imported not in shared and e.importer != home and not e.importer.startswith(home + "."):
            bad.append(f"{e.importer} (line {e.line}) imports the private module {e.imported}")
        if private_names:
            bad.append(f"{e.importer} (line {e.line}) borrows {private_names} from {e.imported}")
    return bad


def private_attributes(root: Path, package: str) -> list[str]:
    """``module._name`` reads, where ``module`` is a package module bound by an import (the
    attribute-access form of borrowing a private name)."""
    mods = _modules(root, package)
    bad = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_pkg = path.name == "__init__.py"
        aliases: dict[str, str] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                target = _resolve(name, is_pkg, node.level, node.module) if node.level else node.module or ""
                for a in node.names:
                    if f"{target}.{a.name}" in mods:
                        aliases[a.asname or a.name] = f"{target}.{a.name}"
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name in mods and a.asname:
                        aliases[a.asname] = a.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                    and node.attr.startswith("_") and not node.attr.startswith("__")):
                bad.append(f"{name} (line {node.lineno}) reads {aliases[node.value.id]}.{node.attr}")
    return bad


def long_modules(root: Path, allowed=LONG_MODULES, limit: int = MAX_LINES) -> list[str]:
    bad = []
    for p in sorted(root.rglob("*.py")):
        rel = p.relative_to(root).as_posix()
        n = len(p.read_text().splitlines())
        if n > limit and rel not in allowed:
            bad.append(f"{rel}: {n} lines > {limit} and no reason in LONG_MODULES")
        if n <= limit and rel in allowed:
            bad.append(f"{rel}: {n} lines, no longer over {limit}: drop it from LONG_MODULES")
    return bad


#: the layers whose modules are studies (the contract's ``STUDY``), and the layers above the
#: harness, which write JSON and headers through it only
STUDY_LAYERS = ("studies", "validation")
ABOVE_HARNESS = ("validation", "studies", "", "commands", "cli")
#: what writes or redraws a study document: the contract's alone (``STUDY.write_outputs``, ...)
CONTRACT_FUNCTIONS = ("write_outputs", "figures_from_results")
#: what every ``StudyContract(...)`` is given by keyword
CONTRACT_KEYWORDS = ("name", "title", "analysis", "report")
#: modules above the harness that may write a header key by hand, with the reason
HAND_HEADERS: dict[str, str] = {
    "mixopt.commands.cost_ratio": "its measurement (the league's and the suite's cached cost ratio, not a study "
                                  "document) records the platform it timed; issue 32 item 5 moves measure() out of "
                                  "the commands",
}
HEADER_KEYS = ("code_version", "machine")


def _layer_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _study_call(tree: ast.Module) -> ast.Call | None:
    for n in tree.body:
        if (isinstance(n, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "STUDY" for t in n.targets)
                and isinstance(n.value, ast.Call)):
            return n.value
    return None


def _bound_names(tree: ast.Module) -> dict[str, ast.AST]:
    """Module-level names -> what binds them (a function definition, or an assignment's value)."""
    out: dict[str, ast.AST] = {}
    for n in tree.body:
        if isinstance(n, ast.FunctionDef):
            out[n.name] = n
        elif isinstance(n, ast.Assign):
            out.update({t.id: n.value for t in n.targets if isinstance(t, ast.Name)})
    return out


def contract_breaches(root: Path, package: str, layers=STUDY_LAYERS) -> list[str]:
    """Study modules (in ``layers``) that break the contract: ``STUDY = StudyContract(...)`` with
    :data:`CONTRACT_KEYWORDS` (a literal name), and :data:`CONTRACT_FUNCTIONS`, where a module
    has them, bound to ``STUDY``'s own (a module that writes its document itself bypasses the
    one writer and the header check)."""
    bad = []
    for name, path in _modules(root, package).items():
        if _layer_of(name) not in layers:
            continue
        tree = ast.parse(path.read_text(), str(path))
        bound, call = _bound_names(tree), _study_call(tree)
        for fn in CONTRACT_FUNCTIONS:
            v = bound.get(fn)
            if v is not None and not (isinstance(v, ast.Attribute) and isinstance(v.value, ast.Name)
                                      and v.value.id == "STUDY" and v.attr == fn):
                bad.append(f"{name}: {fn} is the contract's (= STUDY.{fn}), not the module's own")
        if call is None:
            if any(fn in bound for fn in CONTRACT_FUNCTIONS):
                bad.append(f"{name}: a study module declares STUDY = StudyContract(...)")
            continue
        if not (isinstance(call.func, ast.Name) and call.func.id == "StudyContract"):
            bad.append(f"{name}: STUDY is a StudyContract(...)")
            continue
        kw = {k.arg: k.value for k in call.keywords}
        bad += [f"{name}: STUDY gives {k}=" for k in CONTRACT_KEYWORDS if k not in kw]
        if "name" in kw and not (isinstance(kw["name"], ast.Constant) and isinstance(kw["name"].value, str)):
            bad.append(f"{name}: STUDY's name is a literal string")
    return sorted(bad)


def hand_written_json_and_headers(root: Path, package: str, layers=ABOVE_HARNESS,
                                  allowed=HAND_HEADERS) -> list[str]:
    """Above the harness: ``json.dump``/``json.dumps`` calls (or those names imported from
    ``json``), dictionaries with a header key (:data:`HEADER_KEYS`) written by hand, and
    imports of the harness's ``machine`` (the header's part)."""
    bad = []
    for name, path in _modules(root, package).items():
        if _layer_of(name) not in layers:
            continue
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and isinstance(node.func.value, ast.Name) and node.func.value.id == "json"
                    and node.func.attr in ("dump", "dumps")):
                bad.append(f"{name} (line {node.lineno}) writes JSON with json.{node.func.attr}: use harness.io.write_json")
            elif isinstance(node, ast.ImportFrom) and node.module == "json" and \
                    {a.name for a in node.names} & {"dump", "dumps"}:
                bad.append(f"{name} (line {node.lineno}) imports json's writer: use harness.io.write_json")
            elif isinstance(node, ast.ImportFrom) and (node.module or "").endswith("harness.machine"):
                bad.append(f"{name} (line {node.lineno}) imports the machine: the header is harness.io.header")
            elif name not in allowed and (
                    (isinstance(node, ast.Dict) and any(isinstance(k, ast.Constant) and k.value in HEADER_KEYS
                                                        for k in node.keys))
                    or (isinstance(node, ast.Call) and any(k.arg in HEADER_KEYS for k in node.keywords))):
                bad.append(f"{name} (line {node.lineno}) writes a header by hand: use harness.io.header")
    return bad


# ---------------------------------------------------------------------------------------------
# the package

@pytest.fixture(scope="module")
def graph():
    return imports(PACKAGE_DIR, "mixopt"), _modules(PACKAGE_DIR, "mixopt")


def test_the_checker_sees_the_package(graph):
    edges, mods = graph
    # a broken parser finds nothing and passes everything: make sure it sees known edges
    assert ("mixopt.model.dynamics", "mixopt.model.symbolic") in {(e.importer, e.imported) for e in edges}
    assert any(e.importer == "mixopt.spec.arm" and e.in_function for e in edges)
    assert len(mods) > 50


def test_imports_point_down_the_layers(graph):
    edges, _ = graph
    assert upward_imports(edges, "mixopt") == []


def test_no_import_circle(graph):
    edges, mods = graph
    assert circles(edges, mods) == []


def test_package_imports_sit_at_module_level(graph):
    edges, _ = graph
    assert lazy_internal_imports(edges) == []


def test_no_private_name_is_borrowed(graph):
    edges, mods = graph
    assert borrowed_private_names(edges, mods) == []


def test_no_private_attribute_of_another_module_is_read():
    assert private_attributes(PACKAGE_DIR, "mixopt") == []


def test_modules_stay_short_or_say_why():
    assert long_modules(PACKAGE_DIR) == []
    assert all(len(reason) > 20 for reason in LONG_MODULES.values())  # a reason, not a placeholder


def test_every_study_module_follows_the_contract(tmp_path):
    from mixopt.harness.contract import StudyContract
    from mixopt.studies.catalogue import claim_sources, contracts

    assert contract_breaches(PACKAGE_DIR, "mixopt") == []
    declared = [importlib.import_module(name).STUDY for name, path in _modules(PACKAGE_DIR, "mixopt").items()
                if _layer_of(name) in STUDY_LAYERS and _study_call(ast.parse(path.read_text())) is not None]
    found = contracts()
    assert {id(c) for c in found} == {id(c) for c in declared}  # the catalogue finds every one, no list by hand
    assert len(found) >= 13
    for c in found:
        assert isinstance(c, StudyContract) and c.document == f"{c.name}.json"
        assert len(inspect.signature(c.report).parameters) == 1, c.name
        assert c.outputs is None or len(inspect.signature(c.outputs).parameters) == 2, c.name
        assert c.figures_from_results(tmp_path) == [], c.name  # no document: nothing redrawn
    assert list(claim_sources()) == [f"C{i}" for i in range(1, 20)]  # each claim judged by one study


def test_no_json_writer_or_header_outside_the_harness():
    assert hand_written_json_and_headers(PACKAGE_DIR, "mixopt") == []
    assert all(len(reason) > 20 for reason in HAND_HEADERS.values())


# ---------------------------------------------------------------------------------------------
# the checks can fail

def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        p = root / "pkg" / rel
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
    for d in [root / "pkg", *(p for p in (root / "pkg").rglob("*") if p.is_dir())]:
        (d / "__init__.py").touch()
    return root / "pkg"


def test_the_checks_fail_on_a_package_that_breaks_them(tmp_path):
    root = _write(tmp_path, {
        "spec/a.py": "from ..studies.b import run\n",                       # upward
        "studies/b.py": "def run():\n    from ..spec import a\n",           # circle via a function
        "studies/c.py": "import pkg.studies.d\n",
        "studies/d.py": "from .c import _helper\nfrom . import c as cc\ny = cc._helper\n",  # circle, private
        "harness/_priv.py": "X = 1\n",
        "studies/e.py": "from ..harness._priv import X\n" + "x = 1\n" * (MAX_LINES + 1),
    })
    edges, mods = imports(root, "pkg"), _modules(root, "pkg")
    assert upward_imports(edges, "pkg", allowed={}) == ["pkg.spec.a (line 1) imports pkg.studies.b: upward"]
    assert sorted(circles(edges, mods, allowed={})) == [["pkg.spec.a", "pkg.studies.b"],
                                                         ["pkg.studies.c", "pkg.studies.d"]]
    assert lazy_internal_imports(edges, lazy={}, prefixes=()) == [
        "pkg.studies.b (line 2) imports pkg.spec.a inside a function"]
    assert borrowed_private_names(edges, mods, shared={}) == [
        "pkg.studies.d (line 1) borrows ['_helper'] from pkg.studies.c",
        "pkg.studies.e (line 1) imports the private module pkg.harness._priv"]
    assert private_attributes(root, "pkg") == ["pkg.studies.d (line 3) reads pkg.studies.c._helper"]
    assert long_modules(root, allowed={}) == [f"studies/e.py: {MAX_LINES + 2} lines > {MAX_LINES} and no reason "
                                              "in LONG_MODULES"]
    assert long_modules(root, allowed={"spec/a.py": "r"}) == [
        f"spec/a.py: 1 lines, no longer over {MAX_LINES}: drop it from LONG_MODULES",
        f"studies/e.py: {MAX_LINES + 2} lines > {MAX_LINES} and no reason in LONG_MODULES"]


def test_the_contract_checks_fail_on_studies_that_break_it(tmp_path):
    good = ("from ..harness.contract import StudyContract\n"
            "def report(doc):\n    return ''\n"
            "STUDY = StudyContract(name='g', title='G', analysis=len, report=report)\n"
            "write_outputs = STUDY.write_outputs\n")
    root = _write(tmp_path, {
        "studies/good.py": good,
        "studies/old.py": "def write_outputs(out_dir, analysis, extra):\n    return []\n",    # writes by itself
        "studies/own.py": good + "def figures_from_results(results_dir):\n    return []\n",
        "studies/short.py": good.replace(", report=report", "").replace("name='g'", "name=NAME"),
        "studies/writer.py": "import json\nfrom json import dumps\n"
                             "from ..harness.machine import machine\n"
                             "def f(doc):\n    return json.dumps({'code_version': 'x', 'machine': machine()})\n",
        "commands/cmd.py": "def g():\n    return dict(code_version='x')\n",
        "optimisers/base.py": "import json\nx = json.dumps({'machine': 1})\n",          # below the harness
    })
    assert contract_breaches(root, "pkg") == [
        "pkg.studies.old: a study module declares STUDY = StudyContract(...)",
        "pkg.studies.old: write_outputs is the contract's (= STUDY.write_outputs), not the module's own",
        "pkg.studies.own: figures_from_results is the contract's (= STUDY.figures_from_results), not the module's own",
        "pkg.studies.short: STUDY gives report=",
        "pkg.studies.short: STUDY's name is a literal string"]
    assert hand_written_json_and_headers(root, "pkg", allowed={}) == [  # not optimisers/base.py: below the harness
        "pkg.commands.cmd (line 2) writes a header by hand: use harness.io.header",
        "pkg.studies.writer (line 2) imports json's writer: use harness.io.write_json",
        "pkg.studies.writer (line 3) imports the machine: the header is harness.io.header",
        "pkg.studies.writer (line 5) writes JSON with json.dumps: use harness.io.write_json",
        "pkg.studies.writer (line 5) writes a header by hand: use harness.io.header"]
    assert hand_written_json_and_headers(root, "pkg", allowed={"pkg.commands.cmd": "why"})[0].startswith(
        "pkg.studies.writer")  # an allowed module's header is not reported


def test_an_allowed_edge_is_not_reported_and_an_unknown_layer_is_named(tmp_path):
    root = _write(tmp_path, {"spec/a.py": "from ..studies.b import run\n", "studies/b.py": "run = 1\n",
                             "extra/z.py": "from ..spec import a\n"})
    edges = [e for e in imports(root, "pkg") if not e.importer.startswith("pkg.extra")]
    assert upward_imports(edges, "pkg", allowed={("pkg.spec.a", "pkg.studies"): "why"}) == []
    with pytest.raises(AssertionError, match="'extra' is in no layer"):
        upward_imports(imports(root, "pkg"), "pkg", allowed={})
