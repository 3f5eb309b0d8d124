"""A hash of the source a result depends on, found by following the package's imports.

``source_hash(["mixopt.problem.problem"], data=[...])`` hashes that module, every module of
the package it imports (at module level or inside a function, transitively), the
``__init__`` of every package on the way, and the data files it is told about. Nobody keeps
a list of source files by hand: a new module that the model imports is in the hash the
moment it is imported. Only the standard library is used (the lowest layer may not import
anything of the package, and reading the imports must not import them).
"""

from __future__ import annotations

import ast
import hashlib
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


def _is_module(name: str, root: Path, package: str) -> bool:
    try:
        module_file(name, root, package)
        return True
    except ValueError:
        return False


def imported_modules(name: str, root: Path = PACKAGE_ROOT, package: str = PACKAGE) -> set[str]:
    """Package modules that ``name`` imports anywhere in its source (relative or absolute)."""
    path = module_file(name, root, package)
    here = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = here[:len(here) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            if target != package and not target.startswith(package + "."):
                continue
            for a in node.names:  # ``from . import structure`` names a module, not a variable
                sub = f"{target}.{a.name}"
                out.add(sub if _is_module(sub, root, package) else target)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names if a.name == package or a.name.startswith(package + "."))
    # a name that is not a module file (``mixopt.spec.arm.ArmSpec`` style) falls back to its module
    resolved = set()
    for m in out:
        while not _is_module(m, root, package):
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
    todo, seen = list(modules), set()
    while todo:
        m = todo.pop()
        if m in seen:
            continue
        seen.add(m)
        parts = m.split(".")
        if with_inits:
            todo.extend(".".join(parts[:i]) for i in range(1, len(parts)))  # the packages' __init__ run first
        todo.extend(imported_modules(m, root, package))
    return sorted({module_file(m, root, package) for m in seen})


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
    h = hashlib.sha256()
    for p in sorted(files):
        h.update(p.relative_to(root).as_posix().encode())
        h.update(p.read_bytes())
    return h.hexdigest()[:length]


__all__ = ["imported_modules", "module_file", "package_data", "package_modules", "source_files", "source_hash"]
