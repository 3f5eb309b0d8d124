"""The certified sizing front: the geometric program's minimum tube mass per stiffness target for
every material assignment, their envelope, its mass and hypervolume bounds, and the study that sets
NSGA-II and the GA against it on the same sub-problem (:mod:`.sizing_gp`)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from ..optimisers import run
from ..optimisers.nsga2 import hypervolume
from ..problem import MixingArmProblem
from .sizing_gp import SizingGP, SizingProblem, SizingSpec, build_spec

#: the sweep's last target sits this far (relative) below an assignment's maximum stiffness,
#: where the minimum-mass GP is still solidly feasible
STIFFEST_MARGIN = 1e-5


def gp_fronts(spec: SizingSpec, targets: np.ndarray, *, gp: SizingGP | None = None, assignments=None) -> dict:
    """For each material assignment: the lightest design (no stiffness constraint), the
    stiffest, and the minimum mass at each target in ``targets`` (N/mm) that it can reach.

    Returns ``{"targets": [...], "assignments": [{materials, keys, lightest, stiffest, mass:
    [kg or None per target], designs: [...], nodes_k, nodes_m}, ...]}``. A target below an
    assignment's lightest design's stiffness has that design's mass (the constraint is
    inactive there); ``nodes_k`` / ``nodes_m`` are the assignment's solved points (lightest,
    the targets it can reach, and its stiffest point), for :func:`mass_bounds`.
    """
    gp = gp or SizingGP(spec)
    out = []
    for mats in assignments or spec.assignments:
        lightest, stiffest = gp.mass(mats, None), gp.max_stiffness(mats)
        row = {"materials": list(mats), "keys": [spec.materials[m] for m in mats], "lightest": lightest,
               "stiffest": stiffest, "mass": [], "designs": [], "nodes_k": [], "nodes_m": []}
        if lightest is not None and stiffest is not None:
            k_l, k_s = lightest["stiffness_n_per_mm"], stiffest["stiffness_n_per_mm"] * (1 - STIFFEST_MARGIN)
            row["nodes_k"].append(k_l)
            row["nodes_m"].append(lightest["tube_mass_kg"])
        for k in targets:
            r = None
            if lightest is not None and stiffest is not None:
                if k <= k_l:
                    r = lightest
                elif k <= k_s:
                    r = gp.mass(mats, float(k))
                    if r is not None:
                        row["nodes_k"].append(float(k))
                        row["nodes_m"].append(r["tube_mass_kg"])
            row["mass"].append(None if r is None else r["tube_mass_kg"])
            row["designs"].append(None if r is None else {k2: r[k2] for k2 in ("D_mm", "t_mm", "stiffness_n_per_mm")})
        if lightest is not None and stiffest is not None:
            # the last node as close to the stiffest design as the solver manages (the feasible
            # set shrinks to a point there); beyond it mass_bounds uses the stiffest design
            for margin in (STIFFEST_MARGIN, 1e-4, 1e-3):
                k_top = stiffest["stiffness_n_per_mm"] * (1 - margin)
                if k_top <= row["nodes_k"][-1]:
                    break
                r = gp.mass(mats, k_top)
                if r is not None:
                    row["nodes_k"].append(k_top)
                    row["nodes_m"].append(r["tube_mass_kg"])
                    break
        out.append(row)
    return {"targets": [float(k) for k in targets], "assignments": out}


def envelope(fronts: dict) -> dict:
    """The certified front on the sweep's targets: min mass per target and its assignment."""
    T = np.array(fronts["targets"])
    M = np.array([[np.inf if v is None else v for v in a["mass"]] for a in fronts["assignments"]])
    best = np.argmin(M, axis=0)
    mass = M[best, np.arange(len(T))]
    ok = np.isfinite(mass)
    env = {"targets": T[ok].tolist(), "mass": mass[ok].tolist(),
           "assignment": [fronts["assignments"][i]["keys"] for i in best[ok]],
           "assignment_index": [int(i) for i in best[ok]],
           "designs": [fronts["assignments"][i]["designs"][j] for i, j in zip(best[ok], np.flatnonzero(ok))]}
    # the top of the front: the stiffest design of all (the sweep's last targets can fail there)
    tops = [(a["stiffest"]["stiffness_n_per_mm"], a["stiffest"]["tube_mass_kg"], i)
            for i, a in enumerate(fronts["assignments"]) if a.get("stiffest")]
    if tops:
        k, m, i = max(tops)
        if not env["targets"] or k > env["targets"][-1]:
            env["targets"].append(k)
            env["mass"].append(m)
            env["assignment"].append(fronts["assignments"][i]["keys"])
            env["assignment_index"].append(i)
            st = fronts["assignments"][i]["stiffest"]
            env["designs"].append({k2: st[k2] for k2 in ("D_mm", "t_mm", "stiffness_n_per_mm")})
    return env


def _bounds_of(a: dict, k):
    st = a.get("stiffest") or {}
    return mass_bounds(a["nodes_k"], a["nodes_m"], k, st.get("stiffness_n_per_mm"), st.get("tube_mass_kg"))


def mass_bounds(nodes_k, nodes_m, k, k_stiffest=None, m_stiffest=None) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of one assignment's minimum mass at stiffnesses ``k`` from its
    solved nodes, by two properties of the GP's value function ``m(k)``:

    * it is non-decreasing in the target, and
    * ``log m`` is convex in ``log k`` (the optimal value of a convex problem is convex in the
      right-hand side ``u = log(1/k - C_fixed)`` and non-increasing in it, and ``u`` is concave
      in ``log k``).

    So between two nodes the log-log chord bounds it from above, and the neighbouring chords
    extended (and the left node's value) bound it from below. Before the first node (the
    lightest design) both equal the lightest mass; between the last node and the stiffest
    design (``k_stiffest``, ``m_stiffest``: a feasible design, so an upper bound) the bounds
    are the last node's mass and ``m_stiffest``; beyond, infinite (unreachable).
    """
    K, Mv = np.log(np.asarray(nodes_k, float)), np.log(np.asarray(nodes_m, float))
    x = np.log(np.atleast_1d(np.asarray(k, float)))
    lo, hi = np.full(x.shape, np.inf), np.full(x.shape, np.inf)
    if len(K) == 0:
        return lo, hi
    n = len(K)
    before = x <= K[0]
    lo[before], hi[before] = Mv[0], Mv[0]
    inside = (x > K[0]) & (x <= K[-1] * (1 + 1e-15))
    j = np.clip(np.searchsorted(K, x[inside]) - 1, 0, n - 2) if n > 1 else np.zeros(int(inside.sum()), int)
    if n > 1:
        xi = x[inside]
        slope = (Mv[j + 1] - Mv[j]) / np.maximum(K[j + 1] - K[j], 1e-300)
        hi[inside] = Mv[j] + slope * (xi - K[j])
        low = Mv[j].copy()
        left = j >= 1
        sl = (Mv[j[left]] - Mv[j[left] - 1]) / np.maximum(K[j[left]] - K[j[left] - 1], 1e-300)
        low[left] = np.maximum(low[left], Mv[j[left]] + sl * (xi[left] - K[j[left]]))
        right = j + 2 <= n - 1
        jr = j[right]
        sr = (Mv[jr + 2] - Mv[jr + 1]) / np.maximum(K[jr + 2] - K[jr + 1], 1e-300)
        low[right] = np.maximum(low[right], Mv[jr + 1] + sr * (xi[right] - K[jr + 1]))
        lo[inside] = np.minimum(low, hi[inside])
    else:
        lo[inside], hi[inside] = Mv[0], Mv[0]
    if k_stiffest is not None and m_stiffest is not None:
        tail = (x > K[-1] * (1 + 1e-15)) & (x <= np.log(k_stiffest) + 1e-12)
        lo[tail], hi[tail] = Mv[-1], max(np.log(m_stiffest), Mv[-1])
    return np.exp(lo), np.exp(hi)


def envelope_bounds(fronts: dict, k) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper bounds of the certified front's mass at stiffnesses ``k`` (all assignments)."""
    k = np.atleast_1d(np.asarray(k, float))
    lo, hi = np.full(k.shape, np.inf), np.full(k.shape, np.inf)
    for a in fronts["assignments"]:
        lo_a, hi_a = _bounds_of(a, k)
        lo, hi = np.minimum(lo, lo_a), np.minimum(hi, hi_a)
    return lo, hi


def envelope_mass(spec: SizingSpec, gp: SizingGP, fronts: dict, k: float) -> tuple[float, list]:
    """The exact minimum tube mass at stiffness ``k`` over all assignments, and its assignment.

    Assignments are solved in the order of their lower bound (:func:`mass_bounds`) until the
    next lower bound is above the best mass found: certified, with few GP solves.
    """
    cands = []
    for a in fronts["assignments"]:
        if not a["nodes_k"]:
            continue
        k_s = a["stiffest"]["stiffness_n_per_mm"]
        lo, _ = _bounds_of(a, [min(k, k_s)])
        if np.isfinite(lo[0]) and k <= k_s * (1 + 1e-6):  # 1e-6: the GP's own tolerance
            cands.append((float(lo[0]), a["materials"], a))
    cands.sort(key=lambda c: c[0])
    best = np.inf
    where: Any = None
    for lo, mats, a in cands:
        if lo > best * (1 + 1e-9):
            break
        r = gp.mass(mats, k) if k <= a["stiffest"]["stiffness_n_per_mm"] else None
        # where the solver fails (within ~1e-4 of an assignment's maximum stiffness, where the
        # feasible set shrinks to a point) the stiffest design's mass: an upper bound of the
        # optimum, so the gap measured against it can only be too small
        m = r["tube_mass_kg"] if r is not None else a["stiffest"]["tube_mass_kg"]
        if m < best:
            best, where = m, mats
    return float(best), where


def hypervolume_2d(mass, stiff, ref_mass: float, ref_stiff: float) -> float:
    """Hypervolume (kg x N/mm) of points (minimise mass, maximise stiffness) dominated up to the reference."""
    pts = np.column_stack([np.asarray(mass, float), -np.asarray(stiff, float)])
    pts = pts[(pts[:, 0] < ref_mass) & (pts[:, 1] < -ref_stiff)]
    if len(pts) == 0:
        return 0.0

    return hypervolume(pts, [ref_mass, -ref_stiff])


def envelope_hypervolume(fronts: dict, ref_mass: float, ref_stiff: float, n: int = 20_000) -> tuple[float, float]:
    """Lower and upper bounds of the hypervolume of the continuous certified front:
    ``int (ref_mass - m(k))^+ dk`` from ``ref_stiff`` to the stiffest design, with ``m``
    between the bounds of :func:`envelope_bounds` (a monotone integrand: the Riemann sums on
    ``n`` points with the bounds at the interval ends bracket it)."""
    k_max = max(a["stiffest"]["stiffness_n_per_mm"] for a in fronts["assignments"] if a["nodes_k"])
    k = np.linspace(ref_stiff, k_max, n + 1)
    lo_m, hi_m = envelope_bounds(fronts, k)
    dk = np.diff(k)
    # m is non-decreasing: on [k_i, k_i+1] m >= lo(k_i) and m <= hi(k_i+1)
    hv_hi = float(np.sum(np.maximum(ref_mass - lo_m[:-1], 0) * dk))
    hv_lo = float(np.sum(np.maximum(ref_mass - np.where(np.isfinite(hi_m[1:]), hi_m[1:], ref_mass), 0) * dk))
    return hv_lo, hv_hi


# -- the study: certified front against NSGA-II and the GA -----------------------------------------
STUDY_DEFAULTS = dict(n_targets=120, budget=15_000, nsga2_seeds=5, ga_seeds=5,
                      ga_target_fractions=(0.25, 0.5, 0.75, 0.9), seed=2024, materials=None)


def _summ(v) -> dict:
    v = np.asarray([x for x in v if x is not None and np.isfinite(x)], float)
    if len(v) == 0:
        return {"n": 0}
    return {"n": int(len(v)), "median": float(np.median(v)), "mean": float(v.mean()), "min": float(v.min()),
            "max": float(v.max())}


def full_model_check(spec: SizingSpec, designs: list[dict], problem=None) -> list[dict]:
    """The sub-problem's designs evaluated with the full evaluation model (baseline lengths and
    joint range, the design's sections and materials): where the two models part."""
    problem = problem or MixingArmProblem()
    base = problem.baseline_x
    X = []
    for d in designs:
        x = base.copy()
        for s in range(spec.n_seg):
            x[3 * s + 1], x[3 * s + 2] = d["D_mm"][s], d["t_mm"][s]
            x[3 * spec.n_seg + 1 + s] = d["materials"][s]
        X.append(np.clip(x, problem.xl, problem.xu))
    ev = problem.evaluate(np.array(X))
    out = []
    for i, d in enumerate(designs):
        out.append({"materials": [spec.materials[m] for m in d["materials"]],
                    "sub_tube_mass_kg": d["tube_mass_kg"], "full_segment_tube_mass_kg": float(
                        ev.metric("tube_mass_kg")[i] - problem.base.turret.mass_kg),
                    "sub_stiffness_n_per_mm": d["stiffness_n_per_mm"],
                    "full_stiffness_n_per_mm": float(ev.metric("stiffness_n_per_mm")[i]),
                    "full_mass_kg": float(ev.metric("mass_kg")[i]), "full_feasible": bool(ev.feasible[i]),
                    "full_fitness": float(ev.fitness[i])})
    return out


def run_study(spec: SizingSpec | None = None, *, problem: MixingArmProblem | None = None, progress=None,
              **settings) -> dict:
    """The certified GP front and the NSGA-II / GA runs on the same sub-problem, with their gaps.

    ``settings``: :data:`STUDY_DEFAULTS`. ``materials``: None (default) for the mixed problem
    (the optimisers choose every segment's material too; the certified front is the envelope
    of every assignment's front), or one assignment (a catalogue index per segment) fixed for
    everything (a purely continuous problem, two genes per segment). ``problem``: the full problem the
    sub-problem comes from (default: the reference :class:`MixingArmProblem`); its designs
    are checked against it.
    """

    st = {**STUDY_DEFAULTS, **settings}
    unknown = set(st) - set(STUDY_DEFAULTS)
    if unknown:
        raise TypeError(f"unknown settings {sorted(unknown)}")
    say = progress or (lambda msg: None)
    spec = spec or build_spec(problem)
    gp = SizingGP(spec)
    t0 = time.perf_counter()
    fixed = None if st["materials"] is None else tuple(int(m) for m in st["materials"])
    assigns = [fixed] if fixed else spec.assignments
    ext = [(gp.mass(a, None), gp.max_stiffness(a)) for a in assigns]
    k_lo = min(lt["stiffness_n_per_mm"] for lt, _ in ext if lt)
    k_hi = max(sf["stiffness_n_per_mm"] for _, sf in ext if sf) * (1 - STIFFEST_MARGIN)
    targets = np.geomspace(k_lo, k_hi, st["n_targets"])
    fronts = gp_fronts(spec, targets, gp=gp, assignments=assigns)
    env = envelope(fronts)
    t_front = time.perf_counter() - t0
    n_solves = len(assigns) * (2 + st["n_targets"])
    say(f"GP fronts: {len(assigns)} assignments x {st['n_targets']} targets in {t_front:.1f} s")
    ref_m, ref_k = 1.1 * max(env["mass"]), 0.9 * min(env["targets"])
    hv_lo, hv_hi = envelope_hypervolume(fronts, ref_m, ref_k)

    # NSGA-II: the bi-objective sub-problem, materials free
    nsga = []
    prob_bi = SizingProblem(spec, materials=fixed, hv_reference=[ref_m, -ref_k])
    for i in range(st["nsga2_seeds"]):
        seed = st["seed"] + i
        rec = run(prob_bi, "nsga2", budget=st["budget"], rng=seed)
        F = np.array(rec.extra["front_objectives"], float).reshape(-1, 2)
        Xf = np.array(rec.extra["front_X"], float).reshape(-1, prob_bi.n_var)
        gaps = []
        for (m, k) in F:
            mstar, _ = envelope_mass(spec, gp, fronts, float(k))
            gaps.append(100 * (m - mstar) / mstar)
        hv = hypervolume_2d(F[:, 0], F[:, 1], ref_m, ref_k) if len(F) else 0.0
        nsga.append({"seed": seed, "front_size": int(len(F)), "front_objectives": F.tolist(), "front_X": Xf.tolist(),
                     "mass_gap_pct": gaps, "gap": _summ(gaps), "hypervolume": hv,
                     "hv_ratio": [hv / hv_hi, hv / hv_lo], "nfev": rec.nfev, "wall_time_s": rec.wall_time_s})
        say(f"NSGA-II seed {seed}: front {len(F)}, median gap {np.median(gaps) if gaps else float('nan'):.3g} %, "
            f"HV ratio {hv / hv_lo:.4f}")

    # the GA: one run per (target, seed), single objective (mass) with the target as a constraint
    ga = []
    ga_targets = [f * max(env["targets"]) for f in st["ga_target_fractions"]]
    for j, k in enumerate(ga_targets):
        mstar, where = envelope_mass(spec, gp, fronts, k)
        opt = gp.mass(where, k)
        prob_k = SizingProblem(spec, materials=fixed, target_n_per_mm=k)
        runs = []
        for i in range(st["ga_seeds"]):
            seed = st["seed"] + 100 * (j + 1) + i
            rec = run(prob_k, "ga", budget=st["budget"], rng=seed)
            m = rec.objectives["tube_mass_kg"]
            runs.append({"seed": seed, "feasible": rec.feasible, "tube_mass_kg": m,
                         "stiffness_n_per_mm": rec.objectives["stiffness_n_per_mm"],
                         "materials": [spec.materials[int(round(v))]
                                       for v in (rec.x[2 * spec.n_seg:] if fixed is None else fixed)],
                         "x": rec.x,
                         "mass_gap_pct": 100 * (m - mstar) / mstar if rec.feasible else None, "nfev": rec.nfev,
                         "wall_time_s": rec.wall_time_s})
        # NSGA-II at the same target: the lightest front design that meets it
        nsga_at = []
        for r in nsga:
            F = np.array(r["front_objectives"], float).reshape(-1, 2)
            ok = F[:, 1] >= k
            nsga_at.append(100 * (F[ok, 0].min() - mstar) / mstar if ok.any() else None)
        ga.append({"target_n_per_mm": k, "gp_mass_kg": mstar, "gp_design": opt,
                   "gp_materials": [spec.materials[m] for m in where], "runs": runs,
                   "ga_gap": _summ([r["mass_gap_pct"] for r in runs]),
                   "ga_feasible": int(sum(r["feasible"] for r in runs)),
                   "nsga2_gap_at_target": nsga_at, "nsga2_gap": _summ(nsga_at)})
        say(f"GA at {k:.0f} N/mm: GP {mstar:.3f} kg; GA gaps {[r['mass_gap_pct'] for r in runs]}")

    # where the sub-problem parts from the full model: the certified designs at the GA targets
    check = full_model_check(spec, [g["gp_design"] for g in ga if g["gp_design"]], problem)
    all_gaps = [v for r in nsga for v in r["mass_gap_pct"]]
    return {"settings": {**st, "ga_target_fractions": list(st["ga_target_fractions"]),
                         "materials": None if fixed is None else list(fixed), "assignments": len(assigns)},
            "spec": spec.to_json(),
            "front": {"targets": targets.tolist(), "k_range": [k_lo, k_hi], "n_gp_solves": n_solves,
                      "wall_time_s": t_front, "assignments": fronts["assignments"],
                      "extremes": [{"materials": list(a), "lightest": e[0], "stiffest": e[1]}
                                   for a, e in zip(assigns, ext)]},
            "gp_solver": {"solves": gp.n_solves, "optimal_inaccurate": gp.n_inaccurate,
                          "failed_numpy_verification": gp.n_unverified, "solver": gp.solver},
            "envelope": env, "hv_reference": [ref_m, ref_k], "hv_envelope": [hv_lo, hv_hi],
            "nsga2": {"runs": nsga, "gap_all_points": _summ(all_gaps),
                      "within_pct": {str(p): float(np.mean(np.array(all_gaps) <= p)) if all_gaps else None
                                     for p in (0.1, 1, 5)},
                      "hv_ratio": _summ([r["hv_ratio"][1] for r in nsga])},
            "ga": ga, "full_model_check": check, "wall_time_s": time.perf_counter() - t0}


__all__ = ["STUDY_DEFAULTS", "envelope", "envelope_bounds", "envelope_hypervolume", "envelope_mass", "full_model_check",
           "gp_fronts", "hypervolume_2d", "mass_bounds", "run_study"]
