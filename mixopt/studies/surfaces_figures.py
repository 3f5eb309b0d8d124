"""Figures of the working-condition study: paper Figures 4 (fitness surfaces) and 5 (simulated points vs the
fitted response surface)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.plotting import DESIGN_COLORS, DPI, legend_proxy, pyplot
from .response_surface import ResponseSurface


def surface_figures(doc: dict, out_dir: Path) -> list[Path]:
    """Figure 4 (3-D surfaces and maps of the as-built fitness) and Figure 5 (simulated points vs
    the fitted response surface) from a ``surfaces.json`` document."""
    plt = pyplot()
    from matplotlib import cm, colors  # lazy with pyplot (start-up cost)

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
    handles = [legend_proxy(color="#ff7f0e", lw=3, label="tool reaches the pan (the grid angle in its band)"),
               legend_proxy(patch=True, facecolor="0.6", label="greyed: drive overload or other constraint broken")]
    fig.legend(handles=handles, loc="lower center", ncol=2, fontsize=9, frameon=False)
    sm = cm.ScalarMappable(norm=norm, cmap=cmap)
    fig.colorbar(sm, cax=fig.add_axes([0.9, 0.2, 0.015, 0.6]), label="fitness F (-)")
    fig.suptitle("Figure 4: fitness over working conditions, designs as built (our model)", y=0.97)
    paths.append(out_dir / "surfaces_fig4.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    # Figure 4 as maps, with the boundaries
    fig, axes = plt.subplots(1, len(names), figsize=(6.4 * len(names), 5.0), squeeze=False, sharey=True)
    from matplotlib.ticker import MaxNLocator  # lazy with pyplot (start-up cost)

    # eight colour bands spanning exactly the data's range (no band beyond the data), so the
    # colour bar starts at the lowest fitness on the maps and ends at the highest
    levels = np.linspace(zmin, zmax, 9)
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
        if (~mech).any():  # a light veil and its outline: the colours beneath stay readable
            ax.contourf(AA, LL, (~mech).astype(float), levels=[0.5, 1.5], colors=["0.85"], alpha=0.45)
            ax.contourf(AA, LL, (~mech).astype(float), levels=[0.5, 1.5], colors="none", hatches=["//"])
            ax.contour(AA, LL, (~mech).astype(float), levels=[0.5], colors="0.1", linewidths=0.9)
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
    cbar = fig.colorbar(cs, cax=fig.add_axes([0.9, 0.24, 0.015, 0.66]),
                        label="fitness F (-); above 1: better than every sampled design")
    cbar.set_ticks([t for t in MaxNLocator(nbins=8).tick_values(zmin, zmax) if zmin <= t <= zmax])
    cbar.ax.set_ylim(zmin, zmax)
    handles = [legend_proxy(color="w", ls="--", lw=1.8, label="F = 0.7 (paper's threshold)"),
               legend_proxy(color="w", ls=":", lw=1.2, label="F = 0.7/0.9 x our max (relative)"),
               legend_proxy(patch=True, facecolor="#ff7f0e", alpha=0.55, label="tool reaches the pan"),
               legend_proxy(patch=True, facecolor="0.85", hatch="//", edgecolor="0.1",
                             label="drive overload / constraint broken"),
               legend_proxy(color="m", ls="-.", lw=1.2, label="best angle band"),
               legend_proxy(patch=True, facecolor="0.15", label="paper's 60-120 deg band (bar at the top)")]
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
