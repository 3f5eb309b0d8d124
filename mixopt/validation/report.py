"""Outputs of the validation study: ``validation.json``, ``validation.md`` and ``validation_*.png``.

The study's contract (:data:`STUDY`) is declared here, beside its outputs."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..harness.contract import StudyContract
from ..harness.io import fmt as _f
from ..harness.io import header, markdown_table
from .cases import SIMULATION_NOTE
from .report_figures import figures
from .suite import run_validation


def document(doc: dict) -> dict:
    """The study document of :func:`~mixopt.validation.suite.run_validation`'s result, what
    ``validation.json`` stores: the header (:func:`~mixopt.harness.io.header`, from its
    settings; a document that has one keeps it), then its body without the tracking time
    series under ``multibody._series`` (drawn, not stored)."""
    return {**header(doc["settings"], quick=bool(doc["settings"].get("quick"))), **_stored(doc)}


def _stored(doc: dict) -> dict:
    return {**doc, "multibody": {k: v for k, v in doc["multibody"].items() if k != "_series"}}


def _figures(doc: dict, out: Path) -> list[Path]:
    """The figures: of a committed document every one but the tracking time series, which
    ``validation.json`` does not store (``python3 tasks.py run validate`` draws it)."""
    return figures(_stored(doc), doc["multibody"].get("_series", {}), out)


# -- Markdown ------------------------------------------------------------------------------------
def report(doc: dict) -> str:
    c = doc["claims"]
    st = doc["settings"]
    L = ["# Model validation", "",
         "**The paper's ADAMS reference and its physical prototype are replaced here by an independent, "
         "higher-fidelity simulation** (MuJoCo, loaded from our URDF export, with joint friction, rotor inertia and a "
         "drive-loss model unlike ours). Every row labelled *high fidelity* or *prototype stand-in* below is that "
         "simulation, **not a physical test**.", "",
         f"Run: {'quick (smoke-test size)' if st['quick'] else 'full'}; total {doc['timings_s']['total']:.0f} s. "
         f"Produced by `python3 tasks.py run validate`; the logic is in `mixopt/validation/`.", ""]
    L += ["## Claims", "", markdown_table(["claim", "paper", "ours", "verdict"], [
        ["C8", "energy per mixing cycle -9.8 % vs baseline (prototype)",
         _c8_text(c["C8"]) + " (prototype stand-in: an independent simulation, not a physical test)",
         c["C8"]["verdict"]],
        ["C16", "torque RMSE < 8 %, peak position error < 5 mm vs ADAMS", _c16_text(c["C16"])
         + " (reference: an independent simulation, not ADAMS nor a test)", c["C16"]["verdict"]],
        ["C17", "< 0.5 % change between successive step sizes", _c17_text(c["C17"]), c["C17"]["verdict"]],
        ["C18", "linearised poles in the left half plane", _c18_text(c["C18"]), c["C18"]["verdict"]],
    ]), ""]
    for k in ("C8", "C16", "C17", "C18"):
        L.append(f"- **{k}** criterion: {c[k]['criterion']}." + (f" {c[k]['note'][0].upper()}{c[k]['note'][1:]}."
                                                                 if "note" in c[k] and k == "C18" else ""))
    L += ["", "## Designs", ""]
    rows = []
    for name, d in doc["designs"].items():
        m = d["metrics"]
        rows.append([name, d["source"], m["mass_kg"], m["stiffness_n_per_mm"], m["energy_j"], m["efficiency_pct"],
                     ", ".join(d["materials"]), _f(m["fitness"], 4)])
    L += [markdown_table(["design", "where from", "mass kg", "stiffness N/mm", "energy J (eval.)", "efficiency %",
                          "materials (turret, segments)", "fitness"], rows), ""]
    if "Latin hypercube" in doc["designs"].get("optimised", {}).get("source", ""):
        L += ["**No GA result (`results/compare.json`) was available**, so the 'optimised' design is a stand-in: the "
              "fittest feasible design of a Latin hypercube sample. The energy comparison (C8) is about that design, "
              "not about the GA's optimum; rerun `python3 tasks.py run validate` after `python3 tasks.py run compare`.",
              ""]
    L += _multibody_md(doc) + _fe_md(doc) + _stability_md(doc) + _convergence_md(doc) + _calibration_md(doc) \
        + _fatigue_md(doc)
    L += ["## Figures", "",
          "- `validation_tracking.png`: joint torques, our model (feedforward) vs the high-fidelity run, and the tool "
          "position error over the design cycle.",
          "- `validation_rmse.png`: torque RMSE and peak tool position error per cycle and design, with the paper's "
          "8 % and 5 mm.",
          "- `validation_energy.png`: energy per cycle, our model vs the high-fidelity simulation, and the "
          "optimised-vs-baseline change (C8).",
          "- `validation_convergence.png`: relative change per halving of the MuJoCo step, and of the evaluation's "
          "samples per cycle (C17).",
          "- `validation_stability.png`: closed-loop eigenvalues over the working range (C18).",
          "- `validation_fe.png`: FE vs analytic stiffness and stress error distribution.",
          "- `validation_calibration.png`: pose errors before and after D-H calibration, parameter errors.",
          "- `validation_fatigue.png`: root stress histories and ranges against the endurance limits.", "",
          "## Timings (s)", "", markdown_table(["part", "s"], [[k, v] for k, v in doc["timings_s"].items()]), ""]
    return "\n".join(L)


def _c8_text(c) -> str:
    o = c["ours"]
    parts = []
    for k in ("standard", "design", "high_load", "wide_boom"):
        if k in o:
            parts.append(f"{k}: model {o[k]['model_pct']:+.1f} %, high fidelity {o[k]['high_fidelity_pct']:+.1f} %")
    if "evaluation_metric" in o:
        parts.append(f"evaluation energy_j {o['evaluation_metric']['model_pct']:+.1f} %")
    return "; ".join(parts)


def _c16_text(c) -> str:
    o = c["ours"]
    return (f"worst run: overall torque RMSE {o['worst_overall_torque_rmse_pct']:.2f} %, worst single joint "
            f"{o['worst_single_joint_torque_rmse_pct']:.2f} %, peak position error "
            f"{o['worst_peak_position_error_mm']:.2f} mm")


def _c17_text(c) -> str:
    o = c["ours"]
    s = (f"MuJoCo step: key states converge at {_ms(o['simulation_key_states_converged_at_s'])}, the validation "
         f"metrics at {_ms(o['simulation_metrics_converged_at_s'])}; used {_ms(o['simulation_timestep_used_s'])}")
    if o.get("cycle_samples_converged") is not None:
        s += (f"; evaluation: {o['cycle_samples_converged']} samples per cycle converge (model uses "
              f"{o['cycle_samples_used']})")
    return s


def _ms(v):
    return "not within the steps tried" if v is None else f"{1e3 * v:g} ms"


def _c18_text(c) -> str:
    out = []
    for k, v in c["ours"].items():
        re, im = v["least_damped"]["eigenvalue"]
        out.append(f"{k}: max Re = {v['max_real_part']:.3g} 1/s, least damping ratio {v['min_damping_ratio']:.3f} "
                   f"(lambda = {re:.3g} {im:+.3g}j at boom {v['least_damped']['boom_deg']:g} deg)")
    return "; ".join(out)


def _multibody_md(doc) -> list[str]:
    mb, ic = doc["multibody"], doc["ideal_check"]
    e, ctl = mb["effects"], mb["controller"]
    alpha = e["rotor_torque_to_inertia_rad_per_s2"]
    L = ["## 1. Multibody cross-check (stand-in for ADAMS and the prototype)", "",
         SIMULATION_NOTE[0].upper() + SIMULATION_NOTE[1:], "",
         "### (a) The same ideal rigid model", "",
         f"MuJoCo's `mj_inverse` along every cycle (64 samples), the tool load entered as MuJoCo's own `J^T f` at the "
         f"massless tool body (`mj_applyFT`), against our Newton-Euler torques: largest relative difference "
         f"**{ic['max_relative_error']:.2e}** (tolerance {ic['tolerance']:.0e}; "
         f"{'all passed' if ic['all_passed'] else 'FAILED'}). The test suite checks that a 1 % change of one link "
         f"mass fails this check.", "",
         "### (b) With the effects the design model leaves out", "",
         "Plausible values fixed before any run (scaled by each joint's rated torque tau_r from the evaluation's "
         "sizing), never tuned:", "",
         f"- gear ratio {e['gear_ratio']:g}; rotor inertia = motor rated torque / {alpha:g} rad/s^2, reflected: "
         f"MuJoCo `armature` = ratio^2 x rotor inertia = ratio x tau_r / {alpha:g};",
         f"- Coulomb friction {100 * e['coulomb_fraction']:g} % of tau_r as MuJoCo `frictionloss` (a dry-friction "
         f"constraint: constraints enabled, joint limits switched off); viscous damping "
         f"{100 * e['viscous_fraction_s_per_rad']:g} % of tau_r per rad/s (`damping`);",
         f"- drive losses unlike ours: motors rated at tau_r x {e['rated_speed_rad_per_s']:g} rad/s, "
         f"{100 * e['motor_rated_efficiency']:g} % rated efficiency, losses {100 * e['copper_share']:g} % copper "
         f"(~ tau^2) and the rest iron (~ |speed|); axes share a DC bus, net braking power is burnt (no regeneration "
         f"to the grid), inverter {100 * e['inverter_efficiency']:g} %. (Ours: gear efficiency 90 % each way, copper "
         f"loss 0.05 W/(N m) tau^2 / tau_r, per joint, no regeneration.)",
         f"- controller: joint PD + feedforward, feedforward = OUR model's torques, bandwidth "
         f"{ctl['bandwidth_hz']:g} Hz, damping ratio {ctl['damping_ratio']:g} (gains from our mass matrix at the "
         f"cycle's mean pose); the tool load acts on the simulated tool velocity; MuJoCo Euler integrator at "
         f"{1e3 * mb['timestep_s']:g} ms; {mb['sim_cycles']} cycles simulated, the last one measured.", "",
         "Torque RMSE is RMS(applied - our model) / RMS(our model), per joint and over all joints together. Position "
         "error is the distance between the simulated tool and the tool of our model on the reference trajectory. "
         "The MuJoCo bodies are rigid, so this is the tracking error the unmodelled effects cause; the paper's "
         "deviation 'due to compliance' has no counterpart in the simulation. The structure's elastic deflection is "
         "checked by the finite-element model (section 2); for scale, our model's static deflection under the 500 N "
         "maximum tool load is " + ", ".join(f"{k} {v['deflection_mm']:.2f} mm" for k, v in doc["designs"].items()
                                               if "deflection_mm" in v) + ".", ""]
    rows = []
    for r in mb["runs"]:
        rows.append([r["design"], r["cycle"], r["effects"], r["torque_rmse_pct"]["overall"],
                     " / ".join(f"{v:.2f}" for v in r["torque_rmse_pct"]["per_joint"]), r["peak_position_error_mm"],
                     r["energy_model_j"], r["energy_sim_j"], r["energy_difference_pct"], r["efficiency_model_pct"],
                     r["efficiency_sim_pct"]])
    L += [markdown_table(["design", "cycle", "run", "torque RMSE %", "per joint % (slew/shoulder/elbow/wrist)",
                          "peak pos. err. mm", "energy model J", "energy sim J", "energy diff. %", "eff. model %",
                          "eff. sim %"], rows), ""]
    extra = list(mb.get("friction_sensitivity", [])) + ([mb["tanh_friction"]] if mb.get("tanh_friction") else [])
    if extra:
        L += ["Sensitivity (baseline, design cycle): friction scaled, and Coulomb friction as a smooth tanh torque "
              "instead of MuJoCo's constraint:", "",
              markdown_table(["run", "torque RMSE %", "worst joint %", "peak pos. err. mm", "energy diff. %"],
                             [[r["effects"], r["torque_rmse_pct"]["overall"], max(r["torque_rmse_pct"]["per_joint"]),
                               r["peak_position_error_mm"], r["energy_difference_pct"]] for r in extra]), ""]
    ec = mb["energy_claim"]
    L += ["Energy per cycle, optimised vs baseline (C8):", "",
          markdown_table(["cycle", "our model %", "high fidelity %", "baseline J (model / sim)",
                          "optimised J (model / sim)"],
                         [[k, v["model_pct"], v["high_fidelity_pct"],
                           f"{v['baseline_j']['model']:.0f} / {v['baseline_j']['high_fidelity']:.0f}",
                           f"{v['optimised_j']['model']:.0f} / {v['optimised_j']['high_fidelity']:.0f}"]
                          for k, v in ec.items() if k != "evaluation_metric"]), "",
          f"The evaluation's own metric (each design on its own cycle, 64 samples): energy "
          f"{ec['evaluation_metric']['model_pct']:+.2f} %, efficiency "
          f"{ec['evaluation_metric']['efficiency_change_pct']:+.2f} % (relative).", ""]
    return L


def _convergence_md(doc) -> list[str]:
    tc, cc = doc["timestep_convergence"], doc["cycle_convergence"]
    L = ["## 4. Time-step convergence", "",
         f"MuJoCo step halved from {1e3 * tc['timesteps_s'][0]:g} ms (baseline, high fidelity, {tc['cycle']} cycle). "
         f"Key states: tool trajectory (max |p_a - p_b| / stroke) and joint torques (max over joints of RMS "
         f"difference / RMS). Metrics: torque RMSE, peak position error, energy.", "",
         markdown_table(["step ms", "halved to ms", "trajectory", "torque", "torque RMSE", "peak pos. err.", "energy"],
                        [[1e3 * s["from_s"], 1e3 * s["to_s"], s["trajectory_change"], s["torque_change"],
                          s["metric_changes"]["torque_rmse_pct"], s["metric_changes"]["peak_position_error_mm"],
                          s["metric_changes"]["energy_sim_j"]] for s in tc["steps"]]), "",
         f"Key states converge (< {100 * tc['tolerance']:g} %) at {_ms(tc['key_state_converged_timestep_s'])}; the "
         f"metrics too at {_ms(tc['metrics_converged_timestep_s'])}. Step used for every run: "
         f"**{1e3 * tc['chosen_timestep_s']:g} ms** ({tc['choice']}).", ""]
    if cc.get("available"):
        L += [f"Evaluation cycle metrics (samples per cycle doubled; source: {cc['source']}):", "",
              markdown_table(["samples", "doubled to", "max relative change"],
                             [[s["from"], s["to"], s["max_relative_change"]] for s in cc["steps"]]), "",
              f"Smallest resolution that converges: {cc['smallest_converged_samples']}; the model uses "
              f"{cc['model_samples']}.", ""]
    else:
        L += [f"Evaluation cycle-metric convergence: not available ({cc.get('source')}).", ""]
    return L


def _stability_md(doc) -> list[str]:
    st = doc["stability"]
    booms = ", ".join(f"{b:g}" for b in doc["settings"]["stability_boom_deg"])
    slews = ", ".join(f"{s:g}" for s in doc["settings"]["stability_slew_deg"])
    L = ["## 3. Closed-loop stability", "",
         f"Controller: {st['law']}. Linearised with CasADi Jacobians of our forward dynamics "
         f"(`symbolic_functions(n)['forward_dynamics']` with the sized arm's parameter vector) about equilibria at "
         f"boom angles {booms} deg x slew angles {slews} deg (middle joint at its nominal angle, tool arm hanging "
         f"vertical; the slew angle leaves the dynamics unchanged, gravity being along the slew axis).", "",
         markdown_table(["design", "model", "max real part 1/s", "least damping ratio", "least-damped eigenvalue",
                         "all in LHP"],
                        [[r["design"], k, r["max_real_part"], r["min_damping_ratio"],
                          f"{r['least_damped']['eigenvalue'][0]:.3g} {r['least_damped']['eigenvalue'][1]:+.3g}j "
                          f"(boom {r['least_damped']['boom_deg']:g} deg)", r["all_left_half_plane"]]
                         for k in ("default", "with_armature_and_damping") for r in st[k]]), "",
         "Open loop (no controller): max real part " + ", ".join(f"{o['design']} {o['max_real_part']:.3g} 1/s"
                                                             for o in st["open_loop"])
         + " - not asymptotically stable, as a free arm under gravity is not.", ""]
    return L


def _fe_md(doc) -> list[str]:
    fe = doc["fe"]
    d = fe["distribution"]
    tube = fe["cantilever"]
    rows = [[k, v["median"], v["max"]] for k, v in d.items()]
    opt = fe["options"]
    same = "exact for all" if fe["all_reproduce_evaluation"] else "MISMATCH"
    L = ["## 2. Finite-element stiffness and stress check (PyNiteFEA)", "",
         "Each design in the evaluation's worst pose of its cycle becomes a 3-D frame: tubes as Euler-Bernoulli beam "
         "members (E, G, A, Iy = Iz, J), split at each link's centre of mass; the base clamped; each joint a spring "
         f"stub along its axis ({1e3 * opt['stub_length_m']:g} mm) whose torsion G J / L is the joint stiffness, its "
         f"other properties {opt['stub_factor']:g} x the tube's, and a rigid stub back to the joint. Unit loads at the "
         "tool give the 3x3 compliance; the cycle's d'Alembert loads at the peak-stress sample give the root stresses. "
         "PyNite has no shear deformation, so FE is compared with our analytic compliance with its Timoshenko shear "
         "term switched off (rows 'no shear'); the rows 'vs evaluation' are FE against the evaluation's values "
         f"(shear coefficient {fe['shear_coefficient']:g}), i.e. the shear term's share.", "",
         f"{fe['designs']} designs (baseline, optimised, {fe['designs'] - 2} from a Latin hypercube); our numpy "
         f"reproduction of the evaluation's stiffness metrics: {same}.",
         "", markdown_table(["quantity", "median |relative error|", "max |relative error|"], rows), "",
         f"Straight tube check (boom section, cantilever with tip load): FE vs Euler-Bernoulli "
         f"{tube['relative_error']:.1e}, torsion {tube['torsion_relative_error']:.1e}; Timoshenko shear lowers the "
         f"tip stiffness by {100 * tube['shear_share']:.2f} %.", ""]
    r0 = fe["rows"][:2]
    L += [markdown_table(["design", "vertical FE N/mm", "vertical eval. N/mm", "worst dir.", "worst FE N/mm",
                          "worst eval. N/mm", "root stress FE MPa", "root stress eval. MPa"],
                         [[r["design"], r["vertical"]["stiffness_fe_n_per_mm"], r["evaluation_stiffness_n_per_mm"],
                           r["worst"]["direction"], r["worst"]["stiffness_fe_n_per_mm"],
                           r["evaluation_worst_direction_stiffness_n_per_mm"],
                           " / ".join(f"{v:.2f}" for v in r["stress"]["peak_fe_mpa"]),
                           " / ".join(f"{v:.2f}" for v in r["stress"]["evaluation_peak_mpa"])] for r in r0]), ""]
    return L


def _calibration_md(doc) -> list[str]:
    cal = doc["calibration"]
    s = cal["base_frame"]["setup"]
    L = ["## 5. D-H calibration", "",
         f"Reference arm with every D-H row perturbed uniformly within +-{1e3 * s['length_tolerance_m']:g} mm (a, d) "
         f"and +-{math.degrees(s['angle_tolerance_rad']):g} deg (alpha, theta offset); {cal['base_frame']['poses']} "
         f"measured tool poses (position and orientation) at random joint angles for identification, as many for "
         f"validation, noise {1e3 * s['position_noise_m']:g} mm and {math.degrees(s['orientation_noise_rad']):g} deg "
         f"(1 sigma). `scipy.optimize.least_squares` (trf) with CasADi Jacobians of the forward kinematics with "
         f"respect to the parameter vector, noise-weighted residuals, bounds +-{s['bound_factor']:g} tolerances.", "",
         "Identifiability is decided by QR with column pivoting of the tolerance-scaled parameter Jacobian at the "
         "nominal arm; parameters beyond its rank are **fixed** at nominal and the kept ones absorb them (reported as "
         "combinations).", ""]
    rows = []
    for key, label in (("base_frame", "poses measured in the base frame"),
                       ("fitted_frame", "measurement frame fitted too (6 more parameters)")):
        r = cal[key]
        rows.append([label, ", ".join(r["fixed_unidentifiable"]), r["pose_error_before"]["position_rms_mm"],
                     r["pose_error_after"]["position_rms_mm"], r["pose_error_true_parameters"]["position_rms_mm"],
                     r["pose_error_before"]["orientation_rms_deg"], r["pose_error_after"]["orientation_rms_deg"],
                     r["max_identified_length_error_mm"], r["max_identified_angle_error_deg"]])
    L += [markdown_table(["setup", "fixed (unidentifiable)", "pos. RMS before mm", "after mm", "noise floor mm",
                          "orient. RMS before deg", "after deg", "max param. error mm", "max param. error deg"], rows),
          "", "Identified combinations (first order; the fixed parameters absorbed): " + "; ".join(
              f"{label}: " + ", ".join(_combination(q) for q in cal[key]["parameters"] if q["absorbs"])
              for key, label in (("base_frame", "base frame"), ("fitted_frame", "frame fitted"))) + ". The d "
          "offsets along the three parallel pitch axes only add up; with the measurement frame fitted, the slew's "
          "angle offset and the turret height merge into the frame's rotation about and shift along the vertical.", ""]
    return L


def _combination(q) -> str:
    terms = []
    for a in q["absorbs"]:
        c = a["coefficient"]
        k = "" if np.isclose(abs(c), 1) else f"{abs(c):.3g} "
        terms.append(f"{'+' if c > 0 else '-'} {k}{a['parameter']}")
    return f"{q['name']} {' '.join(terms)} (error after {q['combination_error_after']:+.3g} {q['unit']})"


def _fatigue_md(doc) -> list[str]:
    fa = doc["fatigue"]
    du = fa["duty"]
    per_year = fa["assessments"][0]["cycles_per_year"]
    L = ["## 6. Fatigue of the tube roots", "",
         f"Normal stress (axial + bending) at 16 points round each tube root over one cycle "
         f"({fa['samples_per_cycle']} samples, rigid-body root wrenches of the sized arm), rainflow counted (ASTM "
         f"E1049, `rainflow` package; the periodic history closed at its peak), Palmgren-Miner. Duty: "
         f"{du['hours_per_day']:g} h/day, {du['days_per_year']:g} days/year at the 6 s cycle ({per_year:.3g} "
         f"cycles/year); design life {du['design_life_years']:g} years. Each row assumes the whole duty at that cycle.",
         "", "S-N curves (weld/joint detail at the root governs; parent material shown too):", ""]
    for mat, cs in fa["curves"].items():
        for kind, cv in cs.items():
            limit = cv["endurance_range_mpa"]
            L.append(f"- {mat} {kind}: {cv['name']}: {cv['source']}"
                     + (f"; endurance (constant-amplitude) range {limit:.1f} MPa" if limit else "; no endurance limit")
                     + (f"; gamma_Mf {cv['gamma_mf']:g}" if cv["gamma_mf"] != 1 else ""))
    rows = []
    for a in fa["assessments"]:
        for t in a["tubes"]:
            rows.append([a["design"], a["cycle"], t["tube"], t["material"], t["max_range_mpa"],
                         t["endurance_range_mpa"], t["peak_von_mises_mpa"], t["damage_per_year"],
                         t["damage_per_year_without_cutoff"],
                         "infinite" if t["life_years"] is None else f"{t['life_years']:.3g}", t["passes"]])
    L += ["", markdown_table(["design", "cycle", "tube", "material", "max range MPa", "endurance MPa",
                              "peak von Mises MPa", "damage/year", "damage/year (no cut-off)", "life years", "passes"],
                             rows), "",
          "Verdicts (paper 3.2.4: ranges below the endurance limits): " + "; ".join(
              f"{a['design']} ({a['cycle']}): {a['verdict']}" for a in fa["assessments"]) + ".", ""]
    return L


# -- the verdict table's reading of each claim ------------------------------------------------------
def _c16(d):
    o = d["ours"]
    return (f"torque RMSE {o['worst_overall_torque_rmse_pct']:.1f} % overall, {o['worst_single_joint_torque_rmse_pct']:.1f} % "
            f"worst joint; peak position error {o['worst_peak_position_error_mm']:.1f} mm")


def _c17(d):
    o = d["ours"]
    return (f"converged at dt = {o['simulation_metrics_converged_at_s']:g} s (used {o['simulation_timestep_used_s']:g} s); "
            f"{o['cycle_samples_converged']} cycle samples")


def _c18(d):
    o = d["ours"]
    worst = max(o[k]["max_real_part"] for k in o)
    return f"largest real part {worst:.2f} 1/s (baseline and optimised)"


#: C8 is in the document too (the prototype stand-in's energy); the verdict table reads the
#: before/after study's, whose optimised design is the comparison's
STUDY = StudyContract(name="validation", title="Model validation", analysis=run_validation, report=report,
                      outputs=_figures, store=document, claims={"C16": _c16, "C17": _c17, "C18": _c18},
                      command="python3 tasks.py run validate", order=80, allow_nan=False)

#: the study's one writer and its redrawing, the contract's (:class:`~mixopt.harness.contract.StudyContract`)
write_outputs = STUDY.write_outputs
figures_from_results = STUDY.figures_from_results
