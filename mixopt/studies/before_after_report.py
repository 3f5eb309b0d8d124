"""Outputs of the before/after study: ``before_after.json``, ``before_after.md`` and Figures 1-3.

The study's contract (:data:`STUDY`) is declared here, beside its outputs."""

from __future__ import annotations

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import markdown_table
from .before_after import VERDICT_RULE, run_before_after
from .before_after_figures import before_after_figures

INDEX_LABELS = {"mass_kg": "mass (kg)", "stiffness_n_per_mm": "stiffness (N/mm)",
                "strength_margin_mpa": "strength margin (MPa)", "efficiency_pct": "energy efficiency (%)",
                "fitness": "comprehensive fitness F (-)"}


def _rng(r, nd=4):
    return f"{_f(r[0], nd)}-{_f(r[1], nd)}"


def report(doc: dict) -> str:
    st, c = doc["settings"], doc["claims"]
    o = doc["designs"]["optimised"]
    L = ["# Before / after: the best GA design against the baseline", "",
         f"Produced by `python3 tasks.py run before_after{' --quick' if st['quick'] else ''}` "
         f"({doc['timings_s']['total']:.0f} s); logic in `mixopt/studies/before_after.py`.", "",
         f"Optimised design: {o['source']}; materials {', '.join(o['materials'])} (turret, boom, stick, tool arm); "
         f"joint range {o['x']['joint_range_deg']:.1f} deg. "
         + (f"Re-evaluated fitness {o['metrics']['fitness']:.6f} (recorded {doc['recorded_fitness']['fitness']:.6f})."
            if doc.get("recorded_fitness") else ""), "",
         "Our model is not the paper's: absolute values are on our scale (the fitness normalisation comes from our "
         "own design-space sample), so the comparisons are of directions and sizes of change. Prototype rows "
         f"(C6-C8) are simulations: {doc['notes']['simulation']}", "",
         "## Headline changes over the working envelope (C1-C5)", "",
         "Each index is the design problem's own: its mean over the working envelope (0-500 N x boom 13-36 deg), "
         "drives sized over it. Fitness above 1 on an objective's score would mean better than every sampled "
         "design.", ""]
    rows = []
    for k, r in doc["headline"].items():
        rows.append([r["claim"], INDEX_LABELS[k], _f(r["baseline"]), _f(r["optimised"]), f"{r['change_pct']:+.1f}",
                     f"{r['paper_change_pct']:+.1f}", r["verdict"]])
    L += [markdown_table(["claim", "index", "baseline", "optimised", "ours %", "paper %", "verdict"], rows), "",
          f"Verdict rule: {VERDICT_RULE}.", "", "## Table 6: ranges over working conditions (C13)", "",
          f"Performance is read at the mixing conditions only (both tools in the pan): "
          f"{doc['table6'].get('mixing_conditions', '-')} of {len(doc['table6']['loads_n']) * len(doc['table6']['angles_deg'])} "
          "grid conditions.", "",
          f"Conditions: tool load {_rng([min(doc['table6']['loads_n']), max(doc['table6']['loads_n'])], 3)} N "
          f"({len(doc['table6']['loads_n'])} values) x {doc['table6']['angle_rule']}: "
          f"{', '.join(f'{a:.1f}' for a in doc['table6']['angles_deg'])} deg. Load: {doc['notes']['load']}. "
          f"Designs {doc['notes']['as_built']}.", ""]
    rows = []
    for k, r in doc["table6"]["rows"].items():
        rows.append([INDEX_LABELS[k], _rng(r["before"]), _rng(r["after"]), f"{r['mean_improvement_pct']:+.1f}",
                     _rng(r["paper_before"]), _rng(r["paper_after"]), f"{r['paper_mean_improvement_pct']:+.1f}",
                     r["verdict"]])
    L += [markdown_table(["index", "before (ours)", "after (ours)", "mean improvement % (ours)", "before (paper)",
                          "after (paper)", "mean improvement % (paper)", "verdict"], rows), ""]
    if doc["table6"].get("resized_rows"):
        rows = [[INDEX_LABELS[k], _rng(r["before"]), _rng(r["after"]), f"{r['mean_improvement_pct']:+.1f}",
                 f"{r['paper_mean_improvement_pct']:+.1f}", r["verdict"]]
                for k, r in doc["table6"]["resized_rows"].items()]
        L += ["The evaluation's own reading of the same conditions (drives re-sized for each condition, so mass "
              "varies with the load; not the verdict's basis, shown for comparison):", "",
              markdown_table(["index", "before", "after", "mean improvement %", "paper %", "verdict"], rows), ""]
    fz = doc["table6"]["feasibility"]
    L += ["Mean improvement: the change of the condition-averaged value, positive = better (mass: a reduction). "
          "Mass is a constant of the hardware as built, so its range is a single value. At 0 N no mixing work is "
          "done, so the efficiency range starts at 0 %.", "",
          "Conditions where the design works: " + "; ".join(
              f"{n}: tool in the pan at {v['tool_in_pan']} of {v['conditions']}, no drive overload or other "
              f"constraint broken at {v['no_overload_etc']}, both at {v['feasible']}" for n, v in fz.items()) + ".", "",
          "Workspace bands (boom angles at which the tool reaches the pan): " + "; ".join(
              f"{n} {_rng([d['workspace_band_deg']['lo_deg'], d['workspace_band_deg']['hi_deg']])} deg"
              if d["workspace_band_deg"]["lo_deg"] is not None else f"{n} nowhere"
              for n, d in doc["designs"].items()) + ".", ""]
    L += ["## Prototype rows (C6-C8): simulations standing in for the physical prototype", ""]
    c6 = c["C6"]
    ob, oo = c6["ours"]["baseline"], c6["ours"]["optimised"]
    ch = c6["changes_pct"]
    L += [markdown_table(["claim", "paper", "ours", "verdict"], [
        ["C6", "baseline 726 kg, 960 N/mm; prototype 628 kg (-13.5 %), 1095 N/mm (+14.1 %)",
         f"baseline {ob['mass_kg']:.0f} kg, {ob['stiffness_n_per_mm']:.0f} N/mm (calibrated to the paper: holds by "
         f"construction); optimised {oo['mass_kg']:.0f} kg ({ch['mass']:+.1f} %), {oo['stiffness_n_per_mm']:.0f} N/mm "
         f"in our model ({ch['stiffness_model']:+.1f} %)"
         + (f", {oo['stiffness_fe_n_per_mm']:.0f} N/mm on the FE frame model ({ch['stiffness_fe']:+.1f} %)"
            if ch.get("stiffness_fe") is not None else ""), c6["verdict"]],
        ["C7", "peak stress 22 % below yield under maximum load",
         "; ".join(f"{n}: {v['margin_below_yield_pct']:.1f} % below yield ({v['tube']}, {v['peak_stress_mpa']:.1f} of "
                   f"{v['yield_mpa']:.0f} MPa at {v['load_n']:g} N, boom {v['boom_deg']:.1f} deg)"
                   for n, v in c["C7"]["ours"].items()), c["C7"]["verdict"]],
        ["C8", "energy per mixing cycle -9.8 % (prototype)",
         f"high-fidelity simulation: standard cycle {c['C8']['ours']['standard']['high_fidelity_pct']:+.1f} %, the "
         f"design's own cycle {c['C8']['ours']['design']['high_fidelity_pct']:+.1f} % (our model "
         f"{c['C8']['ours']['standard']['model_pct']:+.1f} %, {c['C8']['ours']['design']['model_pct']:+.1f} %)",
         c["C8"]["verdict"]],
    ]), "", f"C6: {c6['criterion']}. {c6['note']}.", "", f"C7: {c['C7']['criterion']}. {c['C7']['note']}.", "",
        f"C8: {c['C8']['criterion']}.", ""]
    v = c["C8"].get("validation_json")
    if v:
        L += [f"`{v['file']}` " + ("holds the same optimised design; its C8 verdict: "
                                   f"{v['C8']['verdict']}." if v.get("same_optimised_design") else
                                   f"was made with another optimised design ({v.get('source', '?')}); its C8 row is "
                                   "not this design's (rerun `python3 tasks.py run validate` after the comparison)."),
              ""]
    L += ["## Energy and cycle time (C19)", ""]
    e = doc["energy"]
    rows = []
    for key, r in e["runs"].items():
        rows.append([key, _f(r["energy_model_j"]), _f(r["energy_sim_j"]), _f(r["efficiency_model_pct"]),
                     _f(r["efficiency_sim_pct"]), _f(r["torque_rmse_pct"], 3)])
    L += [markdown_table(["design / cycle", "energy model (J)", "energy high fidelity (J)", "efficiency model %",
                          "efficiency high fidelity %", "torque RMSE %"], rows), "",
          f"MuJoCo step {e['timestep_s']:g} s ({e['timestep_source']}). Design cycle: each design's own stroke at "
          "the design condition; standard: the baseline's 100 deg stroke for both.", ""]
    rows = []
    for key, r in doc["cycle_time"].items():
        b, oo2 = r["baseline"], r["optimised"]
        chg = c["C19"]["ours"]["cycle_time_changes_pct"].get(key)
        rows.append([key, _f(b["period_s"]), b.get("binding", "-"), _f(oo2["period_s"]), oo2.get("binding", "-"),
                     "-" if chg is None else f"{chg:+.1f}"])
    L += [markdown_table(["reading / stroke", "baseline T_min (s)", "binds", "optimised T_min (s)", "binds",
                          "change %"], rows), "", f"Definition: {c['C19']['definition']}.", ""]
    c19 = c["C19"]["ours"]
    L += [markdown_table(["claim", "paper", "ours", "verdict"], [
        ["C19", "operation time per cycle -9 %, energy per cycle -13 %",
         f"cycle time {'-' if c19['cycle_time_pct'] is None else format(c19['cycle_time_pct'], '+.1f')} % (as built, "
         f"own stroke); energy {c19['energy_model_pct']:+.1f} % "
         f"(our model, own cycle), {c19['energy_high_fidelity_pct']:+.1f} % (high-fidelity simulation), "
         f"{c19['energy_standard_stroke_model_pct']:+.1f} % (our model, standard stroke)", c["C19"]["verdict"]]]),
        "", f"C19 criterion: {c['C19']['criterion']}.", ""]
    L += ["## Figures", "", "- `before_after_fig1_radar.png`: Figure 1, normalised indices (mass inverted) before "
          "and after.", "- `before_after_fig2_waterfall.png`: Figure 2, the change of the fitness split into the "
          "weighted contributions of the four objectives, with each objective's change beside the paper's.",
          "- `before_after_fig3_circular.png`: Figure 3, the five improvements on a circular chart, ours beside the "
          "paper's.", ""]
    return "\n".join(L)


# -- the verdict table's reading of each claim ------------------------------------------------------
def _pct(v: float) -> str:
    return f"{v:+.1f} %"


def _c6(d):
    o, b, ch = d["ours"]["optimised"], d["ours"]["baseline"], d["changes_pct"]
    return (f"baseline {b['mass_kg']:.0f} kg, {b['stiffness_n_per_mm']:.0f} N/mm; optimised {o['mass_kg']:.0f} kg, "
            f"{o['stiffness_n_per_mm']:.0f} N/mm (stiffness {_pct(ch['stiffness_model'])})")


def _c7(d):
    o = d["ours"]["optimised"]
    return f"peak stress {o['margin_below_yield_pct']:.0f} % below yield (optimised, {o['load_n']:.0f} N)"


def _c8(d):
    o = d["ours"]
    return (f"{_pct(o['standard']['high_fidelity_pct'])} on the standard stroke, "
            f"{_pct(o['design']['high_fidelity_pct'])} on the design cycle (high-fidelity simulation)")


def _c13(d):
    names = {"mass_kg": "mass", "stiffness_n_per_mm": "stiffness", "strength_margin_mpa": "strength",
             "efficiency_pct": "efficiency", "fitness": "fitness"}
    return ", ".join(f"{names.get(k, k)} {_pct(r['mean_improvement_pct'])}" for k, r in d["rows"].items()) + \
        " (mean improvements)"


def _c19(d):
    return f"energy {_pct(d['ours']['energy_model_pct'])}, cycle time {_pct(d['ours']['cycle_time_pct'])}"


def _headline(d):
    return _pct(d["ours_pct"])


STUDY = StudyContract(
    name="before_after", title="Best GA design vs baseline (Table 6, Figures 1-3)", analysis=run_before_after,
    report=report, outputs=before_after_figures,
    claims={**dict.fromkeys(("C1", "C2", "C3", "C4", "C5"), _headline), "C6": _c6, "C7": _c7, "C8": _c8,
            "C13": _c13, "C19": _c19},
    order=30, indent=2, allow_nan=False)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results

__all__ = ["STUDY", "figures_from_results", "report", "write_outputs"]
