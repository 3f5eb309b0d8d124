"""Working-condition surfaces: fitness over tool load x boom angle (paper 3.1.3, Figures 4-5, C14-C15).

A design is evaluated *as built* at a working condition: its tubes and the drives the
evaluation sized for it over the working envelope (0-500 N, boom 13-36 deg) are kept, and the
mixing cycle is run at the condition (``MixingArmProblem.evaluate(X, condition=...,
rated=...)``: the evaluation's own compiled per-condition graph, not a copy). Re-sizing the
drives for every single condition, so that a lighter load makes a lighter arm, is kept
alongside (``resized``) for comparison; the surfaces are of the machine as built.

Only conditions at which the tool is in the pan are *mixing conditions*; the claims' figures
are read there only (the surface is drawn everywhere, the rest marked).

Working condition ``(L, beta)``:

* **tool load** ``L`` (N) is the *mean mixing resistance* of the condition: the drag on the
  paddles still varies by +-12 % over the stroke (peak ``1.12 L``), opposes the tool's velocity,
  and the 15 kg of concrete (147 N) stays on the paddles at every load; ``L = 300 N`` is the
  design condition. At ``L = 0`` no mixing work is done, so the energy efficiency is 0 %;
* **joint angle** ``beta`` (deg) is the boom angle of the cycle's nominal pose (the stick keeps
  its nominal angle and the tool arm hangs vertical, as in :mod:`mixopt.evaluation.cycle`).

Each condition is checked against the constraints that a condition can break: drive overload
(peak torque above the as-built rated torque), joint speed, safety factor, deflection under the
500 N maximum tool load, the frequency rule, and the workspace: at the nominal pose the tool must
reach the pan (>= 1.8 m from the slew axis, at or below base level). A condition that fails the
workspace test is not a mixing condition at all (the tool is out of the pan); the fitness there
is still computed (the mechanics are defined), and the figures and statistics mark it.

Figure 5 compares points *sampled from the independent engine* - the MuJoCo high-fidelity
tracking simulation of :mod:`mixopt.validation.multibody` (joint friction, rotor
inertia, its own drive-loss model) run at a subset of the grid - with a least-squares response
surface fitted to our model's fitness grid. A sampled point's fitness uses the same weights and
normalisation, with the simulation's energy efficiency (useful work on the concrete over the
simulated electrical input) and our model's mass, stiffness and strength at that condition
(the simulation is rigid; it measures neither).
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..evaluation.envelope import Envelope
from ..fitness.fitness import FEASIBILITY_TOL, OBJECTIVES
from ..harness.contract import Verdict
from ..harness.io import header
from ..problem import MixingArmProblem
from ..validation.cases import CycleCase, DesignCase, nominal_pose, optimised_x, sized_design
from ..validation.multibody import HighFidelityModel, simulate
from .claims import claim, rules
from .response_surface import BASES, ResponseSurface, error_stats, fit_surface

#: The paper's Figure 4 / 5 statements (section 3.1.3) and our reading of them (data/claims.toml)
PAPER_C14: dict[str, Any] = {k: (tuple(v) if isinstance(v, list) else v) for k, v in claim("C14").items()
             if k in ("peak_fitness", "threshold", "threshold_load_n", "band_deg")}
PAPER_C15_ERROR_PCT = claim("C15")["error_pct"]
#: "about 0.9": our peak counts as matching within this distance
PEAK_TOLERANCE = rules("surfaces")["peak_tolerance"]
#: low load for C14's "low load" region (N), and the moderate band read against the paper's
LOW_LOAD_N = rules("surfaces")["low_load_n"]
#: "the peak region": its best point within this fraction of the surface's maximum
PEAK_REGION_FRACTION = rules("surfaces")["peak_region_fraction"]
#: the best joint-angle band: angles whose load-averaged fitness lies in the top 10 % of the profile's span
BAND_FRACTION = rules("surfaces")["band_fraction"]
LOAD_NOTE = ("tool load L = the mean mixing resistance of the condition (N): the drag still varies by +-12 % over "
             "the stroke (peak 1.12 L) and opposes the tool's velocity; the 15 kg of concrete (147 N) stays on the "
             "paddles at every load; L = 300 N is the design condition")
ANGLE_NOTE = ("joint angle = boom angle of the cycle's nominal pose (deg); the stick keeps its nominal angle and the "
              "tool arm hangs vertical; the design condition is 30 deg")
WORKSPACE_NOTE = ("the tool reaches the pan only where, at the nominal pose, it is >= 1.8 m from the slew axis and at "
                  "or below base level: elsewhere the condition is not a mixing condition (tool out of the pan); its "
                  "fitness is computed (the mechanics are defined) but marked")
AS_BUILT_NOTE = ("as built: tubes and the drives the evaluation sized over the working envelope are kept; the cycle "
                 "is run at the condition with the evaluation's own compiled per-condition graph (re-sizing the drives "
                 "for each single condition is the 'resized' reading, kept for comparison)")


# -- a design as built, at any working condition ----------------------------------------------------
class AsBuilt:
    """The evaluation's metrics of a sized design at working conditions, drives fixed as built.

    The compiled per-condition graph of the evaluation (:mod:`mixopt.evaluation.model`) with
    the design's rated torques given: the same model as the design problem, not a copy.
    ``evaluate(load_n, boom_deg)`` returns one condition's objectives, other metrics and
    constraint values (``<= 0`` met, relative as in the evaluation); :meth:`grid` a whole grid
    in one call. ``problem`` (default: the one the design was sized with) supplies the cycle
    constants, e.g. another ``period_s``.
    """

    def __init__(self, problem, design: DesignCase):
        self.problem, self.design = problem, design
        self.rated = design.rated_torque_nm
        self.yield_pa = np.array([t.material.yield_strength_pa for t in design.mixing_arm.tubes])

    def _genes(self, joint_range_deg, problem) -> np.ndarray:
        x = np.asarray(self.design.x, float).copy()
        i = problem.var_names.index("joint_range_deg")
        if joint_range_deg == "baseline":
            x[i] = math.degrees(problem.base.working_range_rad)
        elif joint_range_deg != "own":
            x[i] = float(joint_range_deg)
        return x

    def _rows(self, ev, problem, loads, angles) -> list[dict]:
        cfg, names = problem.evaluator.config, ev.metric_names
        tol = FEASIBILITY_TOL  # the fitness's own: feasible here means feasible there
        n_t = len(self.yield_pa)
        out = []
        for i, (L, b) in enumerate(zip(loads, angles)):
            m = dict(zip(names, ev.metrics[i]))
            g = dict(zip(problem.constraint_names, ev.constraints[i]))
            peak_stress = np.array([m[f"peak_stress_mpa_{t}"] for t in range(n_t)])
            row = {"load_n": float(L), "boom_deg": float(b), "period_s": cfg.period_s,
                   "joint_range_deg": float(ev.X[i, problem.var_names.index("joint_range_deg")]),
                   **{k: float(m[k]) for k in ("mass_kg", "stiffness_n_per_mm", "strength_margin_mpa",
                                               "efficiency_pct", "energy_j", "useful_work_j", "min_safety_factor",
                                               "f1_hz", "deflection_mm", "max_joint_speed_rad_per_s", "reach_m",
                                               "tip_height_m")},
                   "peak_stress_mpa": peak_stress.tolist(),
                   "stress_to_yield": (1e6 * peak_stress / self.yield_pa).tolist(),
                   "peak_torque_nm": [float(m[f"peak_torque_nm_{j}"]) for j in range(len(self.rated))],
                   "rated_torque_nm": self.rated.tolist(),
                   "constraints": {k: float(v) for k, v in g.items()},
                   "scores": problem.normalisation.scores(ev.objectives[i:i + 1])[0].tolist(),
                   "fitness": float(ev.fitness_raw[i]), "feasible": bool(ev.feasible[i])}
            row["workspace_ok"] = bool(g["reach"] <= tol and g["tip_height"] <= tol)
            row["mechanics_ok"] = bool(all(v <= tol for k, v in g.items() if k not in ("reach", "tip_height")))
            bad = {k: v for k, v in g.items() if v > tol}
            row["violated"] = sorted(bad, key=lambda k: bad[k], reverse=True)
            out.append(row)
        return out

    def evaluate(self, load_n: float, boom_deg: float, *, joint_range_deg="own", problem=None) -> dict:
        return self.points([load_n], [boom_deg], joint_range_deg=joint_range_deg, problem=problem)[0]

    def points(self, loads_n, angles_deg, *, joint_range_deg="own", problem=None) -> list[dict]:
        """Conditions ``(loads_n[i], angles_deg[i])``, in one compiled call."""
        pb = problem or self.problem
        loads, angles = np.asarray(loads_n, float).ravel(), np.asarray(angles_deg, float).ravel()
        cond = np.column_stack([loads, np.full(len(loads), pb.evaluator.config.concrete_weight_n), np.radians(angles)])
        X = np.repeat(self._genes(joint_range_deg, pb)[None], len(loads), 0)
        return self._rows(pb.evaluate(X, condition=cond, rated=self.rated), pb, loads, angles)

    def grid(self, loads_n, angles_deg) -> list[list[dict]]:
        """``[load][angle]`` rows of the whole grid."""
        LL, AA = np.meshgrid(np.asarray(loads_n, float), np.asarray(angles_deg, float), indexing="ij")
        rows = self.points(LL.ravel(), AA.ravel())
        return [rows[i * LL.shape[1]:(i + 1) * LL.shape[1]] for i in range(LL.shape[0])]


def workspace_band(problem, design: DesignCase, lo_deg: float = 0.0, hi_deg: float = 180.0,
                   step_deg: float = 0.5) -> dict:
    """The boom angles at which the tool reaches the pan (reach and tip height of the nominal pose),
    scanned at ``step_deg`` and refined by bisection to 1e-6 deg; ``None`` if nowhere."""
    cfg = problem.evaluator.config

    def ok(b):
        t = design.dynamics.forward_kinematics(nominal_pose(problem, math.radians(b)))[:3, 3]
        return math.hypot(t[0], t[1]) >= cfg.required_reach_m and t[2] <= cfg.max_tip_height_m

    grid = np.arange(lo_deg, hi_deg + 1e-9, step_deg)
    flags = [ok(b) for b in grid]
    if not any(flags):
        return {"lo_deg": None, "hi_deg": None, "width_deg": 0.0}
    i0 = flags.index(True)
    i1 = i0
    while i1 + 1 < len(flags) and flags[i1 + 1]:
        i1 += 1

    def edge(a, b):  # ok(a) != ok(b)
        fa = ok(a)
        while abs(b - a) > 1e-6:
            m = 0.5 * (a + b)
            if ok(m) == fa:
                a = m
            else:
                b = m
        return 0.5 * (a + b)

    lo = grid[i0] if i0 == 0 else edge(grid[i0 - 1], grid[i0])
    hi = grid[i1] if i1 == len(grid) - 1 else edge(grid[i1], grid[i1 + 1])
    return {"lo_deg": float(lo), "hi_deg": float(hi), "width_deg": float(hi - lo),
            "contiguous": bool(sum(flags) == i1 - i0 + 1)}


# -- grids ---------------------------------------------------------------------------------------------
GRID_KEYS = ("fitness", "stiffness_n_per_mm", "strength_margin_mpa", "efficiency_pct", "energy_j", "min_safety_factor",
             "f1_hz", "deflection_mm")


def condition_grid(built: AsBuilt, loads, angles) -> dict:
    """Every grid point's metrics as ``(n_load, n_angle)`` lists, plus feasibility flags."""
    loads, angles = [float(v) for v in loads], [float(v) for v in angles]
    out = {k: np.full((len(loads), len(angles)), np.nan) for k in GRID_KEYS}
    flags = {k: np.zeros((len(loads), len(angles)), bool) for k in ("feasible", "workspace_ok", "mechanics_ok")}
    violated: list[list[Any]] = [[None] * len(angles) for _ in loads]
    rows = built.grid(loads, angles)
    for i in range(len(loads)):
        for j in range(len(angles)):
            m = rows[i][j]
            for k in GRID_KEYS:
                out[k][i, j] = m[k]
            for k in flags:
                flags[k][i, j] = m[k]
            violated[i][j] = [v for v in m["violated"] if v not in ("reach", "tip_height")]
    doc: dict[str, Any] = {k: v.tolist() for k, v in out.items()}
    doc.update({k: v.tolist() for k, v in flags.items()})
    doc["mechanics_violations"] = violated
    doc["mass_kg"] = float(built.design.metrics["mass_kg"])
    return doc


def resized_points(problem, x, loads, angles) -> list[dict]:
    """Another reading, for comparison: the same genes with the drives re-sized for every single
    condition (a one-point envelope), so a lighter load makes a lighter machine. One dict per
    ``(load, angle)`` pair, load-major."""
    ev = problem.evaluator
    X = np.asarray(x, float)[None]
    D = problem.space.to_evaluation(X)
    i_r, i_t = problem.constraint_names.index("reach"), problem.constraint_names.index("tip_height")
    out = []
    for L in loads:
        for b in angles:
            point = Envelope((float(L),), (math.radians(float(b)),), ev.config.concrete_weight_n)
            m, g = ev.evaluate(D, envelope=point)
            rec = problem.record(X, m, g)
            out.append({**{k: float(rec.metric(k)[0]) for k in OBJECTIVES}, "fitness": float(rec.fitness_raw[0]),
                        "feasible": bool(rec.feasible[0]),
                        "workspace_ok": bool(g[0, i_r] <= FEASIBILITY_TOL and g[0, i_t] <= FEASIBILITY_TOL)})
    return out


def resized_grid(problem, x, loads, angles) -> dict:
    """:func:`resized_points` as ``(n_load, n_angle)`` lists."""
    pts = resized_points(problem, x, loads, angles)
    shape = (len(loads), len(angles))

    def grid(k):
        return np.array([q[k] for q in pts]).reshape(shape).tolist()

    return {"fitness": grid("fitness"), "feasible": grid("feasible"), "mass_kg": grid("mass_kg"),
            "workspace_ok": grid("workspace_ok")}


# -- the independent engine's samples ----------------------------------------------------------------
def simulated_samples(problem, built: AsBuilt, loads, angles, *, timestep: float, sim_cycles: int = 2) -> list[dict]:
    """MuJoCo high-fidelity tracking runs of the design at every ``(load, angle)`` pair, with the
    fitness recomputed from the simulation's energy efficiency (see the module docstring)."""
    rows = []
    for L in loads:
        for b in angles:
            L, b = float(L), float(b)
            cyc = CycleCase(f"L{L:g}_b{b:g}", f"tool load {L:g} N, boom {b:g} deg", boom_angle_deg=b,
                            mixing_resistance_mean_n=L)
            t0 = time.perf_counter()
            s = simulate(problem, built.design, cyc, effects=HighFidelityModel(), timestep=timestep,
                         sim_cycles=sim_cycles).summary
            m = built.evaluate(L, b)
            obj = np.array([[m["mass_kg"], m["stiffness_n_per_mm"], m["strength_margin_mpa"], s["efficiency_sim_pct"]]])
            F = float(problem.normalisation.scores(obj)[0] @ problem.weights)
            rows.append({"load_n": L, "boom_deg": b, "fitness_sim": F, "fitness_model": m["fitness"],
                         "efficiency_sim_pct": s["efficiency_sim_pct"], "efficiency_model_pct": m["efficiency_pct"],
                         "efficiency_model_fine_grid_pct": s["efficiency_model_pct"],
                         "energy_sim_j": s["energy_sim_j"], "energy_model_j": m["energy_j"],
                         "useful_work_sim_j": s["useful_work_sim_j"],
                         "torque_rmse_pct": s["torque_rmse_pct"]["overall"],
                         "peak_position_error_mm": s["peak_position_error_mm"], "workspace_ok": m["workspace_ok"],
                         "feasible": m["feasible"], "wall_s": time.perf_counter() - t0})
    return rows


# -- C14 / C15 ------------------------------------------------------------------------------------------
def _finite_or_none(v):
    """JSON-safe: NaN (a statistic over no mixing condition) becomes None, recursively."""
    if isinstance(v, float):
        return v if math.isfinite(v) else None
    if isinstance(v, dict):
        return {k: _finite_or_none(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return type(v)(_finite_or_none(x) for x in v)
    return v


def c14_analysis(grid: dict, loads, angles) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # means/maxima over angles with no mixing condition
        return _finite_or_none(_c14_analysis(grid, loads, angles))


def _c14_analysis(grid: dict, loads, angles) -> dict:
    """The paper's Figure 4 statements read on one design's fitness grid (see :data:`PAPER_C14`),
    at its mixing conditions only (tool in the pan): elsewhere the arm is not mixing, and its
    fitness there says nothing about the machine's performance."""
    F_all = np.array(grid["fitness"], float)
    work = np.array(grid["workspace_ok"], bool)
    mech = np.array(grid["mechanics_ok"], bool)
    L, A = np.asarray(loads, float), np.asarray(angles, float)
    thr = PAPER_C14["threshold"]
    if not work.any():
        return {"max_fitness": None, "argmax": None, "mixing_conditions": 0, "parts": {k: False for k in (
            "peak_near_0.9_at_low_load_moderate_angle", "low_load_moderate_angle_is_the_peak_region",
            "below_0.7_above_400N_only", "attenuation_outside_60_120deg")}, "fraction_workspace_ok": 0.0,
            "low_load_moderate_angle": {"max": None, "mean": None}, "above_400n": {"max": None},
            "fraction_below_0.7": None, "fitness_rises_with_load": None, "best_band_deg": None,
            "best_angle_deg": None}
    F = np.where(work, F_all, np.nan)
    i, j = np.unravel_index(int(np.nanargmax(F)), F.shape)
    low = L <= LOW_LOAD_N
    mod = (A >= PAPER_C14["band_deg"][0]) & (A <= PAPER_C14["band_deg"][1])
    region = F[np.ix_(low, mod)]
    high = L > PAPER_C14["threshold_load_n"]
    loaded = L > 0
    profile = np.nanmean(F[loaded], axis=0) if loaded.any() else np.nanmean(F, axis=0)
    span = float(np.nanmax(profile) - np.nanmin(profile))
    in_band = profile >= np.nanmax(profile) - BAND_FRACTION * span
    band = (float(A[in_band].min()), float(A[in_band].max()))
    load_trend = np.nanmean(F, axis=1)
    rel_thr = float(np.nanmax(F)) * thr / PAPER_C14["peak_fitness"]

    def boundary(t):
        """Per angle: the lowest grid load from which the fitness stays below ``t`` (None: never)."""
        out = []
        for jj in range(len(A)):
            below = F[:, jj] < t
            k = len(L)
            while k > 0 and below[k - 1]:
                k -= 1
            out.append(None if k == len(L) else float(L[k]))
        return out

    outside = ~mod
    in_pan = work.any(axis=0)  # grid angles at which the tool reaches the pan
    pan = F[:, in_pan]
    parts = {
        "peak_near_0.9_at_low_load_moderate_angle": bool(region.size and abs(np.nanmax(region)
                                                                                - PAPER_C14["peak_fitness"])
                                                         <= PEAK_TOLERANCE),
        "low_load_moderate_angle_is_the_peak_region": bool(region.size and np.nanmax(region)
                                                           >= PEAK_REGION_FRACTION * np.nanmax(F)),
        "below_0.7_above_400N_only": bool(high.any() and np.all(F[high] < thr) and np.any(F[~high] >= thr)),
        "attenuation_outside_60_120deg": bool(mod.any() and outside.any() and band[0] >= 50.0 and band[1] <= 130.0
                                              and np.nanmean(profile[mod]) > np.nanmean(profile[outside])),
    }
    return {"max_fitness": float(F[i, j]), "argmax": {"load_n": float(L[i]), "boom_deg": float(A[j])},
            "mixing_conditions": int(work.sum()), "max_fitness_all_conditions": float(np.nanmax(F_all)),
            "max_fitness_workspace_ok": float(np.nanmax(np.where(work, F, np.nan))) if work.any() else None,
            "low_load_moderate_angle": {"max": float(np.nanmax(region)) if region.size else None,
                                        "mean": float(np.nanmean(region)) if region.size else None,
                                        "loads_n": [float(v) for v in L[low]],
                                        "angles_deg": [float(v) for v in A[mod]]},
            "above_400n": {"max": float(np.nanmax(F[high])) if high.any() else None,
                           "fraction_below_0.7": float(np.mean(F[high] < thr)) if high.any() else None},
            "fraction_below_0.7": float(np.mean(F < thr)),
            "fitness_by_load": [float(v) for v in load_trend],
            "fitness_rises_with_load": bool(load_trend[-1] > load_trend[0]),
            "angle_profile": [float(v) for v in profile], "best_angle_deg": float(A[int(np.nanargmax(profile))]),
            "best_band_deg": band,
            "boundary_0.7_load_n": boundary(thr), "relative_threshold": rel_thr,
            "boundary_relative_load_n": boundary(rel_thr),
            "fraction_workspace_ok": float(work.mean()), "fraction_mechanics_ok": float(mech.mean()),
            "in_pan": {"angles_deg": [float(v) for v in A[in_pan]],
                       "fitness_by_load": [float(v) for v in np.nanmean(pan, axis=1)] if pan.size else [],
                       "max": float(np.nanmax(pan)) if pan.size else None,
                       "min": float(np.nanmin(pan)) if pan.size else None,
                       "above_400n_max": float(np.nanmax(pan[high])) if pan.size and high.any() else None,
                       "mechanics_ok_by_load": [bool(v) for v in np.asarray(mech[:, in_pan].all(axis=1))] if pan.size else []},
            "parts": parts}


def c14_claim(analysis: dict) -> dict:
    parts = analysis["parts"]
    ok = list(parts.values())
    verdict = Verdict.REPRODUCED if all(ok) else Verdict.PARTLY if any(ok) else Verdict.NOT_REPRODUCED
    return {"claim": "fitness about 0.9 at low load and moderate joint angle; below 0.7 once load > 400 N; attenuation "
                     "outside about 60-120 deg (3.1.3, Fig. 4)",
            "parts": parts, "verdict": verdict,
            "criterion": (f"optimised design, as built, every grid point: (a) the highest fitness at loads <= "
                          f"{LOW_LOAD_N:g} N and angles 60-120 deg within {PEAK_TOLERANCE} of 0.9, and (a') that "
                          f"region the peak of the surface (its best point >= {PEAK_REGION_FRACTION:g} x the "
                          "surface's maximum); (b) every point "
                          "above 400 N below 0.7 and some point at or below 400 N at or above it; (c) the best band "
                          f"(angles whose load-averaged fitness is within the top {100 * BAND_FRACTION:g} % of the "
                          "profile's span) inside 50-130 deg, and the 60-120 deg mean above the mean outside")}


def c15_claim(stats: dict) -> dict:
    s = stats.get("samples_vs_surface") or {}
    mx, mean = s.get("max_rel_pct"), s.get("mean_rel_pct")
    if mx is None:
        verdict = Verdict.NOT_MEASURED
    elif mx <= PAPER_C15_ERROR_PCT:
        verdict = Verdict.REPRODUCED
    elif mean <= PAPER_C15_ERROR_PCT:
        verdict = Verdict.PARTLY
    else:
        verdict = Verdict.NOT_REPRODUCED
    return {"claim": "sampled points vs fitted surface: error within 5 % (3.1.3, Fig. 5)",
            "ours": {"max_rel_pct": mx, "mean_rel_pct": mean, "n": s.get("n")}, "verdict": verdict,
            "criterion": "the optimised design's simulated points (MuJoCo high fidelity) against the response surface "
                         "fitted to our model's grid: reproduced if every point is within 5 % of the surface, partly "
                         "if the mean error is",
            "note": "the paper's experimental samples are replaced by an independent simulation (MuJoCo with joint "
                    "friction, rotor inertia and its own drive losses), not a physical test"}


# -- the study ---------------------------------------------------------------------------------------------
@dataclass
class SurfaceSettings:
    loads_n: tuple = tuple(float(v) for v in range(0, 601, 50))
    angles_deg: tuple = tuple(float(v) for v in range(0, 181, 5))
    sample_loads_n: tuple = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0)
    sample_angles_deg: tuple = (0.0, 30.0, 60.0, 90.0, 120.0, 150.0, 180.0)
    sample_designs: tuple = ("baseline", "optimised")
    timestep_s: float | None = None
    sim_cycles: int = 2
    basis: str = "cubic"
    optimised: object = "auto"
    compare_path: str | None = None
    validation_path: str | None = None
    quick: bool = False
    notes: dict = field(default_factory=dict)

    @classmethod
    def quick_settings(cls, **kw) -> SurfaceSettings:
        base: dict[str, Any] = dict(loads_n=(0.0, 200.0, 400.0, 600.0), angles_deg=(0.0, 20.0, 30.0, 120.0),
                    sample_loads_n=(200.0, 400.0), sample_angles_deg=(30.0, 120.0), sample_designs=("optimised",),
                    timestep_s=0.004, basis="quadratic", quick=True)
        base.update(kw)
        return cls(**base)


def simulation_timestep(settings, default: float = 0.001) -> tuple[float, str]:
    if settings.timestep_s is not None:
        return float(settings.timestep_s), "given"
    p = Path(settings.validation_path) if settings.validation_path else None
    if p is not None and p.exists():
        try:
            dt = json.loads(p.read_text())["timestep_convergence"]["chosen_timestep_s"]
            return float(dt), f"the converged step of {p.name}"
        except (KeyError, ValueError, TypeError):
            pass
    return default, f"default {default:g} s (no validation result)"


def designs_for(problem, settings) -> list[DesignCase]:
    x, src = optimised_x(problem, settings.optimised, compare_path=settings.compare_path,
                         lhs_samples=300 if settings.quick else 2000)
    return [sized_design(problem, problem.baseline_x, "baseline", "the shipped reference arm"),
            sized_design(problem, x, "optimised", src)]


def run_surfaces(settings: SurfaceSettings | None = None, *, progress=print) -> dict:
    s = settings or SurfaceSettings()
    say = progress or (lambda *a, **k: None)
    t_start = time.perf_counter()
    problem = MixingArmProblem()
    designs = designs_for(problem, s)
    dt, dt_src = simulation_timestep(s)
    doc: dict[str, Any] = {**header({k: v for k, v in asdict(s).items() if k != "notes"}, quick=s.quick),
           "notes": {"load": LOAD_NOTE, "angle": ANGLE_NOTE, "workspace": WORKSPACE_NOTE, "as_built": AS_BUILT_NOTE,
                     "sample_fitness": "fitness of a simulated point: AHP weights and normalisation of the evaluation, "
                                       "with the simulation's energy efficiency and our model's mass, stiffness and "
                                       "strength margin at that condition",
                     "timestep": f"{dt:g} s ({dt_src})"},
           "loads_n": list(map(float, s.loads_n)), "angles_deg": list(map(float, s.angles_deg)), "designs": {}}
    timings: dict[str, float] = {}
    for d in designs:
        t0 = time.perf_counter()
        built = AsBuilt(problem, d)
        say(f"surfaces: {d.name}: {len(s.loads_n) * len(s.angles_deg)} conditions ...")
        grid = condition_grid(built, s.loads_n, s.angles_deg)
        rec: dict[str, Any] = {"source": d.source, "x": list(map(float, d.x)), "var_names": list(problem.var_names),
               "design_metrics": {k: d.metrics[k] for k in (*OBJECTIVES, "fitness_raw", "energy_j")},
               "workspace_band_deg": workspace_band(problem, d), "grid": grid,
               "resized": resized_grid(problem, d.x, s.loads_n, s.angles_deg)}
        LL, AA = np.meshgrid(doc["loads_n"], doc["angles_deg"], indexing="ij")
        surf = fit_surface(LL, AA, grid["fitness"], s.basis, (min(s.loads_n), max(s.loads_n)),
                           (min(s.angles_deg), max(s.angles_deg)))
        rec["surface"] = surf.as_dict()
        rec["stats"] = {"fit_vs_grid": error_stats(grid["fitness"], surf(LL, AA))}
        rec["c14"] = c14_analysis(grid, s.loads_n, s.angles_deg)
        timings[f"{d.name}_grid"] = time.perf_counter() - t0
        if d.name in s.sample_designs:
            t0 = time.perf_counter()
            say(f"surfaces: {d.name}: {len(s.sample_loads_n) * len(s.sample_angles_deg)} MuJoCo runs (dt {dt:g} s) ...")
            rows = simulated_samples(problem, built, s.sample_loads_n, s.sample_angles_deg, timestep=dt,
                                     sim_cycles=s.sim_cycles)
            rec["samples"] = rows
            Ls, As = [r["load_n"] for r in rows], [r["boom_deg"] for r in rows]
            Fs, Fm = [r["fitness_sim"] for r in rows], [r["fitness_model"] for r in rows]
            pred = surf(Ls, As)
            rec["stats"]["samples_vs_surface"] = error_stats(Fs, pred)
            rec["stats"]["samples_vs_model"] = error_stats(Fs, Fm)
            rec["stats"]["model_points_vs_surface"] = error_stats(Fm, pred)
            wk = [r["workspace_ok"] for r in rows]
            if any(wk):
                rec["stats"]["samples_vs_surface_workspace_ok"] = error_stats(np.array(Fs)[wk], pred[wk])
            timings[f"{d.name}_samples"] = time.perf_counter() - t0
        doc["designs"][d.name] = rec
    opt = doc["designs"]["optimised"]
    doc["claims"] = {"C14": {**c14_claim(opt["c14"]), "ours": _c14_ours(opt["c14"]),
                             "baseline": _c14_ours(doc["designs"]["baseline"]["c14"])},
                     "C15": c15_claim(opt.get("stats", {}))}
    doc["timings_s"] = {**timings, "total": time.perf_counter() - t_start}
    return doc


def _c14_ours(a: dict) -> dict:
    return {"max_fitness": a["max_fitness"], "argmax": a["argmax"],
            "low_load_moderate_angle_max": a["low_load_moderate_angle"]["max"],
            "above_400n_max": a["above_400n"]["max"], "fraction_below_0.7": a["fraction_below_0.7"],
            "fitness_rises_with_load": a["fitness_rises_with_load"], "best_band_deg": a["best_band_deg"],
            "best_angle_deg": a["best_angle_deg"], "fraction_workspace_ok": a["fraction_workspace_ok"]}


# -- outputs ---------------------------------------------------------------------------------------------------


__all__ = ["AsBuilt", "BASES", "ResponseSurface", "SurfaceSettings", "c14_analysis", "condition_grid", "error_stats",
           "fit_surface", "resized_grid", "resized_points", "run_surfaces", "simulated_samples", "workspace_band"]
