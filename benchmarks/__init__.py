"""``python -m benchmarks.X`` from a checkout: the commands live in :mod:`mixopt.commands`.

This folder is not installed (``pyproject.toml`` packages only ``mixopt*``); an installed
package runs the same commands as ``mixopt X``. ``benchmarks.X`` resolves to
``mixopt/commands/X.py`` through this package's search path, so each command has one file
and ``python -m benchmarks.X`` runs exactly what ``python -m mixopt.commands.X`` runs.
"""

from pathlib import Path

__path__.append(str(Path(__file__).resolve().parents[1] / "mixopt" / "commands"))
