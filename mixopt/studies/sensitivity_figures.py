"""Figures of the GA rate sensitivity study: heat maps of the grid and convergence curves."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np

from ..harness.plotting import DPI, pyplot


def figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = pyplot()
    from matplotlib.patches import Rectangle  # lazy with pyplot (start-up cost)

    st, g = doc["settings"], doc["grid"]
    pcs, pms = st["pc"], st["pm"]
    best = doc["claims"]["C12"]["parts"].get("best", {})
    region = {(c["pc"], c["pm"]) for c in best.get("region_cells", [])}
    bc = best.get("best_cell")
    paths = []

    fig, axes = plt.subplots(1, 2, figsize=(12, 5.0))
    panels = [("mean_fitness", "mean final fitness F (-)", "viridis", "{:.3f}"),
              ("mean_convergence_generation", "mean convergence generation (generations)", "magma_r", "{:.0f}")]
    for ax, (key, label, cmap, fmt) in zip(axes, panels):
        a = np.array([[np.nan if v is None else v for v in row] for row in g[key]], float)
        im = ax.imshow(a, origin="lower", cmap=cmap, aspect="auto")
        cb = fig.colorbar(im, ax=ax, shrink=0.9)
        cb.set_label(label)
        ax.set_xticks(range(len(pms)), [f"{v:g}" for v in pms])
        ax.set_yticks(range(len(pcs)), [f"{v:g}" for v in pcs])
        ax.set_xlabel("mutation rate pm (per gene, -)")
        ax.set_ylabel("crossover rate pc (per pair, -)")
        finite = a[np.isfinite(a)]
        mid = 0.5 * (finite.min() + finite.max()) if len(finite) else 0
        for (i, pc), (j, pm) in itertools.product(enumerate(pcs), enumerate(pms)):
            if np.isfinite(a[i, j]):
                light = (a[i, j] < mid) if cmap == "viridis" else (a[i, j] > mid)
                ax.text(j, i, fmt.format(a[i, j]), ha="center", va="center", fontsize=8,
                        color="white" if light else "black")
            if (pc, pm) in region:
                ax.add_patch(Rectangle((j - 0.5, i - 0.5), 1, 1, fill=False, edgecolor="red", linewidth=2))
            if bc and np.isclose(pc, bc["pc"]) and np.isclose(pm, bc["pm"]):
                ax.plot(j + 0.32, i + 0.3, marker="*", markersize=12, color="white", markeredgecolor="black",
                        linestyle="none")
        ax.set_title(label.split(" (")[0], fontsize=11)
    fig.suptitle(f"GA operator sensitivity: {st['seeds']} seeds per cell, budget {st['budget']} evaluations "
                 "(red frame: the paper's recommended cells; star: best mean fitness)", fontsize=10)
    fig.tight_layout()
    paths.append(out_dir / "sensitivity_heatmaps.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    curves = doc.get("curves", {})
    if curves:
        # left: the whole run; right: the end of the runs, where the settings separate
        fig, axes = plt.subplots(1, 2, figsize=(11.5, 4.4))
        cmap = plt.get_cmap("plasma")
        means = {}
        for j, pm in enumerate(pms):
            cs = [np.array(curves[f"{i},{j}"]) for i in range(len(pcs)) if f"{i},{j}" in curves]
            if cs:
                n = min(len(c) for c in cs)
                means[pm] = np.mean([c[:n] for c in cs], axis=0)
        n = min(len(y) for y in means.values())
        start = n // 2
        for j, pm in enumerate(pms):
            if pm not in means:
                continue
            y = means[pm][:n]
            for ax, lo in zip(axes, (0, start)):
                ax.plot(np.arange(lo, n), y[lo:], color=cmap(j / max(1, len(pms) - 1) * 0.85), label=f"pm = {pm:g}")
        top = max(float(y[:n].max()) for y in means.values())
        first = min(float(y[0]) for y in means.values())
        axes[0].set_ylim(max(first, top - 0.6) - 0.01, top + 0.01)
        tail = np.concatenate([y[start:n] for y in means.values()])
        pad = max(1e-4, 0.1 * (tail.max() - tail.min()))
        axes[1].set_ylim(tail.min() - pad, tail.max() + pad)
        axes[0].set_title("whole run", fontsize=10)
        axes[1].set_title(f"generations {start}-{n - 1} (zoom)", fontsize=10)
        for ax in axes:
            ax.set_xlabel("generation")
            ax.set_ylabel("mean best-so-far fitness F (-)")
            ax.grid(alpha=0.3)
        axes[1].legend(loc="lower right", fontsize=8)
        fig.suptitle("Convergence by mutation rate (mean over the pc cells and seeds)", fontsize=11)
        fig.tight_layout()
        paths.append(out_dir / "sensitivity_convergence.png")
        fig.savefig(paths[-1], dpi=DPI)
        plt.close(fig)
    return paths
