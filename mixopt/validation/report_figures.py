"""Figures of the validation study (``validation_*.png``): torques, tracking, convergence, stability,
FE, calibration, fatigue."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.plotting import DPI, pyplot

JOINTS = ("slew", "shoulder", "elbow", "wrist")


def figures(doc: dict, series: dict, out: Path) -> list[Path]:
    plt = pyplot()
    paths = []

    def save(fig, name):
        fig.tight_layout()
        paths.append(out / f"validation_{name}.png")
        fig.savefig(paths[-1], dpi=DPI)
        plt.close(fig)

    if series:
        fig, axes = plt.subplots(5, len(series), figsize=(6.5 * len(series), 11), sharex=True, squeeze=False)
        for c, (name, r) in enumerate(series.items()):
            t = r.t - r.t[0]
            for j in range(4):
                ax = axes[j, c]
                ax.plot(t, r.tau_model[j] / 1e3, label="our model (feedforward)")
                ax.plot(t, r.tau[j] / 1e3, "--", label="high-fidelity sim. (applied)")
                ax.set_ylabel(f"{JOINTS[j]} torque (kN m)")
                ax.grid(alpha=0.3)
            axes[0, c].set_title(f"{name}, design cycle (high fidelity: an independent simulation, not a test)",
                                 fontsize=10)
            axes[0, c].legend(fontsize=8)
            ax = axes[4, c]
            ax.plot(t, np.linalg.norm(r.p_tool - r.p_ref, axis=0) * 1e3, color="k")
            ax.axhline(5.0, color="r", ls=":", label="paper: 5 mm")
            ax.set_ylabel("tool position error (mm)")
            ax.set_xlabel("time in cycle (s)")
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
        save(fig, "tracking")

    hf = [r for r in doc["multibody"]["runs"] if r["effects"] == "high_fidelity"]
    cycles = list(dict.fromkeys(r["cycle"] for r in hf))
    designs = list(dict.fromkeys(r["design"] for r in hf))
    x = np.arange(len(cycles))
    w = 0.8 / max(len(designs), 1)
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for i, d in enumerate(designs):
        rr = {r["cycle"]: r for r in hf if r["design"] == d}
        a1.bar(x + i * w, [rr[c]["torque_rmse_pct"]["overall"] for c in cycles], w, label=f"{d}: all joints")
        a1.scatter(x + i * w, [max(rr[c]["torque_rmse_pct"]["per_joint"]) for c in cycles], marker="v", color="k",
                   zorder=3, label="worst single joint" if i == 0 else None)
        a2.bar(x + i * w, [rr[c]["peak_position_error_mm"] for c in cycles], w, label=d)
    a1.axhline(8, color="r", ls=":", label="paper: 8 %")
    a2.axhline(5, color="r", ls=":", label="paper: 5 mm")
    for a, ylabel in ((a1, "joint torque RMSE (% of torque RMS)"), (a2, "peak tool position error (mm)")):
        a.set_xticks(x + w * (len(designs) - 1) / 2, cycles)
        a.set_xlabel("mixing cycle")
        a.set_ylabel(ylabel)
        a.grid(alpha=0.3, axis="y")
        a.legend(fontsize=8)
    fig.suptitle("Our model vs the high-fidelity MuJoCo simulation (an independent simulation, not a physical test)")
    save(fig, "rmse")

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for i, d in enumerate(designs):
        rr = {r["cycle"]: r for r in hf if r["design"] == d}
        a1.bar(x + i * w - w / 4, [rr[c]["energy_model_j"] / 1e3 for c in cycles], w / 2, label=f"{d}: our model")
        a1.bar(x + i * w + w / 4, [rr[c]["energy_sim_j"] / 1e3 for c in cycles], w / 2, label=f"{d}: high fidelity")
    a1.set_xticks(x + w * (len(designs) - 1) / 2, cycles)
    a1.set_ylabel("electrical energy per cycle (kJ)")
    a1.set_xlabel("mixing cycle")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3, axis="y")
    ec = {k: v for k, v in doc["multibody"]["energy_claim"].items() if k != "evaluation_metric"}
    xx = np.arange(len(ec))
    a2.bar(xx - 0.2, [v["model_pct"] for v in ec.values()], 0.4, label="our model")
    a2.bar(xx + 0.2, [v["high_fidelity_pct"] for v in ec.values()], 0.4, label="high fidelity (prototype stand-in)")
    a2.axhline(-9.8, color="r", ls=":", label="paper (prototype): -9.8 %")
    a2.axhline(0, color="k", lw=0.8)
    a2.set_xticks(xx, list(ec))
    a2.set_xlabel("mixing cycle")
    a2.set_ylabel("optimised vs baseline energy per cycle (%)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3, axis="y")
    save(fig, "energy")

    tc, cc = doc["timestep_convergence"], doc["cycle_convergence"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    dts = np.array([1e3 * s["from_s"] for s in tc["steps"]])
    for key, lab in (("trajectory_change", "tool trajectory"), ("torque_change", "joint torques")):
        a1.loglog(dts, [100 * s[key] for s in tc["steps"]], "o-", label=lab)
    for key, lab in (("torque_rmse_pct", "torque RMSE"), ("peak_position_error_mm", "peak position error"),
                     ("energy_sim_j", "energy")):
        a1.loglog(dts, [max(100 * s["metric_changes"][key], 1e-6) for s in tc["steps"]], "s--", label=lab)
    a1.axhline(0.5, color="r", ls=":", label="0.5 %")
    a1.set_xticks(dts, [f"{v:g}" for v in dts])
    a1.minorticks_off()
    a1.set_xlabel("MuJoCo time step (ms), compared with half of it")
    a1.set_ylabel("relative change (%)")
    a1.grid(alpha=0.3, which="both")
    a1.legend(fontsize=8)
    if cc.get("available"):
        a2.loglog([s["from"] for s in cc["steps"]], [100 * s["max_relative_change"] for s in cc["steps"]], "o-",
                  label="worst metric")
        a2.axhline(0.5, color="r", ls=":", label="0.5 %")
        a2.set_xticks([s["from"] for s in cc["steps"]], [str(s["from"]) for s in cc["steps"]])
        a2.minorticks_off()
        a2.legend(fontsize=8)
    else:
        a2.text(0.5, 0.5, "not available", ha="center", transform=a2.transAxes)
    a2.set_xlabel("evaluation samples per cycle, compared with twice as many")
    a2.set_ylabel("max relative change of the metrics (%)")
    a2.grid(alpha=0.3, which="both")
    save(fig, "convergence")

    st = doc["stability"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for g in st["default"]:
        ev = np.array([e for p in g["points"] for e in p["eigenvalues"]])
        a1.scatter(ev[:, 0], ev[:, 1], s=10, label=g["design"], alpha=0.7)
        by: dict[float, list[float]] = {}
        for p in g["points"]:
            by.setdefault(p["boom_deg"], []).append(p["max_real_part"])
        a2.plot(list(by), [max(v) for v in by.values()], "o-", label=g["design"])
    a1.axvline(0, color="r", ls=":")
    a1.set_xscale("symlog", linthresh=10)
    a1.set_xlabel("real part (1/s)")
    a1.set_ylabel("imaginary part (rad/s)")
    a1.set_title("closed-loop eigenvalues over the working range")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3)
    a2.axhline(0, color="r", ls=":")
    a2.set_xlabel("boom angle (deg)")
    a2.set_ylabel("largest real part (1/s)")
    a2.legend(fontsize=8)
    a2.grid(alpha=0.3)
    save(fig, "stability")

    fe = doc["fe"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    keys = ["vertical_no_shear", "worst_no_shear", "matrix_no_shear", "root_stress"]
    data = [np.maximum(np.abs(fe["errors"][k]), 1e-16) for k in keys]
    a1.boxplot(data, tick_labels=["vertical", "worst dir.", "3x3 matrix", "root stress"])
    for i, v in enumerate(data):
        a1.scatter(np.full(len(v), i + 1) + np.random.default_rng(i).uniform(-0.1, 0.1, len(v)), v, s=8, alpha=0.6)
    a1.set_yscale("log")
    a1.set_ylabel("|FE / analytic - 1| (-)")
    a1.set_title("FE vs analytic without shear (Euler-Bernoulli both)")
    a1.grid(alpha=0.3, axis="y")
    shear = [100 * np.asarray(fe["errors"][k]) for k in ("vertical_vs_evaluation", "worst_vs_evaluation")]
    a2.boxplot(shear, tick_labels=["vertical", "worst direction"])
    a2.set_ylabel("FE / evaluation stiffness - 1 (%)")
    a2.set_title("FE (no shear) vs the evaluation (Timoshenko shear)")
    a2.grid(alpha=0.3, axis="y")
    save(fig, "fe")

    cal = doc["calibration"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    labels = ["base frame", "frame fitted"]
    for i, key in enumerate(("base_frame", "fitted_frame")):
        r = cal[key]
        vals = [r["pose_error_before"]["position_rms_mm"], r["pose_error_after"]["position_rms_mm"],
                r["pose_error_true_parameters"]["position_rms_mm"]]
        a1.bar(np.arange(3) + 0.4 * i, vals, 0.4, label=labels[i])
    a1.set_xticks(np.arange(3) + 0.2, ["before", "after", "true parameters\n(noise floor)"])
    a1.set_yscale("log")
    a1.set_ylabel("tool position error, RMS over validation poses (mm)")
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3, axis="y")
    ps = cal["base_frame"]["parameters"]
    xx = np.arange(len(ps))
    before = [abs(q["error_before"]) for q in ps]
    after = [abs(q["combination_error_after"]) if q["identified"] else np.nan for q in ps]
    a2.scatter(xx, before, marker="o", label="before (nominal)")
    a2.scatter(xx, after, marker="x", color="k", label="after (identified; absorbing ones: their combination)")
    for i, q in enumerate(ps):
        if not q["identified"]:
            a2.axvspan(i - 0.4, i + 0.4, color="0.85")
    a2.set_xticks(xx, [f"{q['name']} ({q['unit']})" for q in ps], rotation=90, fontsize=7)
    a2.set_yscale("log")
    a2.set_ylabel("|parameter error| (mm or deg)")
    a2.set_title("base-frame setup; grey: fixed (unidentifiable)")
    a2.legend(fontsize=7)
    a2.grid(alpha=0.3, axis="y")
    save(fig, "calibration")

    fa = doc["fatigue"]
    rows = [a for a in fa["assessments"] if a["cycle"] == "design"] or fa["assessments"][:2]
    fig, axes = plt.subplots(1, len(rows) + 1, figsize=(5.5 * (len(rows) + 1), 4.2))
    for ax, a in zip(axes[:-1], rows):
        for t in a["tubes"]:
            h = np.asarray(t["history_mpa"])
            ax.plot(np.linspace(0, 6, len(h), endpoint=False), h, label=f"{t['tube']} ({t['material']})")
        ax.set_xlabel("time in cycle (s)")
        ax.set_ylabel("root normal stress, critical fibre (MPa)")
        ax.set_title(f"{a['design']}, {a['cycle']} cycle")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
    ax = axes[-1]
    tick_labels: list[str] = []
    rng: list[float] = []
    endu: list[float] = []
    for a in fa["assessments"]:
        for t in a["tubes"]:
            tick_labels.append(f"{a['design']} / {a['cycle']} / {t['tube']}")
            rng.append(t["max_range_mpa"])
            endu.append(t["endurance_range_mpa"] or np.nan)
    xx = np.arange(len(tick_labels))
    ax.bar(xx, rng, label="largest rainflow range")
    ax.scatter(xx, endu, marker="_", s=200, color="r", label="endurance limit (detail, gamma_Mf)")
    ax.set_xticks(xx, tick_labels, rotation=90, fontsize=7)
    ax.set_ylabel("stress range (MPa)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, axis="y")
    save(fig, "fatigue")
    return paths


__all__ = ["figures"]
