"""Before / after: the best GA design of the comparison against the baseline (paper 2.4, 3.1.1-3.1.4).

* **Headline** (C1-C5): mass, stiffness, strength margin, energy efficiency and fitness of both
  designs over the working envelope (the evaluation's own metrics: envelope means), and the
  changes.
* **Table 6** (C13): the ranges of the same indices over a set of working conditions - tool load
  0-500 N (the mean mixing resistance, :data:`mixopt.studies.surfaces.LOAD_NOTE`) x boom angles
  across the baseline's working range (the boom angles at which its tool reaches the pan) - with
  both designs *as built* (:class:`mixopt.studies.surfaces.AsBuilt`: drives as sized over the
  working envelope; mass is then a constant of the hardware), and the mean improvement (the
  change of the condition-averaged value, signed so that positive is better), read at the
  mixing conditions only (both tools in the pan).
* **Prototype rows** (C6-C8): the paper's physical prototype cannot be built here. Mass is our
  model's; the static stiffness is also measured on the independent 3-D frame finite-element model
  (PyNite, :mod:`mixopt.validation.structure`), the peak stress under the maximum load is
  our model's root stress (which the FE model reproduces, see ``validation.json``), and the energy
  per cycle comes from the MuJoCo high-fidelity tracking simulation
  (:mod:`mixopt.validation.multibody`). Each is a *simulation, not a physical test*.
* **Energy and cycle time** (C19): energy per cycle in our model and in the simulation; the
  cycle time is defined as the *shortest period* at which the design still meets its speed, torque
  and frequency constraints, found by bisection on the evaluation config's ``period_s`` (the task
  fixes the cycle at 6 s, so a "time to complete the operation" has to be defined). Two readings:
  ``as_built`` (the arm with its drives as sized for the 6 s cycle over the envelope: peak torque <= rated torque,
  joint speed <= 1.5 rad/s, first natural frequency >= 5 x the third harmonic 3 / T) - the primary
  one - and ``resized`` (the evaluation at ``period_s = T``, drives re-sized: the catalogue torque
  limit, speed and frequency constraints). Each on the design's own stroke and on the standard
  stroke (the baseline's 100 deg sweep, like for like).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..fitness.fitness import FEASIBILITY_TOL, OBJECTIVES
from ..harness.contract import Verdict
from ..harness.io import header
from ..problem import MixingArmProblem
from ..validation.cases import DEFAULT_CYCLES, SIMULATION_NOTE, optimised_x, sized_design
from ..validation.multibody import HighFidelityModel, simulate
from ..validation.structure import fe_design_check
from .claims import claim, rules
from .surfaces import AS_BUILT_NOTE, LOAD_NOTE, AsBuilt, resized_points, simulation_timestep, workspace_band

INDICES = (*OBJECTIVES, "fitness")
SHORT = {"mass_kg": "mass", "stiffness_n_per_mm": "stiffness", "strength_margin_mpa": "strength",
         "efficiency_pct": "efficiency", "fitness": "fitness"}
#: +1: larger is better
SENSE = {"mass_kg": -1, "stiffness_n_per_mm": 1, "strength_margin_mpa": 1, "efficiency_pct": 1, "fitness": 1}

#: the paper's headline changes (3.1.2; signed changes, mass a reduction): index -> (claim, %)
PAPER_HEADLINE = {k: (cid, claim(cid)["change_pct"]) for k, cid in
                  zip(("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct", "fitness"),
                      ("C1", "C2", "C3", "C4", "C5"))}
#: Table 6: pre range, post range, mean improvement (%, positive = better as the paper words it)
PAPER_TABLE6 = {k: (tuple(v["pre"]), tuple(v["post"]), v["improvement_pct"]) for k, v in claim("C13").items()
                if isinstance(v, dict)}
PAPER_C6 = {k: claim("C6")[k] for k in ("baseline", "optimised", "stiffness_change_pct")}
PAPER_C7_MARGIN_PCT = claim("C7")["margin_below_yield_pct"]
C7_BAND_PCT = rules("before_after")["c7_band_pct"]
PAPER_C8_PCT = claim("C8")["change_pct"]
C8_BAND_PCT = rules("before_after")["c8_band_pct"]
PAPER_C19 = {k: claim("C19")[k] for k in ("cycle_time_pct", "energy_pct")}
VERDICT_RULE = rules("before_after")["verdict"]
TIME_CONSTRAINTS = ("torque", "joint_speed", "natural_frequency")


def _pct(after, before):
    return 100.0 * (after / before - 1.0)


def verdict_direction(ours: float, paper: float) -> Verdict:
    if ours is None or not np.isfinite(ours):
        return Verdict.NOT_MEASURED
    if ours * paper <= 0:
        return Verdict.NOT_REPRODUCED
    return Verdict.REPRODUCED if 0.5 <= ours / paper <= 2.0 else Verdict.PARTLY


def _combine(verdicts) -> Verdict:
    """Reproduced if every part is, partly if any part is reproduced or partly (a part not
    measured counts as not reproduced here)."""
    v = list(verdicts)
    if all(x == Verdict.REPRODUCED for x in v):
        return Verdict.REPRODUCED
    if any(x in (Verdict.REPRODUCED, Verdict.PARTLY) for x in v):
        return Verdict.PARTLY
    return Verdict.NOT_REPRODUCED


# -- cycle time --------------------------------------------------------------------------------------
def shortest_period(feasible: Callable[[float], bool], lo: float, hi: float, *, scan_step: float = 0.25,
                    tol: float = 1e-4) -> float | None:
    """The shortest period ``T`` in ``[lo, hi]`` from which ``feasible(T)`` holds up to ``hi``.

    Scans down from ``hi`` in steps of ``scan_step`` to the first infeasible period (so a
    non-monotone feasibility cannot hide a gap above the answer) and bisects that step to
    ``tol``. ``None`` if ``hi`` itself is infeasible; ``lo`` if every scanned period is feasible.
    """
    if not feasible(hi):
        return None
    good = hi
    while good - scan_step >= lo - 1e-12:
        t = good - scan_step
        if not feasible(t):
            bad = t
            break
        good = t
    else:
        if good - lo > 1e-12 and not feasible(lo):
            bad = lo
        else:
            return lo
    while good - bad > tol:
        mid = 0.5 * (good + bad)
        if feasible(mid):
            good = mid
        else:
            bad = mid
    return good


class _Periods:
    """Problems with ``period_s = T`` (one per period; the compiled evaluation is shared)."""

    def __init__(self, problem):
        self.problem, self._cache = problem, {}

    def __call__(self, T: float):
        key = round(float(T), 12)
        if key not in self._cache:
            cfg = self.problem.evaluator.config.replace(period_s=float(T))
            self._cache[key] = MixingArmProblem(self.problem.base, cfg, normalisation=self.problem.normalisation)
        return self._cache[key]


def period_constraints(problem, design, T: float, *, mode: str = "as_built", stroke="own", periods=None) -> dict:
    """Constraint values (``<= 0`` met) of ``design`` run at period ``T``, grouped as
    torque / joint_speed / natural_frequency (the worst of each group)."""
    periods = periods or _Periods(problem)
    pT = periods(T)
    if mode == "as_built":
        cfg = problem.evaluator.config
        m = AsBuilt(problem, design).evaluate(cfg.mixing_resistance_mean_n, cfg.nominal_pose_deg[1],
                                              joint_range_deg=stroke, problem=pT)
        g = m["constraints"]
        drives = {k: v for k, v in g.items() if k.startswith("overload_")}
    elif mode == "resized":
        if stroke != "own":
            raise ValueError("the resized reading runs the design's own stroke only (the stroke is a gene)")
        ev = pT.evaluate(np.asarray(design.x, float)[None])
        g = dict(zip(pT.constraint_names, ev.constraints[0]))
        drives = {k: v for k, v in g.items() if k.startswith("torque_limit_")}
    else:
        raise ValueError(f"mode must be 'as_built' or 'resized', got {mode!r}")
    worst = max(drives, key=lambda k: drives[k])
    return {"torque": float(drives[worst]), "joint_speed": float(g["joint_speed"]),
            "natural_frequency": float(g["natural_frequency"]), "torque_joint": int(worst.rsplit("_", 1)[1])}


def cycle_time(problem, design, *, mode: str = "as_built", stroke="own", constraints=TIME_CONSTRAINTS,
               lo: float = 0.5, hi: float | None = None, periods=None, tol: float = 1e-4) -> dict:
    """Shortest period meeting ``constraints`` (names of :func:`period_constraints`' groups)."""
    periods = periods or _Periods(problem)
    hi = hi or problem.evaluator.config.period_s
    unknown = set(constraints) - set(TIME_CONSTRAINTS)
    if unknown:
        raise ValueError(f"unknown constraint groups {sorted(unknown)}; use {TIME_CONSTRAINTS}")

    def ok(T):
        g = period_constraints(problem, design, T, mode=mode, stroke=stroke, periods=periods)
        return all(g[k] <= FEASIBILITY_TOL for k in constraints)

    T = shortest_period(ok, lo, hi, tol=tol)
    out = {"mode": mode, "stroke": stroke, "constraints": list(constraints), "period_s": T, "search": [lo, hi],
           "tolerance_s": tol}
    if T is not None:
        g = period_constraints(problem, design, T, mode=mode, stroke=stroke, periods=periods)
        out["at_period"] = g
        b = max((k for k in constraints), key=lambda k: g[k]) if T > lo else "none (search floor)"
        out["binding"] = f"torque (joint {g['torque_joint']})" if b == "torque" else b
    return out


# -- the study ------------------------------------------------------------------------------------------
@dataclass
class BeforeAfterSettings:
    loads_n: tuple = tuple(float(v) for v in range(0, 501, 50))
    n_angles: int = 6
    optimised: object = "auto"
    compare_path: str | None = None
    validation_path: str | None = None
    timestep_s: float | None = None
    sim_cycles: int = 2
    fe_check: bool = True
    quick: bool = False

    @classmethod
    def quick_settings(cls, **kw) -> BeforeAfterSettings:
        base: dict[str, Any] = dict(loads_n=(0.0, 300.0, 500.0), n_angles=2, timestep_s=0.004, fe_check=False, quick=True)
        base.update(kw)
        return cls(**base)


def headline(designs) -> dict:
    b, o = designs[0].metrics, designs[1].metrics
    rows = {}
    for k in INDICES:
        key = "fitness_raw" if k == "fitness" else k
        ch = _pct(o[key], b[key])
        cid, paper = PAPER_HEADLINE[k]
        rows[k] = {"claim": cid, "baseline": b[key], "optimised": o[key], "change_pct": ch,
                   "improvement_pct": SENSE[k] * ch, "paper_change_pct": paper,
                   "verdict": verdict_direction(ch, paper)}
    return rows


def _rows(designs, per) -> dict:
    rows = {}
    for k in INDICES:
        vb = np.array([p[k] for p in per[designs[0].name]])
        vo = np.array([p[k] for p in per[designs[1].name]])
        mean_ch = _pct(vo.mean(), vb.mean())
        pre, post, paper_imp = PAPER_TABLE6[k]
        imp = SENSE[k] * mean_ch
        rows[k] = {"before": [float(vb.min()), float(vb.max())], "after": [float(vo.min()), float(vo.max())],
                   "before_mean": float(vb.mean()), "after_mean": float(vo.mean()),
                   "mean_improvement_pct": imp,
                   "per_condition_improvement_pct": {"min": float(np.min(SENSE[k] * _pct(vo, vb))) if np.all(vb != 0)
                                                     else None,
                                                     "max": float(np.max(SENSE[k] * _pct(vo, vb))) if np.all(vb != 0)
                                                     else None},
                   "paper_before": list(pre), "paper_after": list(post), "paper_mean_improvement_pct": paper_imp,
                   "overlaps_paper": {"before": bool(vb.max() >= pre[0] and vb.min() <= pre[1]),
                                      "after": bool(vo.max() >= post[0] and vo.min() <= post[1])},
                   "verdict": verdict_direction(imp, paper_imp)}
    return rows


def table6(problem, designs, loads, angles) -> dict:
    """Both designs as built over the Table-6 grid. The rows report performance at the *mixing
    conditions* only: the grid points at which both designs' tools are in the pan."""
    per = {}
    for d in designs:
        grid = AsBuilt(problem, d).grid(loads, angles)
        per[d.name] = [q for row in grid for q in row]
    mixing = [all(per[d.name][i]["workspace_ok"] for d in designs) for i in range(len(per[designs[0].name]))]
    rows = _rows(designs, {n: [q for q, ok in zip(p, mixing) if ok] for n, p in per.items()}) if any(mixing) else {}
    resized = {d.name: resized_points(problem, d.x, loads, angles) for d in designs}
    r_mix = [all(resized[d.name][i]["workspace_ok"] for d in designs) for i in range(len(mixing))]
    resized_rows = (_rows(designs, {n: [q for q, ok in zip(p, r_mix) if ok] for n, p in resized.items()})
                    if any(r_mix) else {})
    feas = {n: {"conditions": len(p), "tool_in_pan": int(sum(q["workspace_ok"] for q in p)),
                "no_overload_etc": int(sum(q["mechanics_ok"] for q in p)),
                "feasible": int(sum(q["feasible"] for q in p))} for n, p in per.items()}
    compact = {n: [{k: q[k] for k in ("load_n", "boom_deg", *INDICES, "energy_j", "min_safety_factor", "workspace_ok",
                                      "mechanics_ok", "violated", "stress_to_yield", "peak_stress_mpa")}
                   for q in p] for n, p in per.items()}
    return {"loads_n": list(map(float, loads)), "angles_deg": list(map(float, angles)), "rows": rows,
            "mixing_conditions": int(sum(mixing)), "resized_rows": resized_rows, "feasibility": feas,
            "conditions": compact,
            "verdict": _combine(r["verdict"] for r in rows.values()) if rows else Verdict.NOT_MEASURED}


def c7_stress(problem, designs, t6: dict) -> dict:
    """Peak von Mises stress over yield under the maximum load of the Table-6 conditions."""
    Lmax = max(t6["loads_n"])
    out = {}
    for d in designs:
        pts = [p for p in t6["conditions"][d.name] if p["load_n"] == Lmax]
        worst = max(pts, key=lambda p: max(p["stress_to_yield"]))
        ratio = max(worst["stress_to_yield"])
        tube = int(np.argmax(worst["stress_to_yield"]))
        out[d.name] = {"load_n": Lmax, "boom_deg": worst["boom_deg"], "max_stress_to_yield": ratio,
                       "margin_below_yield_pct": 100 * (1 - ratio), "tube": d.mixing_arm.tubes[tube].label,
                       "peak_stress_mpa": worst["peak_stress_mpa"][tube],
                       "yield_mpa": worst["peak_stress_mpa"][tube] / ratio}
    m = out[designs[1].name]["margin_below_yield_pct"]
    verdict = (Verdict.REPRODUCED if abs(m - PAPER_C7_MARGIN_PCT) <= C7_BAND_PCT else
               Verdict.PARTLY if m > 0 else Verdict.NOT_REPRODUCED)
    return {"claim": "peak stress 22 % below yield under maximum load (prototype strain gauges, 3.1.4)",
            "ours": out, "verdict": verdict,
            "criterion": f"optimised design, every tube (turret included), the {Lmax:g} N conditions of Table 6: "
                         f"reproduced if the margin below yield is within {C7_BAND_PCT:g} points of 22 %, partly if "
                         "the stress stays below yield at all",
            "note": "our model's root stresses (rigid-body wrenches, the evaluation's von Mises formula), which the "
                    "validation's independent 3-D frame FE model reproduces; a simulation, not strain gauges"}


def c6_prototype(problem, designs, fe_check: bool) -> dict:
    out: dict[str, Any] = {"paper": PAPER_C6, "ours": {}}
    for d in designs:
        r = {"mass_kg": d.metrics["mass_kg"], "stiffness_n_per_mm": d.metrics["stiffness_n_per_mm"]}
        if fe_check:
            try:
                fe = fe_design_check(problem, d)
                r["stiffness_fe_n_per_mm"] = fe["vertical"]["stiffness_fe_n_per_mm"]
            except ImportError as e:  # PyNite missing
                r["stiffness_fe_n_per_mm"] = None
                r["fe_error"] = str(e)
        out["ours"][d.name] = r
    b, o = out["ours"][designs[0].name], out["ours"][designs[1].name]
    mass_ch = _pct(o["mass_kg"], b["mass_kg"])
    stiff_ch = _pct(o["stiffness_n_per_mm"], b["stiffness_n_per_mm"])
    fe_ch = (_pct(o["stiffness_fe_n_per_mm"], b["stiffness_fe_n_per_mm"])
             if o.get("stiffness_fe_n_per_mm") and b.get("stiffness_fe_n_per_mm") else None)
    out["changes_pct"] = {"mass": mass_ch, "stiffness_model": stiff_ch, "stiffness_fe": fe_ch}
    parts = {"baseline_726kg_960Nmm": bool(abs(b["mass_kg"] - 726) < 1 and abs(b["stiffness_n_per_mm"] - 960) < 1),
             "mass_change": verdict_direction(mass_ch, _pct(628, 726)),
             "stiffness_change": verdict_direction(fe_ch if fe_ch is not None else stiff_ch, 14.1)}
    out["parts"] = parts
    out["verdict"] = _combine([parts["mass_change"], parts["stiffness_change"]])
    out["claim"] = ("baseline 726 kg, 960 N/mm; optimised (prototype) 628 kg, 1095 N/mm (+14.1 %) (3.1.4)")
    out["criterion"] = ("the baseline values hold by construction (two constants were calibrated to them); the "
                        "verdict is on the changes: mass vs -13.5 %, static stiffness (the FE frame model's, our "
                        "stand-in for the static load test) vs +14.1 %, by the direction rule")
    out["note"] = ("mass is our model's (a simulation cannot weigh a prototype); stiffness is also measured on the "
                   "independent 3-D frame finite-element model (PyNite): a simulation, not a static load test")
    return out


def energy_runs(problem, designs, timestep: float, sim_cycles: int) -> dict:
    """MuJoCo high-fidelity energy per cycle of both designs on the design and standard cycles."""
    rows = {}
    for c in DEFAULT_CYCLES[:2]:
        for d in designs:
            s = simulate(problem, d, c, effects=HighFidelityModel(), timestep=timestep, sim_cycles=sim_cycles).summary
            rows[f"{d.name}/{c.name}"] = {k: s[k] for k in ("energy_model_j", "energy_sim_j", "useful_work_model_j",
                                                            "useful_work_sim_j", "efficiency_model_pct",
                                                            "efficiency_sim_pct")}
            rows[f"{d.name}/{c.name}"]["torque_rmse_pct"] = s["torque_rmse_pct"]["overall"]
    out: dict[str, Any] = {"runs": rows, "timestep_s": timestep}
    b, o = designs[0].name, designs[1].name
    for cycle in ("design", "standard"):
        out[cycle] = {"model_pct": _pct(rows[f"{o}/{cycle}"]["energy_model_j"], rows[f"{b}/{cycle}"]["energy_model_j"]),
                      "high_fidelity_pct": _pct(rows[f"{o}/{cycle}"]["energy_sim_j"], rows[f"{b}/{cycle}"]["energy_sim_j"])}
    return out


def validation_energy(validation_path, x_opt) -> dict | None:
    """C8 from ``validation.json`` if its optimised design is ours."""
    p = Path(validation_path) if validation_path else None
    if p is None or not p.exists():
        return None
    doc = json.loads(p.read_text())
    try:
        xv = np.array(list(doc["designs"]["optimised"]["x"].values()), float)
        same = bool(np.allclose(xv, x_opt, rtol=0, atol=1e-9))
        return {"file": p.name, "same_optimised_design": same, "source": doc["designs"]["optimised"]["source"],
                "C8": doc["claims"]["C8"] if same else None}
    except (KeyError, ValueError):
        return {"file": p.name, "same_optimised_design": False}


def c8_claim(energy: dict, vdoc: dict | None) -> dict:
    v = energy["standard"]["high_fidelity_pct"]
    verdict = (Verdict.REPRODUCED if abs(v - PAPER_C8_PCT) <= C8_BAND_PCT else Verdict.PARTLY if v < 0
               else Verdict.NOT_REPRODUCED)
    return {"claim": "energy per mixing cycle -9.8 % vs baseline (prototype, 3.1.4)",
            "ours": {c: energy[c] for c in ("design", "standard")}, "primary_cycle": "standard", "verdict": verdict,
            "criterion": f"high-fidelity energy change on the standard cycle (the baseline's 100 deg stroke, the same "
                         f"for both arms): reproduced within {C8_BAND_PCT:g} points of -9.8 %, partly if any "
                         "reduction",
            "validation_json": vdoc, "note": SIMULATION_NOTE}


def c19_claim(problem, designs, energy: dict, times: dict) -> dict:
    b, o = designs[0], designs[1]
    e_model = _pct(o.metrics["energy_j"], b.metrics["energy_j"])
    prim = times["as_built/own"]
    tb, to = prim[b.name]["period_s"], prim[o.name]["period_s"]
    t_ch = _pct(to, tb) if tb and to else None
    parts = {"energy": verdict_direction(e_model, PAPER_C19["energy_pct"]),
             "cycle_time": verdict_direction(t_ch, PAPER_C19["cycle_time_pct"]) if t_ch is not None
             else Verdict.NOT_MEASURED}
    changes = {}
    for key, r in times.items():
        pb, po = r[b.name]["period_s"], r[o.name]["period_s"]
        changes[key] = _pct(po, pb) if pb and po else None
    return {"claim": "operation time per cycle about -9 %, energy per cycle about -13 % (2.4.3)",
            "ours": {"energy_model_pct": e_model, "energy_high_fidelity_pct": energy["design"]["high_fidelity_pct"],
                     "energy_standard_stroke_model_pct": energy["standard"]["model_pct"],
                     "cycle_time_pct": t_ch, "cycle_time_changes_pct": changes},
            "parts": parts, "verdict": _combine(parts.values()),
            "criterion": "energy: the evaluation's energy per cycle (each design's own cycle at the design condition); "
                         "cycle time: the shortest period meeting the speed, torque and frequency constraints, as "
                         f"built, own stroke; each by the direction rule ({VERDICT_RULE})",
            "definition": "cycle time = the shortest stroke period at which the design still meets its joint-speed "
                          "(1.5 rad/s), torque and natural-frequency (f1 >= 5 x 3/T) constraints, by bisection on "
                          "period_s (the task fixes the period at 6 s). As built: the drives sized for the 6 s cycle "
                          "must carry the peak torque; resized: the evaluation re-sizes them (catalogue limit 40 kN m)"}


def run_before_after(settings: BeforeAfterSettings | None = None, *, progress=print) -> dict:
    s = settings or BeforeAfterSettings()
    say = progress or (lambda *a, **k: None)
    t_start = time.perf_counter()
    timings: dict[str, float] = {}
    problem = MixingArmProblem()
    x, src = optimised_x(problem, s.optimised, compare_path=s.compare_path, lhs_samples=300 if s.quick else 2000)
    designs = [sized_design(problem, problem.baseline_x, "baseline", "the shipped reference arm"),
               sized_design(problem, x, "optimised", src)]
    recorded = _recorded_fitness(s.compare_path, x)
    notes = {"load": LOAD_NOTE, "as_built": AS_BUILT_NOTE, "verdict_rule": VERDICT_RULE, "simulation": SIMULATION_NOTE}
    doc = {**header(asdict(s), quick=s.quick), "notes": notes,
           "designs": {d.name: {"source": d.source, "x": dict(zip(problem.var_names, map(float, d.x))),
                                "materials": [t.material.key for t in d.mixing_arm.tubes],
                                "metrics": {k: d.metrics[k] for k in ("mass_kg", "stiffness_n_per_mm",
                                                                      "strength_margin_mpa", "efficiency_pct",
                                                                      "energy_j", "useful_work_j", "fitness",
                                                                      "fitness_raw", "feasible", "min_safety_factor",
                                                                      "f1_hz", "max_joint_speed_rad_per_s", "reach_m",
                                                                      "tip_height_m")},
                                "scores": problem.normalisation.scores(
                                    np.array([[d.metrics[k] for k in OBJECTIVES]]))[0].tolist(),
                                "workspace_band_deg": workspace_band(problem, d)} for d in designs},
           "weights": problem.weights.tolist(), "recorded_fitness": recorded}
    say("before_after: headline ...")
    doc["headline"] = headline(designs)
    band = doc["designs"]["baseline"]["workspace_band_deg"]
    if band["lo_deg"] is None:
        raise RuntimeError("the baseline's tool reaches the pan at no boom angle: no working range for Table 6")
    design_angle = float(problem.evaluator.config.nominal_pose_deg[1])
    angles = np.linspace(band["lo_deg"], band["hi_deg"], s.n_angles + 2)[1:-1]
    if band["lo_deg"] <= design_angle <= band["hi_deg"]:
        angles = np.unique(np.r_[angles, design_angle])
    t0 = time.perf_counter()
    say(f"before_after: Table 6 over {len(s.loads_n)} loads x {len(angles)} boom angles ...")
    doc["table6"] = table6(problem, designs, s.loads_n, angles)
    doc["table6"]["angle_rule"] = (f"{s.n_angles} boom angles evenly inside the baseline's working range "
                                   f"{band['lo_deg']:.2f}-{band['hi_deg']:.2f} deg (where its tool reaches the pan), "
                                   f"edges excluded, and the design condition's {design_angle:g} deg")
    timings["table6"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say("before_after: C6 (FE static stiffness) and C7 (peak stress) ...")
    c6 = c6_prototype(problem, designs, s.fe_check)
    c7 = c7_stress(problem, designs, doc["table6"])
    timings["c6_c7"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    dt, dt_src = simulation_timestep(s)
    say(f"before_after: energy per cycle (4 MuJoCo runs, dt {dt:g} s) ...")
    energy = energy_runs(problem, designs, dt, s.sim_cycles)
    energy["timestep_source"] = dt_src
    standard_model = {d.name: AsBuilt(problem, d).evaluate(300.0, 30.0, joint_range_deg="baseline")["energy_j"]
                      for d in designs}
    energy["standard_stroke_as_built_model_j"] = standard_model
    doc["energy"] = energy
    timings["energy"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    say("before_after: cycle time (bisection on period_s) ...")
    periods = _Periods(problem)
    times = {}
    for mode, stroke in (("as_built", "own"), ("as_built", "baseline"), ("resized", "own")):
        times[f"{mode}/{'standard' if stroke == 'baseline' else stroke}"] = {
            d.name: cycle_time(problem, d, mode=mode, stroke=stroke, periods=periods) for d in designs}
    doc["cycle_time"] = times
    timings["cycle_time"] = time.perf_counter() - t0
    vdoc = validation_energy(s.validation_path, x)
    claims = {}
    for k, r in doc["headline"].items():
        claims[r["claim"]] = {"claim": f"{SHORT[k]} {r['paper_change_pct']:+g} % vs baseline (abstract, 3.1.2)",
                              "ours_pct": r["change_pct"], "paper_pct": r["paper_change_pct"], "verdict": r["verdict"],
                              "criterion": f"the evaluation's {SHORT[k]} at the design condition; {VERDICT_RULE}"}
    claims["C6"] = c6
    claims["C7"] = c7
    claims["C8"] = c8_claim(energy, vdoc)
    claims["C13"] = {"claim": "Table 6 ranges and mean improvements before/after",
                     "rows": {k: {kk: r[kk] for kk in ("before", "after", "mean_improvement_pct", "paper_before",
                                                       "paper_after", "paper_mean_improvement_pct", "verdict")}
                              for k, r in doc["table6"]["rows"].items()},
                     "verdict": doc["table6"]["verdict"],
                     "criterion": "per row, the mean improvement (change of the condition-averaged value, positive = "
                                  f"better) against the paper's by the direction rule ({VERDICT_RULE}); reproduced "
                                  "only if every row is"}
    claims["C19"] = c19_claim(problem, designs, energy, times)
    doc["claims"] = claims
    doc["timings_s"] = {**timings, "total": time.perf_counter() - t_start}
    return doc


def _recorded_fitness(compare_path, x) -> dict | None:
    p = Path(compare_path) if compare_path else None
    if p is None or not p.exists():
        return None
    for r in json.loads(p.read_text()).get("runs", []):
        if "x" in r and np.allclose(r["x"], x, rtol=0, atol=0):
            return {"method": r["method"], "run": r.get("task", {}).get("run"), "fitness": r["fitness"],
                    "objectives": r.get("objectives")}
    return None


__all__ = ["BeforeAfterSettings", "cycle_time", "headline", "period_constraints", "run_before_after",
           "shortest_period", "table6", "verdict_direction"]
