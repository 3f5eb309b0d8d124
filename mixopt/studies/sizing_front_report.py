"""Outputs of the certified sizing front (:mod:`.sizing_front`): ``sizing_front.json``, ``.md`` and ``.png``.

The study's contract (:data:`STUDY`) is declared here, beside its outputs.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import markdown_table
from ..harness.plotting import COLORS, DPI, pyplot
from .sizing_front import STUDY_DEFAULTS, run_study

__all__ = ["STUDY", "document", "figure", "figures_from_results", "outputs", "report", "write_outputs"]


def document(spec: dict, parts: dict[str, dict], *, settings: dict, quick: bool, **extra) -> dict:
    """The study document: the header (``settings``: the study's options over
    :data:`~mixopt.studies.sizing_front.STUDY_DEFAULTS`, each part's materials aside), ``spec``
    (the sub-problem, ``SizingSpec.to_json``), ``extra`` (the problem file of another problem)
    and the parts (``mixed``, ``baseline_materials``: :func:`~mixopt.studies.sizing_front.run_study`)."""
    chosen = {k: v for k, v in {**STUDY_DEFAULTS, **settings}.items() if k != "materials"}
    return STUDY.with_header({"spec": spec, **extra, **parts}, settings=chosen, quick=quick)


def outputs(doc: dict, out: Path) -> list[Path]:
    """``sizing_front.png``."""
    return [figure(doc, out / "sizing_front.png")]


def report(doc: dict) -> str:
    """``sizing_front.md``."""
    spec = doc["spec"]
    n, S = spec["notes"], len(spec["lengths_m"])
    acts = " / ".join(f"{m:.1f}" for m in n["frozen_actuator_mass_kg"][2:])
    L = ["# Certified mass-stiffness front of the sizing sub-problem (geometric programming)", "",
         f"The static sizing sub-problem: choose the outer diameter D and wall t of the {S} segments for minimum "
         "tube mass, subject to a tool-stiffness target, the stress limit (safety factor "
         f"{spec['safety_factor']:g}) and the material-cost budget, with the segment lengths fixed at the baseline's "
         f"({', '.join(f'{1e3 * v:.0f}' for v in spec['lengths_m'])} mm), one fixed pose ({n['pose']}: joint angles "
         f"{', '.join(f'{v:.1f}' for v in n['pose_deg'])} deg), thin-walled sections (A = pi D t, I = pi D^3 t / 8), "
         "vertical tool compliance by the unit-load method (bending, axial, shear) with the pose's lever arms as "
         "constants, turret and joint compliance frozen (joint stiffness from the baseline's rated torques; "
         f"together {spec['fixed_compliance_m_per_n'] * 1e6:.3f} mm/kN, a ceiling of "
         f"{1e-3 / spec['fixed_compliance_m_per_n']:.0f} N/mm), and one static load case "
         f"(gravity on the tubes, on the actuators of joints 2-{S} frozen at the baseline's {acts} kg, head + concrete + "
         f"maximum tool load = {n['tool_load_n']:.0f} N at the tool). It is a geometric program, solved to global "
         "optimality by cvxpy (`solve(gp=True)`, Clarabel) for every material assignment over a sweep of stiffness "
         "targets. The optimisers run on the same sub-problem (`SizingProblem`: numpy, the same formulas). The "
         "assumptions and where they depart from the full model are listed in `mixopt/studies/sizing_gp.py`; the "
         "last table below evaluates certified designs with the full model.", ""]
    for name, title in (("mixed", f"Materials free ({3 * S} genes: {2 * S} sections + {S} materials)"),
                        ("baseline_materials", f"Baseline materials fixed ({2 * S} section genes)")):
        if name not in doc:
            continue
        d = doc[name]
        st = d["settings"]
        env = d["envelope"]
        L += [f"## {title}", "",
              f"GP sweep: {d['settings']['assignments']} assignment(s) x {st['n_targets']} stiffness targets "
              f"({d['front']['k_range'][0]:.1f}-{d['front']['k_range'][1]:.1f} N/mm, geometric), "
              f"{d['gp_solver']['solves']} GP solves in {d['front']['wall_time_s']:.1f} s "
              f"({d['gp_solver']['optimal_inaccurate']} flagged 'optimal_inaccurate', "
              f"{d['gp_solver']['failed_numpy_verification']} failing the numpy feasibility check). Optimisers: "
              f"budget {st['budget']} evaluations per run (population 100 x {st['budget'] // 100}); NSGA-II "
              f"{st['nsga2_seeds']} seeds; the GA {st['ga_seeds']} seeds per stiffness target.", ""]
        idx = [int(round(i)) for i in np.linspace(0, len(env["targets"]) - 1, 9)]
        L += ["Certified front (selected targets):", "",
              markdown_table(["stiffness N/mm", "min tube mass kg", "materials"],
                             [[_f(env["targets"][i], 5), _f(env["mass"][i], 5), " / ".join(env["assignment"][i])]
                              for i in idx]), ""]
        nz = d["nsga2"]
        lo, hi = d["hv_envelope"]
        rows = []
        for r in nz["runs"]:
            g = r["gap"]
            def within(p: float, gaps: list = r["mass_gap_pct"]) -> float:  # this run's gaps, bound at definition
                return sum(v <= p for v in gaps) / max(1, len(gaps))
            rows.append([r["seed"], r["front_size"], _f(g.get("median")), _f(g.get("min")), _f(g.get("max")),
                         _f(within(1.0), 3), _f(within(5.0), 3), f"{r['hv_ratio'][0]:.4f}-{r['hv_ratio'][1]:.4f}"])
        L += [f"NSGA-II against the certified front (hypervolume in kg x N/mm, reference point "
              f"({d['hv_reference'][0]:.1f} kg, {d['hv_reference'][1]:.1f} N/mm); the certified front's own "
              f"hypervolume is bracketed by [{lo:.6g}, {hi:.6g}] from the sweep):", "",
              markdown_table(["seed", "front size", "median mass gap %", "min gap %", "max gap %",
                              "points within 1 %", "within 5 %", "HV ratio"], rows), "",
              f"Mass gap at equal stiffness = (m_front - m*(k)) / m*(k), m*(k) the GP's exact optimum at the point's "
              f"stiffness. Over all front points: median {_f(nz['gap_all_points'].get('median'))} %, max "
              f"{_f(nz['gap_all_points'].get('max'))} %; fractions within 0.1 / 1 / 5 %: "
              f"{' / '.join(_f(nz['within_pct'][k], 3) for k in ('0.1', '1', '5'))}.", ""]
        rows = []
        for g in d["ga"]:
            rows.append([_f(g["target_n_per_mm"], 5), _f(g["gp_mass_kg"], 5), " / ".join(g["gp_materials"]),
                         f"{g['ga_feasible']}/{len(g['runs'])}", _f(g["ga_gap"].get("median")),
                         _f(g["ga_gap"].get("min")), _f(g["ga_gap"].get("max")), _f(g["nsga2_gap"].get("median")),
                         " / ".join(min((r for r in g["runs"] if r["feasible"]), key=lambda r: r["tube_mass_kg"],
                                        default={"materials": ["-"]})["materials"])])
        L += ["The GA (single objective: tube mass, the stiffness target as a constraint) per target:", "",
              markdown_table(["target N/mm", "GP mass kg", "GP materials", "GA feasible", "GA median gap %",
                              "GA best gap %", "GA worst gap %", "NSGA-II median gap % (lightest front design "
                              "meeting the target)", "GA best run's materials"], rows), ""]
        chk = d["full_model_check"]
        if chk:
            L += ["Certified designs at the GA targets evaluated with the full model (baseline lengths and joint "
                  "range; the full model re-sizes the actuators, takes the worst of 64 poses and exact sections):", "",
                  markdown_table(["materials", "sub tube mass kg", "full tube mass kg", "sub stiffness N/mm",
                                  "full stiffness N/mm", "full total mass kg", "full feasible", "full fitness"],
                                 [[" / ".join(c["materials"]), _f(c["sub_tube_mass_kg"]),
                                   _f(c["full_segment_tube_mass_kg"]), _f(c["sub_stiffness_n_per_mm"]),
                                   _f(c["full_stiffness_n_per_mm"]), _f(c["full_mass_kg"]), c["full_feasible"],
                                   _f(c["full_fitness"])] for c in chk]), ""]
        L.append(f"Wall time {d['wall_time_s']:.1f} s.")
        L.append("")
    L += ["Figure: `sizing_front.png` (left: per-assignment GP fronts in grey, the certified envelope in black, "
          "NSGA-II fronts and GA optima; right: mass gap at equal stiffness).", ""]
    if doc.get("problem_file"):  # another problem than the default: say which file, as the other studies do
        pf = doc["problem_file"]
        L[2:2] = [f"**Problem file** `{pf['path']}` (sha256 `{pf['sha256'][:16]}`).", ""]
    return "\n".join(L)


def figure(doc: dict, path) -> Path:
    """``sizing_front.png`` at ``path``: per-assignment GP fronts, the certified envelope, the
    NSGA-II fronts and the GA optima, and the mass gaps at equal stiffness."""
    plt = pyplot()
    parts = [k for k in ("mixed", "baseline_materials") if k in doc]
    fig, axes = plt.subplots(len(parts), 2, figsize=(12, 4.4 * len(parts)), squeeze=False)
    for row, name in zip(axes, parts):
        d = doc[name]
        ax, ax2 = row
        T = np.array(d["front"]["targets"])
        for a in d["front"]["assignments"]:
            m = np.array([np.nan if v is None else v for v in a["mass"]], float)
            ax.plot(T, m, color="0.8", lw=0.6, zorder=1)
        env = d["envelope"]
        ax.plot(env["targets"], env["mass"], color="k", lw=1.6, label="certified front (GP)", zorder=3)
        for i, r in enumerate(d["nsga2"]["runs"]):
            F = np.array(r["front_objectives"], float).reshape(-1, 2)
            ax.scatter(F[:, 1], F[:, 0], s=6, color=COLORS["nsga2"], alpha=0.6, zorder=4,
                       label="NSGA-II fronts" if i == 0 else None)
            ax2.scatter(F[:, 1], r["mass_gap_pct"], s=6, color=COLORS["nsga2"], alpha=0.6,
                        label="NSGA-II front points" if i == 0 else None)
        first = True
        for g in d["ga"]:
            for r in g["runs"]:
                if r["feasible"]:
                    ax.scatter(r["stiffness_n_per_mm"], r["tube_mass_kg"], marker="x", color=COLORS["ga"], zorder=5,
                               label="GA optima" if first else None)
                    ax2.scatter(g["target_n_per_mm"], r["mass_gap_pct"], marker="x", color=COLORS["ga"],
                                label="GA optima (at their target)" if first else None)
                    first = False
        ax.set_yscale("log")
        ax.set_xlabel("tool stiffness of the sub-problem (N/mm)")
        ax.set_ylabel(f"tube mass of the {len(doc['spec']['lengths_m'])} segments (kg)")
        fixed = ", ".join(dict.fromkeys(doc["spec"]["materials"][int(i)] for i in d["settings"]["materials"] or ()))
        ax.set_title("Materials free" if name == "mixed" else f"Baseline materials ({fixed}) fixed")
        ax.grid(alpha=0.3, which="both")
        ax.legend(loc="upper left", fontsize=8)
        ax2.set_xlabel("tool stiffness of the sub-problem (N/mm)")
        ax2.set_ylabel("mass gap to the certified front at equal stiffness (%)")
        ax2.set_yscale("symlog", linthresh=1.0)
        ax2.axhline(0, color="k", lw=0.8)
        ax2.grid(alpha=0.3, which="both")
        ax2.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


STUDY = StudyContract(name="sizing_front", title="Certified sizing front (geometric programming)", analysis=run_study,
                      report=report, outputs=outputs, order=70)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
