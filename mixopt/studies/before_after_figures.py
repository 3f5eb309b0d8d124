"""Figures of the before/after study: paper Figures 1 (radar), 2 (waterfall) and 3 (circular chart)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.plotting import DESIGN_COLORS, DPI, pyplot

_BA_AXES = (("mass_kg", "mass\n(inverted)"), ("stiffness_n_per_mm", "stiffness"),
            ("strength_margin_mpa", "strength\nmargin"), ("efficiency_pct", "energy\nefficiency"),
            ("fitness", "fitness F"))


def before_after_figures(doc: dict, out_dir: Path) -> list[Path]:
    """Figures 1-3 of the paper from a ``before_after.json`` document."""
    plt = pyplot()
    out_dir = Path(out_dir)
    paths = []
    names = ("baseline", "optimised")
    val = {n: list(doc["designs"][n]["scores"]) + [doc["designs"][n]["metrics"]["fitness_raw"]] for n in names}
    head = doc["headline"]

    # Figure 1: radar of the normalised indices
    labels = [lab for _, lab in _BA_AXES]
    ang = np.linspace(0, 2 * np.pi, len(labels), endpoint=False)
    fig = plt.figure(figsize=(6.8, 6.4))
    ax = fig.add_subplot(projection="polar")
    rmax = max(1.0, max(max(v) for v in val.values()) * 1.1)
    rmin = min(0.0, min(min(v) for v in val.values()) * 1.1)
    for n in names:
        v = np.array(val[n])
        a = np.r_[ang, ang[:1]]
        ax.plot(a, np.r_[v, v[:1]], color=DESIGN_COLORS[n], lw=2, marker="o", label=n)
        ax.fill(a, np.r_[v, v[:1]], color=DESIGN_COLORS[n], alpha=0.18)
    for t, vb, vo in zip(ang, val["baseline"], val["optimised"]):
        for n, r, other in (("baseline", vb, vo), ("optimised", vo, vb)):
            off = 0.1 * (rmax - rmin) * (1 if r >= other else -1)
            ax.text(t, min(max(r + off, rmin + 0.03), rmax - 0.03), f"{r:.2f}", color=DESIGN_COLORS[n], fontsize=8.5,
                    ha="center", va="center", fontweight="bold",
                    bbox=dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none", alpha=0.8))
    ax.set_xticks(ang, labels, fontsize=9.5)
    ax.tick_params(axis="x", pad=20)
    ax.tick_params(axis="y", labelsize=8, labelcolor="0.4")
    ax.set_ylim(rmin, rmax)
    ax.set_rlabel_position(180 / len(labels))
    ax.set_title("Figure 1: normalised indices before and after optimisation\n"
                 "(min-max scores over the design-space sample; mass inverted: 1 = lightest)", fontsize=10, pad=24)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=9)
    fig.tight_layout()
    paths.append(out_dir / "before_after_fig1_radar.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    # Figure 2: waterfall of the fitness change, split by objective
    w = np.array(doc["weights"])
    sb, so = np.array(doc["designs"]["baseline"]["scores"]), np.array(doc["designs"]["optimised"]["scores"])
    contrib = w * (so - sb)
    Fb, Fo = val["baseline"][-1], val["optimised"][-1]
    fig, ax = plt.subplots(figsize=(9.6, 5.4))
    x = np.arange(6)
    ax.bar(0, Fb, color=DESIGN_COLORS["baseline"], width=0.6)
    ax.text(0, Fb + 0.01, f"{Fb:.3f}", ha="center", va="bottom", fontsize=9)
    level = Fb
    keys = [k for k, _ in _BA_AXES[:4]]
    for i, (k, c) in enumerate(zip(keys, contrib), start=1):
        bottom = level if c >= 0 else level + c
        ax.bar(i, abs(c), bottom=bottom, color="#2ca02c" if c >= 0 else "#d62728", width=0.6)
        ax.plot([i - 1 + 0.3, i - 0.3], [level, level], color="k", lw=0.8)
        h = head[k]
        top = max(level, level + c)
        ax.text(i, top + 0.01, f"{c:+.3f}\nours {h['change_pct']:+.1f} %\npaper {h['paper_change_pct']:+.1f} %",
                ha="center", va="bottom", fontsize=8.5)
        level += c
    ax.plot([4 + 0.3, 5 - 0.3], [level, level], color="k", lw=0.8)
    ax.bar(5, Fo, color=DESIGN_COLORS["optimised"], width=0.6)
    ax.text(5, Fo + 0.01, f"{Fo:.3f}\nours {head['fitness']['change_pct']:+.1f} %\n"
                          f"paper {head['fitness']['paper_change_pct']:+.1f} %", ha="center", va="bottom", fontsize=8.5)
    ax.set_xticks(x, ["baseline F", "mass\n(lighter)", "stiffness", "strength\nmargin", "energy\nefficiency",
                      "optimised F"])
    ax.set_ylabel("fitness F (-) and weighted contribution w_k x score change (-)")
    ax.set_ylim(0, max(Fo, Fb, level) * 1.28)
    ax.grid(alpha=0.3, axis="y")
    ax.set_title("Figure 2: waterfall of the improvement - the fitness change split into the AHP-weighted score\n"
                 "changes of the four objectives, each labelled with the objective's own change (ours and paper's)",
                 fontsize=10)
    fig.tight_layout()
    paths.append(out_dir / "before_after_fig2_waterfall.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    # Figure 3: circular chart of the five improvements
    keys = [k for k, _ in _BA_AXES]
    ours = np.array([head[k]["improvement_pct"] for k in keys])
    paper = np.array([abs(head[k]["paper_change_pct"]) for k in keys])  # the paper words all five as improvements
    lab = ["mass\nreduction", "stiffness\nincrease", "strength\nincrease", "efficiency\nimprovement", "fitness\ngain"]
    fig = plt.figure(figsize=(7.4, 7.0))
    ax = fig.add_subplot(projection="polar")
    ang = np.linspace(0, 2 * np.pi, len(keys), endpoint=False)
    width = 2 * np.pi / len(keys) * 0.36
    lo = min(0.0, ours.min()) - 10
    hi = max(ours.max(), paper.max()) * 1.18
    ax.set_ylim(lo, hi)
    ax.set_rorigin(lo - 0.35 * (hi - lo))
    ax.bar(ang - width / 2, ours, width=width, bottom=0, color=["#2ca02c" if v >= 0 else "#d62728" for v in ours],
           alpha=0.85, edgecolor="k", label="ours (red: got worse)")
    ax.bar(ang + width / 2, paper, width=width, bottom=0, color="0.75", edgecolor="k", hatch="//", label="paper")
    th = np.linspace(0, 2 * np.pi, 200)
    ax.plot(th, np.zeros_like(th), color="k", lw=1.2)
    box = dict(boxstyle="round,pad=0.15", facecolor="white", edgecolor="none", alpha=0.85)
    for a, v in zip(ang, ours):
        ax.text(a - width / 2, v + (0.06 * (hi - lo) if v >= 0 else -0.08 * (hi - lo)), f"{v:+.1f} %",
                ha="center", va="center", fontsize=8.5, fontweight="bold", bbox=box)
    for a, v in zip(ang, paper):
        ax.text(a + width / 2, v + 0.06 * (hi - lo), f"{v:.1f} %", ha="center", va="center", fontsize=8,
                color="0.25", bbox=box)
    ax.set_xticks(ang, lab, fontsize=9)
    ax.tick_params(axis="x", pad=14)
    ax.tick_params(axis="y", labelsize=8, labelcolor="0.4")
    ax.set_rlabel_position(180 / len(keys))
    ax.set_title("Figure 3: improvements after optimisation (%), ours vs the paper\n"
                 "(positive = better; the black circle is 0 %)", fontsize=10, pad=18)
    ax.legend(loc="lower center", bbox_to_anchor=(0.5, -0.14), ncol=2, fontsize=9)
    fig.tight_layout()
    paths.append(out_dir / "before_after_fig3_circular.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths
