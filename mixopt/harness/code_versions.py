"""Layer 7: code versions. A run's covers the code its method runs; a study's covers every method.

What a run's numbers depend on (:func:`method_version`):

* the method's module (:func:`method_module`: the module that registers a built-in name, the
  adapter module of a ``lib:Name``, the module of a ``package.module:function`` plug-in) and
  every module of the package it imports, followed as :func:`mixopt.spec.provenance.source_hash`
  follows them;
* the shared optimiser kit that every method runs inside (:data:`KIT`: ``run``, the budget
  counter, the record), whatever the method imports;
* the problem: every module of :data:`PROBLEM_PACKAGES` with what it imports (the evaluation,
  the model, the fitness, the specs) and the data files of each package met, and the module of
  the study's problem factory.

So a new optimiser file, or an edit to one method, leaves the version of every other method as
it was, and a resumable study keeps their finished runs (:class:`~mixopt.harness.runner.Study`
reruns a run whose stored version is not its method's). A method that imports another's module
(``memetic`` imports ``ga``) changes with it.

The method tables of :mod:`mixopt.optimisers.base` (:data:`REGISTRY_TABLES`: which modules
register the built-in methods, which module holds each library's adapters, the adapters' names,
each method's constraint handling) name every method, so a new method is a new entry there.
The kit's hash leaves those assignments out and each method's version holds its own entries
only: a new entry changes no other method's version, an edited entry changes its method's.

:func:`study_code_version` is the version of a whole study (every optimiser, the problem): the
``code_version`` of a study document's header, for a study's own analysis; it is not what
decides whether a run is reused.

Hashing reads every file each time (about 50 ms for a method here); parsing their imports is
cached per file text by :mod:`mixopt.spec.provenance`, and a study keeps each method's version
for its own lifetime.
"""

from __future__ import annotations

import ast
import functools
import importlib.util
import json
import sys
from collections.abc import Callable
from pathlib import Path

from ..optimisers import base as registry_module
from ..optimisers.base import resolve
from ..spec.provenance import (
    PACKAGE,
    PACKAGE_ROOT,
    digest,
    file_imports,
    module_file,
    package_data,
    package_modules,
    source_files,
    source_hash,
)

OPTIMISERS = f"{PACKAGE}.optimisers"
#: the optimiser kit every method runs inside: ``run`` wraps each method in the budget counter
#: and checks its record (base), the problem protocol and the counter (protocol)
KIT = (f"{OPTIMISERS}.base", f"{OPTIMISERS}.protocol")
#: the problem a run is computed on, with everything it imports and the data of each package met
PROBLEM_PACKAGES = (f"{PACKAGE}.problem",)
#: what a study's version covers (:func:`study_code_version`): every optimiser and the problem
RUN_PACKAGES = (OPTIMISERS, *PROBLEM_PACKAGES)
#: the module whose method tables name every method (module docstring)
REGISTRY_MODULE = f"{OPTIMISERS}.base"
#: those tables: the names in that module that list the methods and their modules
REGISTRY_TABLES = ("BUILTIN_MODULES", "PEER_MODULES", "PEER_METHODS", "CONSTRAINT_HANDLING")


def study_code_version() -> str:
    """Hash of every source and data file any run of any method depends on (:data:`RUN_PACKAGES`,
    followed through their imports): the header of a study document."""
    return source_hash((), packages=RUN_PACKAGES, with_package_data=True)


def method_version(method: str, factory: Callable | None = None, *, root: Path = PACKAGE_ROOT) -> str:
    """The code version of a run of ``method`` on the problem ``factory`` builds (module
    docstring): 16 hex digits. ``root``: the package's folder (a copy of it, in a test)."""
    module = method_module(method, root)
    inside = [*KIT, *(m for pkg in PROBLEM_PACKAGES for m in package_modules(pkg, root))]
    outside: dict[str, Path] = {}
    for name in (module, getattr(factory, "__module__", None)):
        if name is None:
            continue
        if _in_package(name, root):
            inside.append(name)
        elif (path := _outside_file(name)) is not None:  # a plug-in or a factory of the user's own
            outside[name] = path
            inside.extend(file_imports(path, root))
    files = set(source_files(inside, root))
    files.update(package_data(files))
    tables, kit_text = _registry(root)
    kit_file = module_file(REGISTRY_MODULE, root)
    items = [(p.relative_to(root).as_posix(), kit_text if p == kit_file else p.read_bytes()) for p in sorted(files)]
    items += [(f"outside the package: {name}", path.read_bytes()) for name, path in sorted(outside.items())]
    own = {"module": module, "entries": _entries(tables, method, module)}
    items.append(("method", json.dumps(own, sort_keys=True).encode()))
    return digest(items)


def method_module(method: str, root: Path = PACKAGE_ROOT) -> str | None:
    """The module that holds ``method``'s code, found as :func:`mixopt.optimisers.base.resolve`
    finds it: a built-in name's registering module (read from the ``@register`` decorators of
    the modules in ``BUILTIN_MODULES``, without importing them), a ``lib:Name`` adapter's module
    (``PEER_MODULES``), the module of ``package.module:function``, else the module of the
    function registered under that name in this process; None for a name none of these knows."""
    tables, _ = _registry(root)
    builtin = _builtin_names(root, tables)
    if method in builtin:
        return builtin[method]
    prefix, colon, _ = method.partition(":")
    peers = tables.get("PEER_MODULES", {})
    if colon and isinstance(peers, dict) and prefix in peers:
        return f"{OPTIMISERS}.{peers[prefix]}"
    if colon and (_in_package(prefix, root) or _outside_file(prefix) is not None):
        return prefix
    try:  # registered by a module this process imported (a plug-in registered as "my_search:random")
        fn = resolve(method)
    except ValueError:
        return None
    return getattr(fn, "__module__", None)


def _in_package(name: str, root: Path) -> bool:
    try:
        module_file(name, root)
    except ValueError:
        return False
    return True


def _outside_file(name: str) -> Path | None:
    """The source file of a module outside the package (imported already, or found on the
    path without running it); None for a module without one (``__main__`` of a notebook)."""
    mod = sys.modules.get(name)
    origin = getattr(mod, "__file__", None) if mod is not None else None
    if mod is None:
        try:  # imports the parent packages of a dotted name, not the module itself
            spec = importlib.util.find_spec(name)
        except (ImportError, ValueError):
            spec = None
        origin = spec.origin if spec is not None and spec.has_location else None
    return Path(origin) if origin and str(origin).endswith(".py") and Path(origin).is_file() else None


def _registry(root: Path) -> tuple[dict[str, object], bytes]:
    """The method tables of :data:`REGISTRY_MODULE` (literal values read from its text) and its
    text without their assignments. A table that is not a literal stays in the text (and so in
    every method's version) and is taken from the imported module."""
    found, text = _tables_in(module_file(REGISTRY_MODULE, root).read_bytes())
    tables = dict(found)
    for name in REGISTRY_TABLES:
        if name not in tables:
            tables[name] = getattr(registry_module, name, ())
    return tables, text


@functools.lru_cache(maxsize=16)
def _tables_in(text: bytes) -> tuple[tuple[tuple[str, object], ...], bytes]:
    found: list[tuple[str, object]] = []
    drop: set[int] = set()
    for node in ast.parse(text).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1:
            target, value = node.targets[0], node.value
        elif isinstance(node, ast.AnnAssign) and node.value is not None:
            target, value = node.target, node.value
        else:
            continue
        if not (isinstance(target, ast.Name) and target.id in REGISTRY_TABLES):
            continue
        try:
            found.append((target.id, ast.literal_eval(value)))
        except ValueError:
            continue
        drop.update(range(node.lineno - 1, node.end_lineno or node.lineno))
    lines = text.splitlines(keepends=True)
    return tuple(found), b"".join(line for i, line in enumerate(lines) if i not in drop)


def _builtin_names(root: Path, tables: dict[str, object]) -> dict[str, str]:
    """Built-in method name -> the module whose ``@register("name")`` decorator registers it;
    in ``BUILTIN_MODULES`` order, a later module's registration replacing an earlier one's, as
    importing them in that order does."""
    out: dict[str, str] = {}
    modules = tables.get("BUILTIN_MODULES")
    for short in modules if isinstance(modules, (tuple, list)) else ():
        name = f"{OPTIMISERS}.{short}"
        if _in_package(name, root):
            out.update(dict.fromkeys(_registered_in(module_file(name, root).read_bytes()), name))
    return out


@functools.lru_cache(maxsize=64)
def _registered_in(text: bytes) -> tuple[str, ...]:
    """The names a module's text registers with ``@register("name")``, in order."""
    out = []
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            for deco in node.decorator_list:
                if isinstance(deco, ast.Call) and _is_register(deco.func) and deco.args and \
                        isinstance(deco.args[0], ast.Constant) and isinstance(deco.args[0].value, str):
                    out.append(deco.args[0].value)
    return tuple(out)


def _is_register(func: ast.expr) -> bool:
    return (isinstance(func, ast.Name) and func.id == "register") or \
        (isinstance(func, ast.Attribute) and func.attr == "register" and isinstance(func.value, ast.Name)
         and func.value.id in ("base", "optimisers"))


def _entries(tables: dict[str, object], method: str, module: str | None) -> dict[str, object]:
    """The entries of the method tables that concern ``method``: its name, its library prefix
    and its module (relative to :data:`OPTIMISERS`) as keys of a table or members of a list."""
    keys = {method, method.partition(":")[0]}
    if module is not None and module.startswith(OPTIMISERS + "."):
        keys.add(module.removeprefix(OPTIMISERS + "."))
    out: dict[str, object] = {}
    for name in REGISTRY_TABLES:
        table = tables.get(name)
        if isinstance(table, dict):
            out[name] = {k: table[k] for k in sorted(keys) if k in table}
        elif isinstance(table, (tuple, list, set, frozenset)):
            out[name] = sorted(k for k in keys if k in table)
    return out


__all__ = ["KIT", "PROBLEM_PACKAGES", "REGISTRY_MODULE", "REGISTRY_TABLES", "RUN_PACKAGES", "method_module",
           "method_version", "study_code_version"]
