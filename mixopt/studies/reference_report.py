"""``reference.md``: the best-known optimum, its provenance, its certificate and the per-assignment bests."""

from __future__ import annotations

from pathlib import Path

from ..harness.io import markdown_table

#: the checkout's root: a problem file inside it is named from there (not by this machine's path)
ROOT = Path(__file__).resolve().parents[2]

__all__ = ["certificate_section", "label", "report"]


def label(smooth: float | None) -> str:
    """A smoothing level's name: its KS rho, or ``exact``."""
    return "exact" if smooth is None else f"{smooth:g}"


def shown_path(path: str) -> str:
    """``path`` from the checkout's root when it lies inside it, else as given."""
    try:
        return Path(path).resolve().relative_to(ROOT).as_posix()
    except ValueError:
        return path


def report(doc: dict) -> str:
    """``reference.md``."""
    r, p, s, e = doc["reference"], doc["provenance"], doc["settings"], doc["effort"]

    def f(v, nd=6):
        return "-" if v is None else (f"{v:.{nd}g}" if isinstance(v, float) else str(v))

    d = r["design"]
    every = p["assignments"] == p.get("assignments_in_space", 4 ** 3)
    pf = doc.get("problem_file")
    L = ["# Best-known optimum of the full design problem", "",
         *([f"**Problem file** `{shown_path(pf['path'])}` (sha256 `{pf['sha256'][:16]}`), not the default problem.", ""]
           if pf else []),
         f"**F_ref = {r['fitness']:.6f}** (exact model, feasible: {r['feasible']}), materials "
         f"{' / '.join(p['assignment_keys'])}, from start `{p['start']}`.", "",
         f"Method: {'every material assignment (' if every else ''}{p['assignments']} "
         f"assignment{'s' if p['assignments'] != 1 else ''}{')' if every else ' (a subset)'} x "
         f"{p['starts_per_assignment']} starts (the baseline's continuous genes + "
         f"{p['starts_per_assignment'] - 1} random points from seed {s['seed']}, the same for every assignment); "
         f"IPOPT ({s['hessian']} Hessian, tol {s['tol']:g}, max_iter {s['max_iter']}) on one parametric CasADi graph "
         f"per smoothing level (KS rho = {', '.join(f'{v:g}' for v in s['smoothing_levels'])}, each level "
         "warm-started from the previous)"
         + (f"; then each assignment's best start solved again on the exact model (true maxima, IPOPT tol "
            f"{s['exact_tol']:g}, g <= 0 without bound relaxation)" if s.get("exact_polish") else "")
         + "; every stage re-evaluated with the exact model, infeasible designs discarded. See "
         "`mixopt/studies/reference.py`.", "",
         "## The design", "",
         markdown_table(["segment", "length mm", "outer diameter mm", "wall mm", "material"],
                        [[g["name"], f(g["length_mm"]), f(g["outer_diameter_mm"]), f(g["wall_thickness_mm"]),
                          g["material"]] for g in d["segments"]]), "",
         f"Joint range {f(d['joint_range_deg'])} deg. Objectives: " + ", ".join(
             f"{k} {f(v)}" for k, v in r["objectives"].items()) + ".", "",
         "Active constraints (g > -1e-4): " + (", ".join(k for k, v in r["constraints"].items() if v > -1e-4) or
                                               "none") + ".", "",
         "## Provenance", "",
         markdown_table(["field", "value"], [
             ["assignment", " / ".join(p["assignment_keys"])], ["start", p["start"]],
             ["solver status (best stage)", p["status"]], ["stage of the best design (KS rho)", label(p["stage_smooth"])],
             ["iterations (all stages of that start)", p["iterations"]],
             ["exact fitness", f(r["fitness"])], ["smooth fitness (that stage)", f(r["fitness_smooth"])],
             [f"starts within {p['starts_within']:g} of F_ref", f"{p['n_starts_within']} of {p['total_starts']} "
              f"({p['n_starts_within_same_assignment']} in the same assignment)"],
             ["assignments with a start within that", ", ".join(p["assignments_within"])],
             ["total solves (starts x stages)", p["total_solves"]], ["feasible starts", p["feasible_starts"]],
             ["wall time s (build / solves)", f"{p['wall_time_s']:.1f} ({p['build_time_s']:.1f} / "
                                              f"{p['solve_time_s']:.1f})"],
             *([["assignments read back from an interrupted run's checkpoint", str(p["assignments_resumed"])]]
               if p.get("assignments_resumed") else []),
             ["s per solve", f(e["seconds_per_solve"], 3)],
         ]), "",
         "Stages of the reference's start:", "",
         markdown_table(["KS rho", "status", "iterations", "smooth F", "exact F", "feasible"],
                        [[label(t["smooth"]), t["status"], t["iterations"], f(t["fitness_smooth"]), f(t["fitness"]),
                          t["feasible"]] for t in p["stages"]]), "",
         "## Effort and why a better optimum is unlikely", "",
         f"- {p['total_starts']} starts, {e['iterations']['total']} IPOPT iterations in all (median "
         f"{f(e['iterations']['median_per_start'])} per start over all stages), {e['first_stage_converged']} first "
         f"stages converged (Solve_Succeeded).",
         "- Smoothing continuation raised the exact fitness of a start by median "
         f"{f(e['continuation_gain']['median'], 3)} (max {f(e['continuation_gain']['max'], 3)}); at the reference's "
         f"stage (KS rho = {label(p['stage_smooth'])}) its model's and the exact fitness differ by "
         f"{f(r['fitness'] - r['fitness_smooth'], 2)}.",
         f"- {p['n_starts_within']} starts reached within {p['starts_within']:g} of F_ref"
         f" ({p['n_starts_within_same_assignment']} of the {p['starts_per_assignment']} of its assignment).",
         ]
    eg = e.get("exact_stage_gain")
    if eg and eg.get("polished"):
        L.append(f"- The exact stage raised the fitness of the {eg['polished']} polished starts (each assignment's best) "
                 f"over their best KS stage by median {f(eg['median'], 3)} (max {f(eg['max'], 3)}).")
    lc = doc["local_check"]
    if lc.get("samples"):
        L.append(f"- Local check: {lc['samples']} random designs within +-{100 * lc['box_fraction_of_range']:g} % of "
                 f"each gene's range around the reference (exact model): {lc['feasible']} feasible, best "
                 f"{f(lc['best_feasible'])}, {lc['better_than_reference']} better than F_ref (best improvement "
                 f"{f(lc['best_improvement'], 3)}).")
    n_all = len(doc["per_assignment"])
    agree = sum(a["starts_within_1e-4_of_own_best"] == a["feasible_starts"] for a in doc["per_assignment"])
    n_space = p.get("assignments_in_space", 4 ** 3)  # documents before it was recorded: the default problem's
    if p["assignments"] == n_space:
        L.append("- Every material assignment was searched, so the categorical part is exhaustive; what remains is "
                 "local to the continuous genes of each assignment (a non-convex NLP, multi-started): in "
                 f"{agree} of the {n_all} assignments every start ended within 1e-4 of that assignment's best.")
    else:
        L.append(f"- Only {p['assignments']} of the {n_space} material assignments were searched (a quick run).")
    L += certificate_section(doc.get("certificate"), f)
    cert = [a.get("certificate") or {} for a in doc["per_assignment"]]
    L += ["",
          "## Best per material assignment", "",
          "KKT residual and derivative check: see the certificate above; the residual is "
          "|grad F - A lambda| / |grad F| on the exact model at the assignment's best design.", "",
          markdown_table(["rank", "materials", "best F", "feasible starts", "within 1e-4 of own best", "best start",
                          "stage", "KKT residual", "active constraints", "derivative check"],
                         [[i + 1, " / ".join(a["keys"]), f(a["best_fitness"]), a["feasible_starts"],
                           a["starts_within_1e-4_of_own_best"], a["best_start"], a.get("best_stage", "-"),
                           f(c.get("kkt_residual"), 2), len(c["active"]) if "active" in c else "-",
                           f(c.get("derivative_check"), 2)]
                          for i, (a, c) in enumerate(zip(doc["per_assignment"], cert))]), ""]
    return "\n".join(L)


def certificate_section(c: dict | None, f) -> list[str]:
    """The reference's KKT certificate (see :mod:`mixopt.studies.certificate`)."""
    if not c:
        return ["", "## Certificate", "", "None: this reference was computed without the exact stage."]
    dc = c["derivative_check"]
    return ["", "## Certificate (exact model, materials fixed)", "",
            f"KKT residual **{c['kkt_residual']:.2e}** (|grad F - sum of multipliers x active gradients| / |grad F|, "
            f"|grad F| = {c['grad_norm']:.3g}, in the scaled genes); largest constraint {c['max_constraint']:.3g}; "
            f"{len(c['active_constraints'])} active constraints (g >= -{c['active_tol']:g}), "
            f"{len(c['genes_at_upper_bound'])} genes at their upper bound, {len(c['genes_at_lower_bound'])} at their "
            f"lower bound, {c['degrees_of_freedom']} degrees of freedom left. Multipliers by non-negative least squares, "
            "independently of the solver.", "",
            markdown_table(["active", "value", "multiplier"],
                           [[a["name"], f"{a['value']:.3g}", f"{a['multiplier']:.4g}"] for a in c["active_constraints"]]
                           + [[f"gene {b['gene']} at upper bound", "", f"{b['multiplier']:.4g}"]
                              for b in c["genes_at_upper_bound"]]
                           + [[f"gene {b['gene']} at lower bound", "", f"{b['multiplier']:.4g}"]
                              for b in c["genes_at_lower_bound"]]), "",
            f"Derivative check: the graph's exact derivatives against central differences (step {dc['fd_step']:g}) "
            f"of the compiled evaluation, largest relative difference {dc['max_rel_difference']:.2e} over "
            f"{len(dc['rows'])} rows (F and the active constraints): the point is not on a kink of the max."]
