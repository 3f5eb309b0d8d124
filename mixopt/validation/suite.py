"""The model-validation study: every part run in turn (:func:`run_validation`) and the
verdicts on claims C8, C16, C17 and C18 (:func:`claims`).

"Prototype" rows are an independent simulation, never a physical test (see
:mod:`mixopt.validation.cases`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..problem import MixingArmProblem
from . import calibration as vcal
from . import fatigue as vfat
from . import multibody as vmb
from . import structure as vst
from .cases import DEFAULT_CYCLES, SIMULATION_NOTE, DesignCase, optimised_x, sized_design

QUICK_CYCLES = DEFAULT_CYCLES[:2]


@dataclass
class ValidationSettings:
    """What :func:`run_validation` does; :meth:`quick_settings` is the smoke-test size.

    ``cycle_convergence``: the evaluation's time-sampling study
    (``benchmarks.sampling.convergence_study``'s result), passed in by the caller with
    ``cycle_convergence_source`` saying where it came from (``None``: not available).
    """

    optimised: object = "auto"
    compare_path: str | None = None
    lhs_samples: int = 2000
    cycles: tuple = DEFAULT_CYCLES
    sim_cycles: int = 2
    timesteps_s: tuple = (0.004, 0.002, 0.001, 0.0005, 0.00025)
    #: relative change that counts as converged; None: the paper's (claim C17)
    convergence_tol: float | None = None
    fe_designs: int = 20
    stability_boom_deg: tuple = tuple(float(b) for b in range(0, 181, 15))
    stability_slew_deg: tuple = (-90.0, 0.0, 45.0, 90.0, 180.0)
    calibration_poses: int = 40
    fatigue_samples: int = 256
    friction_sensitivity: tuple = (0.5, 2.0)
    tanh_check: bool = True
    cycle_convergence: dict | None = None
    cycle_convergence_source: str = "not run"
    seed: int = 2024
    quick: bool = False

    @classmethod
    def quick_settings(cls, **kw) -> ValidationSettings:
        base: dict[str, Any] = dict(lhs_samples=300, cycles=QUICK_CYCLES, timesteps_s=(0.004, 0.002), fe_designs=2,
                    stability_boom_deg=(0.0, 90.0, 180.0), stability_slew_deg=(0.0,), calibration_poses=20,
                    fatigue_samples=128, friction_sensitivity=(), tanh_check=False, quick=True)
        base.update(kw)
        return cls(**base)


def run_validation(settings: ValidationSettings | None = None, *, paper: dict, progress=print) -> dict:
    """Run every part of the study and return one document (JSON-serialisable once the
    ``multibody["_series"]`` time series, kept for the figures, are dropped).

    ``paper``: the paper's numbers and our verdict rules (:func:`mixopt.studies.claims.claims`,
    passed in by the caller: validation sits below the studies that own that file)."""
    s = settings or ValidationSettings()
    if s.convergence_tol is None:
        s = replace(s, convergence_tol=paper["C17"]["relative_change"])
    assert s.convergence_tol is not None  # for the type checker: set just above
    say = progress or (lambda *a, **k: None)
    t_start = time.perf_counter()
    timings = {}
    problem = MixingArmProblem()
    x_opt, src = optimised_x(problem, s.optimised, compare_path=s.compare_path, lhs_samples=s.lhs_samples,
                             seed=s.seed)
    designs = [sized_design(problem, problem.baseline_x, "baseline", "the shipped reference arm"),
               sized_design(problem, x_opt, "optimised", src)]
    doc = {"settings": _settings_doc(s), "designs": {d.name: _design_doc(problem, d) for d in designs}}

    def part(name, fn):
        t0 = time.perf_counter()
        say(f"validation: {name} ...")
        doc[name] = fn()
        timings[name] = time.perf_counter() - t0
        say(f"validation: {name} done in {timings[name]:.1f} s")

    part("timestep_convergence", lambda: vmb.timestep_convergence(problem, designs[0], s.cycles[0], s.timesteps_s,
                                                                   tol=s.convergence_tol, sim_cycles=s.sim_cycles))
    dt = doc["timestep_convergence"]["chosen_timestep_s"]
    doc["cycle_convergence"] = vmb.cycle_metric_convergence(s.cycle_convergence, s.cycle_convergence_source)
    part("ideal_check", lambda: vmb.ideal_checks(problem, designs, s.cycles))
    part("multibody", lambda: vmb.multibody_study(problem, designs, s.cycles, timestep=dt, sim_cycles=s.sim_cycles,
                                                  friction_sensitivity=s.friction_sensitivity,
                                                  tanh_check=s.tanh_check))
    part("stability", lambda: vmb.stability_study(problem, designs, s.stability_boom_deg, s.stability_slew_deg))
    part("fe", lambda: vst.fe_study(problem, designs, s.fe_designs, seed=s.seed))
    part("calibration", lambda: vcal.calibration_study(designs[0].arm, s.calibration_poses, seed=s.seed))
    part("fatigue", lambda: vfat.fatigue_study(problem, designs, s.cycles, samples=s.fatigue_samples))
    doc["claims"] = claims(doc, paper)
    doc["timings_s"] = {**timings, "total": time.perf_counter() - t_start}
    return doc


def _settings_doc(s: ValidationSettings) -> dict:
    d = {k: getattr(s, k) for k in ("lhs_samples", "sim_cycles", "timesteps_s", "convergence_tol", "fe_designs",
                                    "stability_boom_deg", "stability_slew_deg", "calibration_poses", "fatigue_samples",
                                    "friction_sensitivity", "tanh_check", "cycle_convergence_source", "seed", "quick")}
    d["optimised"] = s.optimised if isinstance(s.optimised, str) else list(map(float, np.asarray(s.optimised)))
    d["cycles"] = [dict(c.__dict__) for c in s.cycles]
    return d


def _design_doc(problem, d: DesignCase) -> dict:
    keys = ("mass_kg", "stiffness_n_per_mm", "worst_direction_stiffness_n_per_mm", "strength_margin_mpa",
            "efficiency_pct", "energy_j", "f1_hz", "min_safety_factor", "fitness", "feasible")
    return {"source": d.source, "x": dict(zip(problem.var_names, map(float, d.x))),
            "metrics": {k: d.metrics[k] for k in keys},
            "deflection_mm": d.metrics["deflection_mm"],
            "actuator_mass_kg": [j.actuator_mass_kg for j in d.mixing_arm.joints],
            "rated_torque_nm": d.rated_torque_nm.tolist(),
            "materials": [t.material.key for t in d.mixing_arm.tubes]}


# -- claims -------------------------------------------------------------------------------------------------


def claims(doc: dict, paper: dict) -> dict:
    """Verdicts on C8, C16, C17, C18, with the criterion each was judged by (fixed before the runs;
    ``paper``: the claims file, see :func:`run_validation`)."""
    out = {}
    rmse, pos_mm = paper["C16"]["torque_rmse_pct"], paper["C16"]["peak_position_error_mm"]
    c8_pct, c8_band = paper["C8"]["change_pct"], paper["rules"]["before_after"]["c8_band_pct"]
    hf = [r for r in doc["multibody"]["runs"] if r["effects"] == "high_fidelity"]
    overall = max(r["torque_rmse_pct"]["overall"] for r in hf)
    joint = max(max(r["torque_rmse_pct"]["per_joint"]) for r in hf)
    pos = max(r["peak_position_error_mm"] for r in hf)
    parts = {"overall_torque_rmse_below_8pct": overall < rmse, "every_joint_torque_rmse_below_8pct": joint < rmse,
             "peak_position_error_below_5mm": pos < pos_mm}
    out["C16"] = {"claim": "model vs high-fidelity multibody reference: joint torque RMSE < 8 %, peak position error "
                           "< 5 mm (paper 2.2.4)",
                  "ours": {"worst_overall_torque_rmse_pct": overall, "worst_single_joint_torque_rmse_pct": joint,
                           "worst_peak_position_error_mm": pos, "cycles": sorted({r["cycle"] for r in hf})},
                  "parts": parts, "verdict": _verdict(list(parts.values())),
                  "criterion": "every high-fidelity run (both designs, every cycle); the torque RMSE read both over "
                               "all joints together and joint by joint; reproduced only if all three hold",
                  "note": SIMULATION_NOTE}
    e = doc["multibody"]["energy_claim"]
    primary = "standard" if "standard" in e else "design"
    v = e[primary]["high_fidelity_pct"]
    out["C8"] = {"claim": "energy per mixing cycle -9.8 % vs baseline (prototype, 3.1.4)",
                 "ours": {k: {kk: vv for kk, vv in val.items() if kk.endswith("pct")} for k, val in e.items()},
                 "primary_cycle": primary,
                 "verdict": ("reproduced" if abs(v - c8_pct) <= c8_band else
                             "partly reproduced" if v < 0 else "not reproduced"),
                 "criterion": f"high-fidelity energy change on the {primary} cycle (the same stroke for both arms): "
                              f"reproduced within {c8_band:g} points of -9.8 %, partly if it is any reduction",
                 "note": SIMULATION_NOTE}
    tc = doc["timestep_convergence"]
    cc = doc.get("cycle_convergence") or {}
    ok_sim = tc["key_state_converged_timestep_s"] is not None
    ok_cyc = cc.get("smallest_converged_samples") is not None if cc.get("available") else None
    out["C17"] = {"claim": "time-step convergence: relative change < 0.5 % between successive step sizes (2.2.4)",
                  "ours": {"simulation_key_states_converged_at_s": tc["key_state_converged_timestep_s"],
                           "simulation_metrics_converged_at_s": tc["metrics_converged_timestep_s"],
                           "simulation_timestep_used_s": tc["chosen_timestep_s"],
                           "cycle_samples_converged": cc.get("smallest_converged_samples"),
                           "cycle_samples_used": cc.get("model_samples")},
                  "verdict": _verdict([ok_sim] + ([ok_cyc] if ok_cyc is not None else [])),
                  "criterion": "the paper's key states (tool trajectory, joint torques) change < 0.5 % when the MuJoCo "
                               "step is halved, and the evaluation's metrics change < 0.5 % when its samples per cycle "
                               "are doubled (if that study is available)"}
    st = doc["stability"]
    ok = all(r["all_left_half_plane"] for r in st["default"])
    out["C18"] = {"claim": "linearised closed-loop poles in the left half plane around equilibria (2.2.4)",
                  "ours": {d["design"]: {"max_real_part": d["max_real_part"],
                                         "min_damping_ratio": d["min_damping_ratio"],
                                         "least_damped": d["least_damped"]} for d in st["default"]},
                  "verdict": "reproduced" if ok else "not reproduced",
                  "criterion": "every grid point, both designs, the documented PD + gravity-compensation controller",
                  "note": "the open-loop arm is not asymptotically stable (max real part "
                          + ", ".join(f"{o['max_real_part']:.3g}" for o in st["open_loop"])
                          + " 1/s): the claim holds for the closed loop"}
    return out


def _verdict(oks: list[bool]) -> str:
    if all(oks):
        return "reproduced"
    return "partly reproduced" if any(oks) else "not reproduced"


__all__ = ["QUICK_CYCLES", "ValidationSettings", "claims", "run_validation"]
