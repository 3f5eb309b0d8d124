"""The package's architecture, read from its source with :mod:`ast`.

* Imports point down the layers (``LAYERS``, the order of ``../shared/DESIGN.md``): a module
  imports only from its own layer or the layers before it.
* No import circle between modules, counting imports inside functions too (an import moved
  into a function hides a circle from Python, not from this test).
* Package-internal imports sit at module level; a function-level import of a package module
  is allowed only where ``LAZY_INTERNAL`` states why.
* No private name (``_x``, or a private module) is borrowed from another module.
* No module is over ``MAX_LINES`` lines unless ``LONG_MODULES`` states the reason.

The second half of the file shows that each check fails on a synthetic package that breaks it.
"""

from __future__ import annotations

import ast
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


def test_an_allowed_edge_is_not_reported_and_an_unknown_layer_is_named(tmp_path):
    root = _write(tmp_path, {"spec/a.py": "from ..studies.b import run\n", "studies/b.py": "run = 1\n",
                             "extra/z.py": "from ..spec import a\n"})
    edges = [e for e in imports(root, "pkg") if not e.importer.startswith("pkg.extra")]
    assert upward_imports(edges, "pkg", allowed={("pkg.spec.a", "pkg.studies"): "why"}) == []
    with pytest.raises(AssertionError, match="'extra' is in no layer"):
        upward_imports(imports(root, "pkg"), "pkg", allowed={})
