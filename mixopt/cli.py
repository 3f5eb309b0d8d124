"""The ``mixopt`` console script: ``mixopt <command> [options]``, one command per module of
:mod:`mixopt.commands` (``mixopt compare --quick``, ``mixopt validate``, ...).

From a checkout ``python -m benchmarks.<command>`` runs the same module. ``mixopt --help``
lists the commands with the first line of each module's docstring, read from the source
(not imported, so the list appears without loading CasADi).
"""

from __future__ import annotations

import ast
import importlib
import sys
from importlib import resources

#: helpers of the commands, not commands themselves
NOT_COMMANDS = frozenset({"common"})


def commands() -> dict[str, str]:
    """Command name -> one-line description, for every command module."""
    out = {}
    for entry in sorted(resources.files("mixopt.commands").iterdir(), key=lambda e: e.name):
        name = entry.name.removesuffix(".py")
        if not entry.name.endswith(".py") or name.startswith("_") or name in NOT_COMMANDS:
            continue
        doc = ast.get_docstring(ast.parse(entry.read_text())) or ""
        out[name] = doc.strip().splitlines()[0] if doc.strip() else ""
    return out


def usage() -> str:
    cmds = commands()
    width = max(map(len, cmds))
    lines = ["usage: mixopt <command> [options]   (mixopt <command> --help for a command's options)", "",
             "commands:"]
    lines += [f"  {name:<{width}}  {doc}" for name, doc in cmds.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ("-h", "--help"):
        print(usage())
        return 0 if argv else 2
    name, rest = argv[0], argv[1:]
    if name not in commands():
        print(f"mixopt: error: unknown command {name!r}; choose from {', '.join(commands())}", file=sys.stderr)
        return 2
    # imported only once chosen: each command loads the model stack it needs, no more
    module = importlib.import_module(f"mixopt.commands.{name}")
    return int(module.main(rest) or 0)


if __name__ == "__main__":
    sys.exit(main())
