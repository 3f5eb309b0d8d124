"""A hash of the source a result depends on, found by following the package's imports.

``source_hash(["mixopt.problem.problem"], data=[...])`` hashes that module, every module of
the package it imports (at module level or inside a function, transitively), the
``__init__`` of every package on the way, and the data files it is told about. Nobody keeps
a list of source files by hand: a new module that the model imports is in the hash the
moment it is imported. Only the standard library is used (the lowest layer may not import
anything of the package, and reading the imports must not import them).

Reading the imports parses every file met; the imports a file's text holds are kept per text
(keyed by its SHA-256), so that hashing again in the same process costs reading the files, not
parsing them, and an edited file is parsed anew.
"""

from __future__ import annotations

import ast
import hashlib
import os
from collections.abc import Iterable
from pathlib import Path

PACKAGE = "mixopt"
PACKAGE_ROOT = Path(__file__).resolve().parents[1]


def module_file(name: str, root: Path = PACKAGE_ROOT, package: str = PACKAGE) -> Path:
    """The file of a package module (``mixopt.a.b`` -> ``a/b.py`` or ``a/b/__init__.py``)."""
    if name != package and not name.startswith(package + "."):
        raise ValueError(f"{name!r} is not a module of {package!r}")
    parts = name.split(".")[1:]
    if not parts:
        candidates: tuple[Path, ...] = (root / "__init__.py",)
    else:
        rel = Path(*parts)
        candidates = (root / rel.with_suffix(".py"), root / rel / "__init__.py")
    for p in candidates:
        if p.is_file():
            return p
    raise ValueError(f"no module {name!r} under {root}")


class _ModuleIndex:
    """The package's module files, listed once for a walk through its imports (a dict lookup
    where a ``stat`` per candidate file made :func:`source_files` spend most of its time in
    :mod:`pathlib`); the same answers as :func:`module_file`."""

    def __init__(self, root: Path, package: str):
        self.root, self.package = root, package
        self.files: dict[str, Path] = {}
        for folder, dirs, names in os.walk(root):
            dirs[:] = sorted(d for d in dirs if d != "__pycache__")
            rel = Path(folder).relative_to(root).parts
            for n in sorted(names):
                if not n.endswith(".py") or not os.path.isfile(os.path.join(folder, n)):
                    continue
                if n == "__init__.py":
                    self.files.setdefault(".".join((package, *rel)), Path(folder, n))
                else:  # ``a/b.py`` before ``a/b/__init__.py``, as module_file has it
                    self.files[".".join((package, *rel, n[:-3]))] = Path(folder, n)


def _lookup(name: str, index: _ModuleIndex) -> Path:
    if name != index.package and not name.startswith(index.package + "."):
        raise ValueError(f"{name!r} is not a module of {index.package!r}")
    if name not in index.files:
        raise ValueError(f"no module {name!r} under {index.root}")
    return index.files[name]


#: (SHA-256 of a file's text, its package path) -> what its import statements name (the cache
#: of the module docstring); a few hundred entries at most, one per version of each file
_IMPORTS: dict[tuple[str, tuple[str, ...]], tuple[tuple[str, tuple[str, ...]], ...]] = {}


def _import_statements(path: Path, here: list[str]) -> tuple[tuple[str, tuple[str, ...]], ...]:
    """``(target, names)`` of every import in ``path``'s text: ``from target import names`` (a
    relative target resolved against the package path ``here``) or ``import target``."""
    text = path.read_bytes()
    key = (hashlib.sha256(text).hexdigest(), tuple(here))
    if key not in _IMPORTS:
        found: list[tuple[str, tuple[str, ...]]] = []
        for node in ast.walk(ast.parse(text, str(path))):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    base = here[:len(here) - (node.level - 1)]
                    target = ".".join(base + ([node.module] if node.module else []))
                else:
                    target = node.module or ""
                found.append((target, tuple(a.name for a in node.names)))
            elif isinstance(node, ast.Import):
                found.extend((a.name, ()) for a in node.names)
        _IMPORTS[key] = tuple(found)
    return _IMPORTS[key]


def imported_modules(name: str, root: Path = PACKAGE_ROOT, package: str = PACKAGE) -> set[str]:
    """Package modules that ``name`` imports anywhere in its source (relative or absolute)."""
    return _imported(name, _ModuleIndex(root, package))


def _imported(name: str, index: _ModuleIndex) -> set[str]:
    path = _lookup(name, index)
    return _package_imports(path, name.split(".") if path.name == "__init__.py" else name.split(".")[:-1], index)


def file_imports(path: Path, root: Path = PACKAGE_ROOT, package: str = PACKAGE) -> set[str]:
    """Package modules that a file outside the package (a plug-in, a script) imports by absolute
    name (``from mixopt.optimisers import register``)."""
    return _package_imports(Path(path), [], _ModuleIndex(root, package))


def _package_imports(path: Path, here: list[str], index: _ModuleIndex) -> set[str]:
    package = index.package
    out: set[str] = set()
    for target, names in _import_statements(path, here):
        if target != package and not target.startswith(package + "."):
            continue
        if not names:  # ``import mixopt.spec.arm``
            out.add(target)
        for a in names:  # ``from . import structure`` names a module, not a variable
            sub = f"{target}.{a}"
            out.add(sub if sub in index.files else target)
    # a name that is not a module file (``mixopt.spec.arm.ArmSpec`` style) falls back to its module
    resolved = set()
    for m in out:
        while m not in index.files and "." in m:
            m = m.rsplit(".", 1)[0]
        resolved.add(m)
    return resolved


def package_modules(name: str, root: Path = PACKAGE_ROOT, package: str = PACKAGE) -> list[str]:
    """Every module of the sub-package ``name`` (for code it loads by name, e.g. a plug-in registry)."""
    base = module_file(name, root, package)
    if base.name != "__init__.py":
        raise ValueError(f"{name!r} is a module, not a package")
    return sorted(".".join((name, *p.relative_to(base.parent).with_suffix("").parts)).removesuffix(".__init__")
                  for p in base.parent.rglob("*.py") if "__pycache__" not in p.parts)


def source_files(modules: Iterable[str], root: Path = PACKAGE_ROOT, package: str = PACKAGE, *,
                 with_inits: bool = True) -> list[Path]:
    """Every file the given modules depend on inside the package: the modules, what they import
    (transitively), and the ``__init__`` of each package that contains one of them.

    ``with_inits=False`` leaves out the packages' ``__init__`` (and what only they import): for
    what a module's *code* computes, e.g. a generated C library, which the ``__init__`` that runs
    first cannot change; a code version keeps them (an ``__init__`` may re-bind names)."""
    index = _ModuleIndex(root, package)
    todo, seen = list(modules), set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        if with_inits:
            todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))  # the packages' __init__ run first
        todo.extend(_imported(m, index))
    return sorted({_lookup(m, index) for m in seen})


def package_data(files: Iterable[Path], suffixes: tuple[str, ...] = (".toml", ".json")) -> list[Path]:
    """The data files (``data/*.toml``, ``data/*.json``) of the packages the ``files`` sit in."""
    dirs = {Path(f).parent / "data" for f in files}
    return sorted(p for d in dirs if d.is_dir() for p in d.iterdir() if p.suffix in suffixes)


def source_hash(modules: Iterable[str], data: Iterable[str | Path] = (), *, packages: Iterable[str] = (),
                with_package_data: bool = False, root: Path = PACKAGE_ROOT, package: str = PACKAGE,
                length: int = 16) -> str:
    """SHA-256 (first ``length`` hex digits) over the path and bytes of :func:`source_files` of
    ``modules`` and of every module of ``packages``, of the ``data`` files (paths relative to
    the package root, or absolute) and, with ``with_package_data``, of the data folders of
    every package met (:func:`package_data`)."""
    mods = [*modules, *(m for pkg in packages for m in package_modules(pkg, root, package))]
    files = set(source_files(mods, root, package))
    if with_package_data:
        files.update(package_data(files))
    for d in data:
        p = Path(d) if Path(d).is_absolute() else root / d
        if not p.is_file():
            raise FileNotFoundError(f"data file {d!r} of the source hash does not exist ({p})")
        files.add(p)
    return digest(((p.relative_to(root).as_posix(), p.read_bytes()) for p in sorted(files)), length)


def digest(items: Iterable[tuple[str, bytes]], length: int = 16) -> str:
    """SHA-256 (first ``length`` hex digits) over ``(name, bytes)`` pairs in the order given: a
    file's path inside the package and its bytes, as :func:`source_hash` feeds it."""
    h = hashlib.sha256()
    for name, data in items:
        h.update(name.encode())
        h.update(data)
    return h.hexdigest()[:length]


__all__ = ["digest", "file_imports", "imported_modules", "module_file", "package_data", "package_modules",
           "source_files", "source_hash"]
