"""Sphinx configuration of the mixopt documentation (``python3 tasks.py docs``).

The API reference is autodoc over the package's numpydoc docstrings; the pages that the
README and ``results/README.md`` already hold are included from them (MyST), so that the
text, and its numbers, live in one place.
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the checkout's package, also when it is not installed

import mixopt  # noqa: E402 - after the path is set

project = "mixopt"
author = "the mixopt developers"
release = version = mixopt.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.viewcode",
    "numpydoc",
    "myst_parser",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build"]

# autodoc imports the modules it documents: every module here imports cheaply (the model
# is built when a problem is made, not on import)
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # numpydoc writes the types from the docstrings
# numpydoc: no autosummary tables of class members (autodoc lists them already)
numpydoc_show_class_members = False
numpydoc_xref_param_type = False

# every cross-reference must resolve, so that a broken docstring reference fails the build
nitpicky = True
# other libraries' classes (autodoc's "Bases:" lines): no inventory of theirs is fetched (the
# build runs offline), so they cannot resolve
nitpick_ignore = [("py:class", "collections.abc.Mapping"), ("py:class", "casadi.casadi.Function"),
                  ("py:class", "casadi.casadi.Callback"), ("py:class", "enum.StrEnum")]

# headings of the included README sections start below level 1, by design
suppress_warnings = ["myst.header"]
myst_heading_anchors = 3

html_theme = "alabaster"
html_theme_options = {"description": "Structural design of concrete-mixing manipulators", "fixed_sidebar": True}
html_static_path: list[str] = []
