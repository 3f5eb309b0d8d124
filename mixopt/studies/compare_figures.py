"""Figures of the optimiser comparison: convergence, final-design box plots, ECDF."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..fitness.fitness import OBJECTIVES
from ..harness.plotting import COLORS, DPI, LABELS, legend_proxy, pyplot


def _value(run: dict, key: str) -> float:
    return run["fitness"] if key == "fitness" else run["objectives"][key]


def compare_figures(doc: dict, out_dir: Path) -> list[Path]:
    plt = pyplot()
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

    fig, axes = plt.subplots(1, 5, figsize=(14, 3.9))
    runs = [r for r in doc["runs"] if "fitness" in r]
    # Boxes over the feasible runs only: an infeasible run's penalised fitness (-1 - violation)
    # would squash the feasible ones flat. Infeasible runs are counted under each method and,
    # on the objective panels, drawn as red crosses (their designs, not part of the boxes).
    n_inf = {m: sum(1 for r in runs if r["method"] == m and not r["feasible"]) for m in methods}
    ticks = [m.upper() + (f"\n{n_inf[m]} infeasible" if n_inf[m] else "") for m in methods]
    for ax, key in zip(axes, ["fitness", *OBJECTIVES]):
        data = [[_value(r, key) for r in runs if r["method"] == m and r["feasible"]] or [np.nan] for m in methods]
        ax.boxplot(data, tick_labels=ticks)
        if key != "fitness":
            for i, m in enumerate(methods, 1):
                bad = [_value(r, key) for r in runs if r["method"] == m and not r["feasible"]]
                ax.plot([i] * len(bad), bad, "x", color="#d62728", markersize=5, alpha=0.8)
        ax.set_title("final fitness F (-), feasible runs" if key == "fitness" else LABELS[key], fontsize=10)
        ax.tick_params(axis="x", labelsize=8)
        ax.grid(alpha=0.3, axis="y")
    handles = [legend_proxy(color="k", label="box: feasible runs"),
               legend_proxy(color="#d62728", marker="x", ls="none", label="infeasible run's design")]
    fig.legend(handles=handles, loc="upper right", fontsize=8, frameon=False)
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
    t, g = e["targets"], e.get("target_gaps_pct")
    if g:
        ax.set_title(f"ECDF over {len(g)} targets: gap to F_ref {g[0]:g} % -> {g[-1]:g} %", fontsize=10)
    elif t:
        ax.set_title(f"ECDF over {len(t)} fitness targets {t[0]:.3f}-{t[-1]:.3f}")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    paths.append(out_dir / "compare_ecdf.png")
    fig.savefig(paths[-1], dpi=DPI)
    plt.close(fig)
    return paths
