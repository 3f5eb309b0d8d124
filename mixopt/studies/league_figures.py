"""Figures of the league (:mod:`.league`): the target ECDFs and the gap box plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.plotting import DPI, pyplot

#: line styles by family, so that 18 methods stay apart in two panels
STYLES = {"gradient": "-", "hybrid": "-.", "evolutionary": "--"}


def league_figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = pyplot()
    from matplotlib.ticker import FuncFormatter, LogLocator  # lazy with pyplot (start-up cost)

    methods, per = doc["settings"]["methods"], doc["per_method"]
    cmap = plt.get_cmap("tab20")
    colour = {m: cmap(i % 20) for i, m in enumerate(methods)}  # one palette: 18 distinct colours
    e = doc["ecdf"]
    paths = []

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8), sharey=True)
    drawn = 0
    for ax, key, label in ((axes[0], "eq", "evaluation-equivalents"), (axes[1], "wall", "wall time (s)")):
        grid = np.asarray(e[key]["grid"], float)
        for m in methods:
            frac = e[key]["fraction"].get(m)
            if frac:
                ax.step(grid, frac, where="post", color=colour[m], linestyle=STYLES.get(per[m]["family"], "--"),
                        label=m)
                drawn += int(np.any(np.asarray(frac) > 0))
        ax.set_xscale("log")
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    if drawn == 0:  # no run reached even the 30 % target: say so rather than show flat lines
        raise ValueError("league_ecdf: no method reached any target; the ECDF would be empty")
    axes[0].set_ylabel("fraction of (run, target) pairs reached")
    axes[0].set_ylim(0, 1.02)
    gp = e["target_gaps_pct"]
    fig.suptitle(f"ECDF over {len(gp)} gap targets to F_ref, {gp[0]:g} % -> {gp[-1]:g} % (log-spaced)")
    axes[1].legend(loc="upper left", fontsize=7, ncol=2)
    fig.tight_layout()
    paths.append(out_dir / "league_ecdf.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(max(6.4, 0.6 * len(methods) + 2), 4.8))
    data, labels = [], []
    for m in methods:
        runs = [r for r in doc["runs"] if r["method"] == m and r.get("fitness") is not None]
        gaps = [100 * (doc["reference_fitness"] - r["fitness"]) / abs(doc["reference_fitness"])
                for r in runs if r["feasible"]]
        data.append(gaps if gaps else [np.nan])
        n_inf = len(runs) - len(gaps)
        labels.append(f"{m}\n({n_inf} infeasible)" if n_inf else m)
    ax.boxplot(data, tick_labels=labels)
    finite = np.concatenate([np.asarray(d, float) for d in data])
    finite = finite[np.isfinite(finite)]
    if len(finite) and finite.min() > 0 and finite.max() / finite.min() < 10:
        # within one decade: a linear axis reads best
        pad = 0.05 * (finite.max() - finite.min())
        ax.set_ylim(finite.min() - pad, finite.max() + pad)
    elif len(finite) and finite.min() > 0:
        # every gap positive over decades: a log axis with plain-number ticks at 1-2-5 steps
        # (a bare 10^1 tick alone says nothing)
        ax.set_yscale("log")
        ax.set_ylim(finite.min() / 1.15, finite.max() * 1.15)
        ax.yaxis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        ax.yaxis.set_minor_locator(LogLocator(base=10, subs=[float(k) for k in range(1, 10)]))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_minor_formatter(FuncFormatter(lambda v, _: ""))
    else:
        # symmetric log: a run beat F_ref (a gap <= 0) while others are tens of % short
        small = np.abs(finite[finite != 0])
        ax.set_yscale("symlog", linthresh=float(max(small.min(), 1e-4)) if len(small) else 1e-3)
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.set_ylabel("gap to F_ref (%), feasible runs")
    ax.tick_params(axis="x", labelsize=8)
    plt.setp(ax.get_xticklabels(), rotation=40, ha="right", rotation_mode="anchor")
    ax.grid(alpha=0.3, axis="y", which="both")
    ax.set_title(f"Final gap to F_ref = {doc['reference_fitness']:.5f} per method")
    fig.tight_layout()
    paths.append(out_dir / "league_boxplot.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths
