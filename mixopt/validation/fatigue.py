"""Fatigue of the tube roots.

Normal stress at 16 points round each tube root (axial + bending, from the rigid-body root
wrenches over the cycle), rainflow counted (ASTM E1049, ``rainflow`` package; the periodic
history is closed at its peak so all cycles are full), S-N curves per material and detail
(:data:`SN_CURVES`), Palmgren-Miner damage per year of the stated duty.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from .cases import CycleTrajectory, DesignCase, resolve_cycle, tool_force, tool_velocity
from .loads import internal_wrenches, root_von_mises, tube_sections


@dataclass(frozen=True)
class SNCurve:
    """Stress-range S-N curve: ``N = N_ref (S_ref / S)^m1`` down to ``knee_cycles``, slope ``m2``
    beyond it, and no damage below the range at ``cutoff_cycles`` (``None``: no limit).

    ``mean_stress``: ``"none"`` (welded details: residual stresses at yield make the mean
    irrelevant, EN 1993-1-9) or ``"goodman"`` (parent material, R = -1 data: the range is raised
    by ``1 / (1 - mean / UTS)`` for tensile means).
    """

    name: str
    source: str
    reference_range_mpa: float
    reference_cycles: float
    m1: float
    knee_cycles: float | None = None
    m2: float | None = None
    cutoff_cycles: float | None = None
    mean_stress: str = "none"
    uts_mpa: float | None = None
    gamma_mf: float = 1.0

    def range_at(self, N: float) -> float:
        """Design range (MPa) at ``N`` cycles (partial factor included)."""
        S = self.reference_range_mpa * (self.reference_cycles / N) ** (1 / self.m1)
        if self.knee_cycles is not None and N > self.knee_cycles and self.m2 is not None:
            S = self.range_at(self.knee_cycles) * self.gamma_mf * (self.knee_cycles / N) ** (1 / self.m2)
        return S / self.gamma_mf

    @property
    def endurance_range_mpa(self) -> float | None:
        """The constant-amplitude limit: the range at the knee (or at the cutoff if no knee)."""
        N = self.knee_cycles or self.cutoff_cycles
        return None if N is None else self.range_at(N)

    def cycles_to_failure(self, range_mpa, mean_mpa=0.0) -> np.ndarray:
        S = np.asarray(range_mpa, float) * self.gamma_mf
        if self.mean_stress == "goodman":
            S = S / (1 - np.clip(np.asarray(mean_mpa, float), 0, None) / self.uts_mpa)
        ref = self.reference_range_mpa
        N = self.reference_cycles * (ref / np.maximum(S, 1e-300)) ** self.m1
        if self.knee_cycles is not None and self.m2 is not None:
            S_knee = ref * (self.reference_cycles / self.knee_cycles) ** (1 / self.m1)
            N = np.where(S < S_knee, self.knee_cycles * (S_knee / np.maximum(S, 1e-300)) ** self.m2, N)
        if self.cutoff_cycles is not None:
            S_cut = self.range_at(self.cutoff_cycles) * self.gamma_mf
            N = np.where(S < S_cut, np.inf, N)
        return N

    def damage(self, cycles) -> float:
        """Miner damage of rainflow ``cycles`` (range MPa, mean MPa, count)."""
        if not cycles:
            return 0.0
        r, m, c = (np.array(v, float) for v in zip(*cycles))
        return float(np.sum(c / self.cycles_to_failure(r, m)))


def _ec3(category_mpa: float, note: str, gamma_mf: float = 1.15) -> SNCurve:
    return SNCurve(f"EN 1993-1-9 detail {category_mpa:g}", "EN 1993-1-9:2005 fig. 7.1, " + note, category_mpa, 2e6, 3.0,
                   5e6, 5.0, 1e8, "none", None, gamma_mf)


def _basquin_parent(name, uts, endurance_amp, endurance_cycles, cutoff, source) -> SNCurve:
    """Basquin line through (1e3 cycles, 0.9 UTS) and (N_e, S_e), amplitudes of R = -1 tests, as ranges."""
    m = math.log10(endurance_cycles / 1e3) / math.log10(0.9 * uts / endurance_amp)
    return SNCurve(name, source, 2 * endurance_amp, endurance_cycles, m, None, None, cutoff, "goodman", uts, 1.0)


#: S-N curves per material key: the weld (or joint) detail at the tube root and the parent material.
SN_CURVES = {
    "Q345": {"detail": _ec3(71.0, "circular hollow section butt-welded to the joint flange (Table 8.6)"),
             "parent": _basquin_parent("Q345 parent (UTS 470 MPa)", 470.0, 0.5 * 470.0, 1e6, 1e6,
                                       "endurance 0.5 UTS at 1e6 cycles (Shigley); UTS 470 MPa, the GB/T 1591 "
                                       "minimum")},
    "40Cr": {"detail": _ec3(71.0, "as Q345: EN 1993-1-9 detail categories do not depend on the steel grade"),
             "parent": _basquin_parent("40Cr parent (UTS 980 MPa)", 980.0, 0.5 * 980.0, 1e6, 1e6,
                                       "endurance 0.5 UTS at 1e6 cycles (Shigley); UTS 980 MPa quenched and "
                                       "tempered, GB/T 3077")},
    "Al6061": {"detail": SNCurve("EN 1999-1-3 detail 25-3.4", "EN 1999-1-3 structure (m1 = 3.4, m2 = m1 + 2 beyond "
                                 "5e6, cut-off at 1e8); 25 MPa: a representative butt-welded detail in 6061-T6 (the "
                                 "exact category depends on the weld, which the design model does not define)",
                                 25.0, 2e6, 3.4, 5e6, 5.4, 1e8, "none", None, 1.15),
               "parent": _basquin_parent("6061-T6 parent (UTS 310 MPa)", 310.0, 96.5, 5e8, None,
                                         "96.5 MPa at 5e8 cycles (R. R. Moore, ASM handbook); no true endurance "
                                         "limit: the Basquin line continues")},
    "CFRP": {"detail": SNCurve("CFRP bonded root joint", "carbon/epoxy: Basquin slope m = 14 (about 7 % of strength "
                               "per decade, Harris, Fatigue in Composites, 2003), no endurance limit; strength 811 MPa "
                               "(Table 1) knocked down to 50 % for the bonded metal end fitting: a 811 MPa range at "
                               "one cycle", 811.0, 1.0, 14.0),
             "parent": SNCurve("CFRP laminate", "as the joint, without the knock-down (a 2 x 811 MPa range at one "
                               "cycle)", 2 * 811.0, 1.0, 14.0)},
}


@dataclass(frozen=True)
class Duty:
    """Operating duty for damage per year: hours per day, days per year, at the cycle period."""

    hours_per_day: float = 8.0
    days_per_year: float = 250.0
    design_life_years: float = 20.0

    def cycles_per_year(self, period_s: float) -> float:
        return self.hours_per_day * 3600 * self.days_per_year / period_s


def rainflow_periodic(series) -> list[tuple[float, float, float]]:
    """Rainflow cycles ``(range, mean, count)`` of one period of a periodic history (ASTM E1049).

    The history is rotated to start at its largest value and closed by repeating it, so that
    the residue is empty and every cycle (half cycles pair up) belongs to the period."""
    import rainflow  # lazy: an optional (test-extra) dependency, needed only here

    x = np.asarray(series, float)
    i = int(np.argmax(x))
    closed = np.concatenate([x[i:], x[:i], x[i:i + 1]])
    return [(r, m, c) for r, m, c, *_ in rainflow.extract_cycles(closed)]


def fibre_stresses(f_root: np.ndarray, m_root: np.ndarray, axis: np.ndarray, sec: dict, points: int = 16) -> np.ndarray:
    """Normal stress (Pa) at ``points`` outer-fibre points round a tube root, ``(points, N)``.

    For the wrench ``(f, m)`` the inboard part exerts on the tube at the root (base frame) and
    the tube axis ``e``: ``sigma = -f.e / A - (e x m) . rho / I`` at ``rho = r_o u``, u round
    the section (tension positive)."""
    e = axis / np.linalg.norm(axis, axis=0, keepdims=True)  # (3, N)
    a = np.cross(e.T, [0.0, 0.0, 1.0]).T
    alt = np.cross(e.T, [1.0, 0.0, 0.0]).T
    a = np.where(np.linalg.norm(a, axis=0) > 1e-6, a, alt)
    a /= np.linalg.norm(a, axis=0, keepdims=True)
    b = np.cross(e.T, a.T).T
    axial = -(f_root * e).sum(0) / sec["A"]
    exm = np.cross(e.T, m_root.T).T
    th = np.linspace(0, 2 * np.pi, points, endpoint=False)
    out = np.empty((points, e.shape[1]))
    for k, t in enumerate(th):
        rho = sec["ro"] * (math.cos(t) * a + math.sin(t) * b)
        out[k] = axial - (exm * rho).sum(0) / sec["I"]
    return out


def root_stress_histories(problem, design: DesignCase, cycle, samples: int) -> dict:
    """Normal stress at the root fibres of every tube over one period ``(n_tubes, points, samples)``,
    and the von Mises history ``(n_tubes, samples)``."""
    cond = resolve_cycle(problem, design, cycle)
    t = np.arange(samples) * cond.period_s / samples
    q, qd, qdd, shape = CycleTrajectory.from_cycle(problem, cond).at(t)
    f = tool_force(cond, tool_velocity(design.dynamics, q, qd), shape)
    w = internal_wrenches(design.arm, q, qd, qdd, f)
    secs = tube_sections(design.mixing_arm)
    o = w["origins"]
    fibres = np.array([fibre_stresses(w["f_root"][:, :, i].T, w["m_root"][:, :, i].T,
                                      (o[:, :, i + 1] - o[:, :, i]).T, sec) for i, sec in enumerate(secs)])
    return {"t": t, "fibres": fibres, "von_mises": root_von_mises(design.mixing_arm, w), "period_s": cond.period_s}


def fatigue_assessment(problem, design: DesignCase, cycle, *, samples: int = 256, duty: Duty = Duty()) -> dict:
    h = root_stress_histories(problem, design, cycle, samples)
    n_year = duty.cycles_per_year(h["period_s"])
    tubes = []
    for i, t in enumerate(design.mixing_arm.tubes):
        curves = SN_CURVES[t.material.key]
        best: dict[str, Any] = {"damage_per_cycle": -1.0}
        for p, sig in enumerate(h["fibres"][i] / 1e6):
            cyc = rainflow_periodic(sig)
            dmg = {k: c.damage(cyc) for k, c in curves.items()}
            gov = max(dmg.values())
            rng = max((c[0] for c in cyc), default=0.0)
            if gov > best["damage_per_cycle"] or (gov == best["damage_per_cycle"]
                                                  and rng > best.get("max_range_mpa", -1)):
                best = {"damage_per_cycle": gov, "fibre": p, "max_range_mpa": rng,
                        "cycles_per_period": sum(c[2] for c in cyc),
                        "damage_per_cycle_by_curve": dmg, "rainflow": [list(map(float, c)) for c in cyc],
                        "no_cutoff": replace(curves["detail"], cutoff_cycles=None).damage(cyc),
                        "history_mpa": sig.tolist()}
        det = curves["detail"]
        endurance = det.endurance_range_mpa
        d_year = best["damage_per_cycle"] * n_year
        below = endurance is not None and best["max_range_mpa"] < endurance
        tubes.append({"tube": t.label, "material": t.material.key, "detail_curve": det.name,
                      "endurance_range_mpa": endurance, "max_range_mpa": best["max_range_mpa"],
                      "peak_von_mises_mpa": float(h["von_mises"][i].max() / 1e6),
                      "below_endurance_limit": bool(below), "damage_per_year": d_year,
                      "endurance_utilisation": best["max_range_mpa"] / endurance if endurance else None,
                      "life_years": None if d_year == 0 else 1 / d_year,  # None: infinite
                      "damage_per_year_without_cutoff": best["no_cutoff"] * n_year,
                      "history_mpa": best["history_mpa"],
                      "passes": bool(d_year * duty.design_life_years < 1),
                      "critical_fibre": best["fibre"], "damage_per_cycle_by_curve": best["damage_per_cycle_by_curve"],
                      "rainflow": best["rainflow"]})
    ok = all(r["passes"] for r in tubes)
    limited = [r for r in tubes if r["endurance_range_mpa"] is not None]
    below = all(r["below_endurance_limit"] for r in limited)
    unlimited = [r for r in tubes if r["endurance_range_mpa"] is None]
    words = ["stress ranges below the endurance limits" + (" of the tubes that have one" if unlimited else "")
             if below else "some stress ranges above the endurance limit"]
    if unlimited:
        words.append(", ".join(f"{r['tube']} ({r['material']}, no endurance limit): life "
                               + ("infinite" if r["life_years"] is None else f"{r['life_years']:.2g} years")
                               for r in unlimited))
    words.append(f"every tube lasts >= {duty.design_life_years:g} years" if ok else
                 f"fatigue life below {duty.design_life_years:g} years")
    return {"design": design.name, "cycle": cycle.name, "cycles_per_year": n_year, "tubes": tubes,
            "verdict": "; ".join(words), "passes": ok, "below_endurance_limits": below}


def fatigue_study(problem, designs, cycles, *, samples: int = 256, duty: Duty = Duty()) -> dict:
    use = [c for c in cycles if c.name in ("design", "high_load")] or list(cycles[:1])
    rows = [fatigue_assessment(problem, d, c, samples=samples, duty=duty) for d in designs for c in use]
    return {"duty": asdict(duty), "samples_per_cycle": samples,
            "curves": {k: {kk: asdict(c) | {"endurance_range_mpa": c.endurance_range_mpa} for kk, c in v.items()}
                       for k, v in SN_CURVES.items()},
            "assessments": rows,
            "note": "each row assumes the whole duty at that cycle; the high-load row is an upper bound"}


__all__ = ["Duty", "SNCurve", "SN_CURVES", "fatigue_assessment", "fatigue_study", "fibre_stresses",
           "rainflow_periodic", "root_stress_histories"]
