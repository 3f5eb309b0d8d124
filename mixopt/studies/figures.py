"""Figures of the studies (matplotlib, Agg backend, 200 dpi PNG, labelled axes with units)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fitness.fitness import OBJECTIVES

DPI = 200
COLORS = {"ga": "#1f77b4", "pso": "#ff7f0e", "de": "#2ca02c", "sqp": "#d62728", "nsga2": "#9467bd"}
LABELS = {"mass_kg": "mass (kg)", "stiffness_n_per_mm": "stiffness (N/mm)",
          "strength_margin_mpa": "strength margin (MPa)", "efficiency_pct": "energy efficiency (%)"}


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def compare_figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = _plt()
    methods = doc["settings"]["methods"]
    paths = []

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for m in methods:
        a = doc["per_method"][m]["anytime"]
        if not a["median"]:
            continue
        x = np.array(a["nfev"])
        med = np.array([np.nan if v is None else v for v in a["median"]], float)
        lo = np.array([np.nan if v is None else v for v in a["q25"]], float)
        hi = np.array([np.nan if v is None else v for v in a["q75"]], float)
        ax.plot(x, med, color=COLORS.get(m), label=m.upper())
        ax.fill_between(x, lo, hi, color=COLORS.get(m), alpha=0.2, linewidth=0)
    ax.set_xlabel("function evaluations")
    ax.set_ylabel("best-so-far fitness F (-)")
    ax.set_title("Convergence: median and interquartile range over runs")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    finite = [v for m in methods for v in doc["per_method"][m]["anytime"]["q25"] if v is not None]
    if finite:
        ax.set_ylim(bottom=max(min(finite), -1.0))
    fig.tight_layout()
    paths.append(out_dir / "compare_convergence.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    fig, axes = plt.subplots(1, 5, figsize=(14, 3.6))
    runs = [r for r in doc["runs"] if "fitness" in r]
    for ax, key in zip(axes, ["fitness", *OBJECTIVES]):
        data = [[(r["fitness"] if key == "fitness" else r["objectives"][key]) for r in runs if r["method"] == m]
                for m in methods]
        ax.boxplot(data, tick_labels=[m.upper() for m in methods])
        ax.set_title("final fitness F (-)" if key == "fitness" else LABELS[key], fontsize=10)
        ax.grid(alpha=0.3, axis="y")
    fig.suptitle("Final designs over runs")
    fig.tight_layout()
    paths.append(out_dir / "compare_boxplots.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    e = doc["ecdf"]
    for m in methods:
        if e["fraction"].get(m):
            ax.step(e["nfev"], e["fraction"][m], where="post", color=COLORS.get(m), label=m.upper())
    ax.set_xlabel("function evaluations")
    ax.set_ylabel("fraction of (run, target) pairs reached")
    ax.set_ylim(0, 1.02)
    t = e["targets"]
    if t:
        ax.set_title(f"ECDF over {len(t)} fitness targets {t[0]:.3f}-{t[-1]:.3f}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    paths.append(out_dir / "compare_ecdf.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths


# -- working-condition surfaces (paper Figures 4-5) -------------------------------------------------------
DESIGN_COLORS = {"baseline": "#1f77b4", "optimised": "#d62728"}


def _legend_proxy(**kw):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    if kw.pop("patch", False):
        return Patch(**kw)
    return Line2D([], [], **kw)


def surface_figures(doc: dict, out_dir: Path) -> list[Path]:
    """Figure 4 (3-D surfaces and maps of the as-built fitness) and Figure 5 (simulated points vs
    the fitted response surface) from a ``surfaces.json`` document."""
    plt = _plt()
    from matplotlib import cm, colors

    out_dir = Path(out_dir)
    L = np.array(doc["loads_n"], float)
    A = np.array(doc["angles_deg"], float)
    LL, AA = np.meshgrid(L, A, indexing="ij")
    names = list(doc["designs"])
    grids = {n: np.array(doc["designs"][n]["grid"]["fitness"], float) for n in names}
    zmin = min(np.nanmin(g) for g in grids.values())
    zmax = max(np.nanmax(g) for g in grids.values())
    norm = colors.Normalize(zmin, zmax)
    cmap = plt.get_cmap("viridis")
    paths = []

    # Figure 4: 3-D surfaces
    fig = plt.figure(figsize=(6.0 * len(names) + 1.2, 5.6))
    for k, n in enumerate(names):
        r = doc["designs"][n]
        F = grids[n]
        mech = np.array(r["grid"]["mechanics_ok"], bool)
        ax = fig.add_axes([0.01 + k * 0.43, 0.1, 0.43, 0.8], projection="3d")
        fc = cmap(norm(F))
        fc[~mech] = fc[~mech] * 0.55 + 0.45 * np.array([0.5, 0.5, 0.5, 1.0])  # overload etc.: greyed
        ax.plot_surface(LL, AA, F, facecolors=fc, rstride=1, cstride=1, linewidth=0.2, edgecolor="0.2",
                        alpha=0.9, shade=False)
        b = r["workspace_band_deg"]
        if b["lo_deg"] is not None:
            mid = 0.5 * (b["lo_deg"] + b["hi_deg"])
            j = int(np.argmin(np.abs(A - mid)))
            ax.plot(L, np.full_like(L, A[j]), F[:, j] + 0.01, color="#ff7f0e", lw=3, zorder=10)
        ax.set_xlabel("tool load L (N)", labelpad=8)
        ax.set_ylabel("boom angle (deg)", labelpad=8)
        ax.set_zlabel("fitness F (-)", labelpad=6)
        ax.set_zlim(zmin, zmax)
        ax.set_title(f"{n}: F = {r['design_metrics']['fitness_raw']:.3f} at the design condition "
                     "(300 N, 30 deg)", fontsize=10)
        ax.view_init(elev=26, azim=-50)
    handles = [_legend_proxy(color="#ff7f0e", lw=3, label="tool reaches the pan (the grid angle in its band)"),
               _legend_proxy(patch=True, facecolor="0.6", label="greyed: drive overload or other constraint broken")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, cax=fig.add_axes([0.9, 0.2, 0.015, 0.6]), label="fitness F (-)")
    fig.suptitle("Figure 4: fitness over working conditions, designs as built (our model)", y=0.97)
    paths.append(out_dir / "surfaces_fig4.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    # Figure 4 as maps, with the boundaries
    fig, axes = plt.subplots(1, len(names), figsize=(6.4 * len(names), 5.0), squeeze=False, sharey=True)
    from matplotlib.ticker import MaxNLocator

    levels = MaxNLocator(nbins=14).tick_values(zmin, zmax)
    for ax, n in zip(axes[0], names):
        r = doc["designs"][n]
        F = grids[n]
        mech = np.array(r["grid"]["mechanics_ok"], bool)
        cs = ax.contourf(AA, LL, F, levels=levels, cmap=cmap, norm=norm)
        if np.nanmin(F) < 0.7 < np.nanmax(F):
            ax.contour(AA, LL, F, levels=[0.7], colors="w", linewidths=1.8, linestyles="--")
        rel = r["c14"]["relative_threshold"]
        if np.nanmin(F) < rel < np.nanmax(F):
            ax.contour(AA, LL, F, levels=[rel], colors="w", linewidths=1.2, linestyles=":")
        if (~mech).any():
            ax.contourf(AA, LL, (~mech).astype(float), levels=[0.5, 1.5], colors="none", hatches=["xx"])
            ax.contour(AA, LL, (~mech).astype(float), levels=[0.5], colors="k", linewidths=0.8)
        b = r["workspace_band_deg"]
        if b["lo_deg"] is not None:  # at least 1.5 deg wide, so that a sliver stays visible
            mid, half = 0.5 * (b["lo_deg"] + b["hi_deg"]), max(0.5 * b["width_deg"], 0.75)
            ax.axvspan(mid - half, mid + half, facecolor="#ff7f0e", alpha=0.6, edgecolor="#ff7f0e", lw=1.0)
        bb = r["c14"]["best_band_deg"]
        for v in bb:
            ax.axvline(v, color="m", lw=1.2, ls="-.")
        ax.axvspan(60, 120, ymin=0.965, ymax=1.0, color="0.15", lw=0)
        ax.set_xlabel("boom angle (deg)")
        ax.set_title(n, fontsize=10)
        ax.set_xlim(A.min(), A.max())
    axes[0][0].set_ylabel("tool load L (N)")
    fig.subplots_adjust(left=0.07, right=0.88, bottom=0.24, top=0.9, wspace=0.08)
    fig.colorbar(cs, cax=fig.add_axes([0.9, 0.24, 0.015, 0.66]), label="fitness F (-)")
    handles = [_legend_proxy(color="w", ls="--", lw=1.8, label="F = 0.7 (paper's threshold)"),
               _legend_proxy(color="w", ls=":", lw=1.2, label="F = 0.7/0.9 x our max (relative)"),
               _legend_proxy(patch=True, facecolor="#ff7f0e", alpha=0.55, label="tool reaches the pan"),
               _legend_proxy(patch=True, facecolor="none", hatch="xx", edgecolor="k",
                             label="drive overload / constraint broken"),
               _legend_proxy(color="m", ls="-.", lw=1.2, label="best angle band"),
               _legend_proxy(patch=True, facecolor="0.15", label="paper's 60-120 deg band (bar at the top)")]
    leg = fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=8.5, frameon=True,
                     bbox_to_anchor=(0.47, 0.01))
    leg.get_frame().set_facecolor("0.92")
    fig.suptitle("Figure 4 (maps): fitness over working conditions, designs as built")
    paths.append(out_dir / "surfaces_fig4_map.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    # Figure 5: simulated points vs the fitted response surface
    sampled = [n for n in names if doc["designs"][n].get("samples")]
    if sampled:
        from .surfaces import ResponseSurface

        main = "optimised" if "optimised" in sampled else sampled[0]
        r = doc["designs"][main]
        sd = r["surface"]
        surf = ResponseSurface(sd["basis"], tuple(map(tuple, sd["powers"])), tuple(sd["coef"]),
                               tuple(sd["load_range"]), tuple(sd["angle_range"]))
        Lf, Af = np.meshgrid(np.linspace(L.min(), L.max(), 41), np.linspace(A.min(), A.max(), 46), indexing="ij")
        Ff = surf(Lf, Af).reshape(Lf.shape)
        fig = plt.figure(figsize=(13.5, 5.6))
        ax = fig.add_subplot(1, 2, 1, projection="3d")
        ax.plot_surface(Lf, Af, Ff, cmap=cmap, norm=norm, alpha=0.45, linewidth=0, antialiased=True)
        ax.plot_wireframe(Lf, Af, Ff, rstride=5, cstride=5, color="0.35", linewidth=0.4)
        S = r["samples"]
        ls, as_, fs = (np.array([s[k] for s in S], float) for k in ("load_n", "boom_deg", "fitness_sim"))
        fp = surf(ls, as_)
        for a, b, c, d in zip(ls, as_, fs, fp):
            ax.plot([a, a], [b, b], [c, d], color="k", lw=0.7)
        ax.scatter(ls, as_, fs, color="#1f4fd6", edgecolor="k", s=30, depthshade=False,
                   label="sampled: MuJoCo high-fidelity simulation")
        ax.set_xlabel("tool load L (N)", labelpad=8)
        ax.set_ylabel("boom angle (deg)", labelpad=8)
        ax.set_zlabel("fitness F (-)", labelpad=6)
        ax.view_init(elev=22, azim=-128)
        ax.set_title(f"{main}: points vs {sd['basis']} response surface fitted to the model grid", fontsize=10)
        ax.legend(loc="upper left", fontsize=8)
        ax2 = fig.add_subplot(1, 2, 2)
        lo = min(min(min(s["fitness_sim"] for s in doc["designs"][n]["samples"]) for n in sampled), zmin)
        hi = max(max(max(s["fitness_sim"] for s in doc["designs"][n]["samples"]) for n in sampled), zmax)
        pad = 0.05 * (hi - lo)
        xs = np.linspace(lo - pad, hi + pad, 2)
        ax2.plot(xs, xs, color="k", lw=1, label="equality")
        ax2.fill_between(xs, xs * 0.95, xs * 1.05, color="0.8", alpha=0.6, label="+-5 % of the surface (paper)")
        for n in sampled:
            rr = doc["designs"][n]
            sd = rr["surface"]
            sf = ResponseSurface(sd["basis"], tuple(map(tuple, sd["powers"])), tuple(sd["coef"]),
                                 tuple(sd["load_range"]), tuple(sd["angle_range"]))
            S = rr["samples"]
            pred = sf([s["load_n"] for s in S], [s["boom_deg"] for s in S])
            sim = np.array([s["fitness_sim"] for s in S])
            wk = np.array([s["workspace_ok"] for s in S], bool)
            st = rr["stats"]["samples_vs_surface"]
            ax2.scatter(pred[~wk], sim[~wk], color=DESIGN_COLORS.get(n), s=22, alpha=0.8,
                        label=f"{n} (max {st['max_rel_pct']:.1f} %, mean {st['mean_rel_pct']:.1f} %)")
            if wk.any():
                ax2.scatter(pred[wk], sim[wk], color=DESIGN_COLORS.get(n), s=60, marker="*", edgecolor="k",
                            label=f"{n}: tool in the pan")
        ax2.set_xlim(lo - pad, hi + pad)
        ax2.set_ylim(lo - pad, hi + pad)
        ax2.set_aspect("equal")
        ax2.set_xlabel("fitted surface F (-)")
        ax2.set_ylabel("simulated point F (-)")
        ax2.grid(alpha=0.3)
        ax2.legend(fontsize=8, loc="upper left")
        ax2.set_title("parity: simulated points against the surface", fontsize=10)
        fig.suptitle("Figure 5: points sampled from the independent simulation vs the fitted surface "
                     "(a simulation, not a physical test)", fontsize=11)
        fig.subplots_adjust(left=0.02, right=0.97, bottom=0.1, top=0.88, wspace=0.15)
        paths.append(out_dir / "surfaces_fig5.png")
        fig.savefig(paths[-1], dpi=DPI)
        plt.close(fig)
    return paths


# -- before / after (paper Figures 1-3) ----------------------------------------------------------------------
_BA_AXES = (("mass_kg", "mass\n(inverted)"), ("stiffness_n_per_mm", "stiffness"),
            ("strength_margin_mpa", "strength\nmargin"), ("efficiency_pct", "energy\nefficiency"),
            ("fitness", "fitness F"))


def before_after_figures(doc: dict, out_dir: Path) -> list[Path]:
    """Figures 1-3 of the paper from a ``before_after.json`` document."""
    plt = _plt()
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
