"""Outputs of the working-condition study: ``surfaces.json``, ``surfaces.md`` and the Figure 4/5 PNGs.

The study's contract (:data:`STUDY`) is declared here, beside its outputs."""

from __future__ import annotations

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import markdown_table
from .surfaces import LOW_LOAD_N, run_surfaces
from .surfaces_figures import surface_figures


def report(doc: dict) -> str:
    st = doc["settings"]
    c14, c15 = doc["claims"]["C14"], doc["claims"]["C15"]
    L = ["# Working-condition surfaces (paper 3.1.3, Figures 4-5)", "",
         f"Produced by `python3 tasks.py run surfaces{' --quick' if st['quick'] else ''}` "
         f"({doc['timings_s']['total']:.0f} s); logic in `mixopt/studies/surfaces.py`.", "",
         f"- Grid: tool load {min(doc['loads_n']):g}-{max(doc['loads_n']):g} N ({len(doc['loads_n'])} values) x "
         f"joint angle {min(doc['angles_deg']):g}-{max(doc['angles_deg']):g} deg ({len(doc['angles_deg'])} values).",
         f"- Load: {doc['notes']['load']}.", f"- Angle: {doc['notes']['angle']}.",
         f"- Design evaluated {doc['notes']['as_built']}.", f"- Workspace: {doc['notes']['workspace']}.",
         "- Fitness: the raw AHP-weighted sum F on the evaluation's normalisation (our scale, not the paper's).", "",
         "## Designs", ""]
    rows = []
    for name, r in doc["designs"].items():
        b = r["workspace_band_deg"]
        band = "nowhere" if b["lo_deg"] is None else f"{b['lo_deg']:.2f}-{b['hi_deg']:.2f}"
        a = r["c14"]
        rows.append([name, r["source"], _f(r["design_metrics"]["fitness_raw"]), band,
                     _f(100 * a["fraction_workspace_ok"], 3), _f(100 * a["fraction_mechanics_ok"], 3),
                     f"{_f(a['max_fitness'])} at {a['argmax']['load_n']:g} N, {a['argmax']['boom_deg']:g} deg",
                     f"{a['best_band_deg'][0]:g}-{a['best_band_deg'][1]:g}"])
    L += [markdown_table(["design", "source", "F at design condition", "tool reaches the pan (boom deg)",
                          "grid in workspace %", "grid without overload etc. %", "max F (grid)",
                          "best angle band (deg)"], rows), ""]
    L += ["## Claims", "", markdown_table(["claim", "paper", "ours (optimised design)", "verdict"], [
        ["C14", "F ~0.9 at low load and moderate angle; < 0.7 once load > 400 N; attenuation outside ~60-120 deg",
         _c14_text(doc["designs"]["optimised"]["c14"]), c14["verdict"]],
        ["C15", "sampled points vs fitted surface within 5 %", _c15_text(doc["designs"]["optimised"]), c15["verdict"]],
    ]), "", f"C14 criterion: {c14['criterion']}.", "", f"C15 criterion: {c15['criterion']}. {c15['note']}.", ""]
    L += ["## Fitness by load (mean over angles)", ""]
    hdr = ["load (N)", *doc["designs"]]
    rows = [[f"{v:g}", *[_f(doc["designs"][n]["c14"]["fitness_by_load"][i]) for n in doc["designs"]]]
            for i, v in enumerate(doc["loads_n"])]
    L += [markdown_table(hdr, rows), "", "## Fitness by joint angle (mean over loads > 0)", ""]
    rows = [[f"{v:g}", *[_f(doc["designs"][n]["c14"]["angle_profile"][i]) for n in doc["designs"]]]
            for i, v in enumerate(doc["angles_deg"])]
    L += [markdown_table(["boom angle (deg)", *doc["designs"]], rows), ""]
    L += ["## Thresholds", ""]
    for n, r in doc["designs"].items():
        a = r["c14"]
        L.append(f"- {n}: F < 0.7 at {100 * a['fraction_below_0.7']:.0f} % of the grid; relative threshold "
                 f"(0.7/0.9 of our maximum) {a['relative_threshold']:.3f}. Per angle, the lowest load from which F "
                 f"stays below 0.7: {_boundary_text(doc['angles_deg'], a['boundary_0.7_load_n'])}; below the relative "
                 f"threshold: {_boundary_text(doc['angles_deg'], a['boundary_relative_load_n'])}.")
        ip = a.get("in_pan") or {}
        if ip.get("angles_deg"):
            L.append(f"  Where the tool reaches the pan (grid angles {', '.join(f'{v:g}' for v in ip['angles_deg'])} "
                     f"deg): F {ip['min']:.3f}-{ip['max']:.3f}; by load " + ", ".join(
                         f"{l:g} N: {v:.3f}{'' if ok else ' (overload)'}" for l, v, ok in
                         zip(doc["loads_n"], ip["fitness_by_load"], ip["mechanics_ok_by_load"])) + ".")
        viol = sorted({v for row in r["grid"]["mechanics_violations"] for cell in row for v in cell})
        L.append(f"  Constraints other than the workspace broken somewhere on the grid: {', '.join(viol) or 'none'}.")
        rz = np.array(r["resized"]["fitness"], float)
        L.append(f"  The evaluation's own reading (drives re-sized for each condition): F "
                 f"{np.nanmin(rz):.3f}-{np.nanmax(rz):.3f}, mass {min(map(min, r['resized']['mass_kg'])):.0f}-"
                 f"{max(map(max, r['resized']['mass_kg'])):.0f} kg (as built: F "
                 f"{np.nanmin(np.array(r['grid']['fitness'])):.3f}-{np.nanmax(np.array(r['grid']['fitness'])):.3f}, "
                 f"mass {r['grid']['mass_kg']:.0f} kg).")
    L += ["", "## Response surface and sampled points (Figure 5)", "",
          f"Basis: full {st['basis']} polynomial in the scaled load and angle (u, v in [-1, 1] over the grid), "
          "ordinary "
          f"least squares on the as-built fitness grid. Sampled points: MuJoCo high-fidelity runs at "
          f"{len(st['sample_loads_n'])} loads x {len(st['sample_angles_deg'])} angles ({doc['notes']['timestep']}). "
          f"{doc['notes']['sample_fitness']}.", ""]
    hdr = ["design", "comparison", "n", "RMSE", "max |err|", "mean rel %", "max rel %", "R^2"]
    rows = []
    for n, r in doc["designs"].items():
        for k, lab in (("fit_vs_grid", "surface vs model grid (fit residual)"),
                       ("samples_vs_surface", "simulated points vs surface"),
                       ("samples_vs_surface_workspace_ok", "  same, tool in the pan only"),
                       ("samples_vs_model", "simulated points vs model (no fit)"),
                       ("model_points_vs_surface", "model at the sampled points vs surface")):
            s = r["stats"].get(k)
            if s and s.get("n"):
                rows.append([n, lab, s["n"], _f(s["rmse"], 3), _f(s["max_abs"], 3), _f(s["mean_rel_pct"], 3),
                             _f(s["max_rel_pct"], 3), _f(s["r2"], 4)])
    L += [markdown_table(hdr, rows), ""]
    for n, r in doc["designs"].items():
        if r.get("samples"):
            L += [f"Simulated points, {n}:", "", markdown_table(
                ["load (N)", "boom (deg)", "tool in pan", "eff. model %", "eff. sim %", "F model", "F sim",
                 "torque RMSE %", "peak pos. err mm"],
                [[f"{s['load_n']:g}", f"{s['boom_deg']:g}", _f(s["workspace_ok"]), _f(s["efficiency_model_pct"]),
                  _f(s["efficiency_sim_pct"]), _f(s["fitness_model"]), _f(s["fitness_sim"]),
                  _f(s["torque_rmse_pct"], 3),
                  _f(s["peak_position_error_mm"], 3)] for s in r["samples"]]), ""]
    L += ["## Figures", "", "- `surfaces_fig4.png`: Figure 4, the as-built fitness surface over load x joint angle, "
          "baseline and optimised (orange line: the grid angle at which the tool reaches the pan; greyed faces: a "
          "drive overloads or another constraint breaks).",
          "- `surfaces_fig4_map.png`: the same as maps, with the F = 0.7 contour, the relative threshold, the best "
          "angle band, the workspace and the conditions that overload a drive.",
          "- `surfaces_fig5.png`: Figure 5, the simulated points against the fitted response surface, and their "
          "parity plot with the +-5 % band.", ""]
    return "\n".join(L)


def _boundary_text(angles, b) -> str:
    parts = []
    for a, v in zip(angles, b):
        parts.append(f"{a:g} deg: {'never' if v is None else f'{v:g} N'}")
    return "; ".join(parts) if len(parts) <= 7 else "; ".join(parts[::max(1, len(parts) // 7)]) + " (every few angles)"


def _c14_text(a: dict) -> str:
    return (f"max F {a['max_fitness']:.3f} at {a['argmax']['load_n']:g} N, {a['argmax']['boom_deg']:g} deg; at loads "
            f"<= {LOW_LOAD_N:g} N and 60-120 deg at most {_f(a['low_load_moderate_angle']['max'], 3)}; above 400 N at "
            f"most {_f(a['above_400n']['max'], 3)}; F {'rises' if a['fitness_rises_with_load'] else 'falls'} with "
            f"load; best band {a['best_band_deg'][0]:g}-{a['best_band_deg'][1]:g} deg; tool in the pan at "
            f"{100 * a['fraction_workspace_ok']:.0f} % of the grid")


def _c15_text(r: dict) -> str:
    s = r["stats"].get("samples_vs_surface")
    if not s or not s.get("n"):
        return "not measured"
    m = r["stats"].get("samples_vs_model", {})
    return (f"{s['n']} simulated points vs the fitted surface: mean {s['mean_rel_pct']:.2f} %, max "
            f"{s['max_rel_pct']:.2f} %; vs the model itself: mean {m.get('mean_rel_pct', float('nan')):.2f} %, max "
            f"{m.get('max_rel_pct', float('nan')):.2f} % (independent simulation, not a test)")


def _c14(d):
    o = d["ours"]
    return (f"max fitness {o['max_fitness']:.2f} at {o['argmax']['load_n']:.0f} N, boom {o['argmax']['boom_deg']:.0f} deg; "
            f"{100 * o['fraction_below_0.7']:.0f} % of the grid below 0.7")


def _c15(d):
    return f"max error {d['ours']['max_rel_pct']:.1f} %, mean {d['ours']['mean_rel_pct']:.1f} % ({d['ours']['n']} points)"


STUDY = StudyContract(name="surfaces", title="Working-condition surfaces (Figures 4-5)", analysis=run_surfaces,
                      report=report, outputs=surface_figures, claims={"C14": _c14, "C15": _c15}, order=40,
                      indent=2, allow_nan=False)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results

__all__ = ["STUDY", "figures_from_results", "report", "write_outputs"]
