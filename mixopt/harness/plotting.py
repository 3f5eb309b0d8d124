"""Shared figure settings: matplotlib on the Agg backend, 200 dpi PNG, one colour per method,
axis labels with units for the four objectives."""

from __future__ import annotations

DPI = 200
COLORS = {"ga": "#1f77b4", "pso": "#ff7f0e", "de": "#2ca02c", "sqp": "#d62728", "nsga2": "#9467bd"}
LABELS = {"mass_kg": "mass (kg)", "stiffness_n_per_mm": "stiffness (N/mm)",
          "strength_margin_mpa": "strength margin (MPa)", "efficiency_pct": "energy efficiency (%)"}
#: a reference design and the design found, when a figure sets the two side by side
DESIGN_COLORS = {"baseline": "#1f77b4", "optimised": "#d62728"}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (files only, no display).

    Imported here, not at module level: matplotlib costs about a second at start-up and only
    the figure writers need it (lazy for start-up cost)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def legend_proxy(**kw):
    """A legend entry without a plotted artist: a patch (``patch=True``) or a line."""
    from matplotlib.lines import Line2D  # lazy with pyplot (start-up cost)
    from matplotlib.patches import Patch

    if kw.pop("patch", False):
        return Patch(**kw)
    return Line2D([], [], **kw)
