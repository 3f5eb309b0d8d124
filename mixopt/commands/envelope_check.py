"""Do the optimised designs serve the whole working envelope? ``python -m benchmarks.envelope_check``.

Reads the committed comparison (``compare.json``: the best run of every method), the extended
league (``league.json``, if present) and the best-known optimum (``reference.json``: the F_ref
design) and evaluates each design, as built (drives sized over the envelope), on a grid
``--density`` times denser than the optimisation grid on both axes (default 4: 9 x 9 = 81
conditions for the 3 x 3 grid), reporting every constraint at every condition. The baseline is
checked too. Writes ``envelope_check.json`` and ``envelope_check.md``; exits 1 if any checked
design fails a condition.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from mixopt.commands.common import (
    OneLineParser,
    add_problem,
    atomic_write,
    check_out,
    markdown_table,
    other_problem_error,
    output_folder,
    problem_file,
    write_json,
)
from mixopt.spec.problem import default_problem_path
from mixopt.studies.problem_file import problem_setting, study_problem


def parser() -> OneLineParser:
    p = OneLineParser(prog="mixopt envelope_check", description=__doc__.splitlines()[0])
    p.add_argument("--density", type=int, default=4, help="grid refinement per axis over the optimisation grid")
    p.add_argument("--results", default=None,
                   help="folder holding compare.json / league.json / reference.json (default: results/; with "
                        "--problem: results/problems/<file name>/)")
    p.add_argument("--out", default=None, help="output folder (default: the --results folder)")
    add_problem(p, note="the designs come from that problem's compare.json and reference.json")
    return p


def designs(results: Path, problem) -> list[tuple[str, str, np.ndarray]]:
    """``(name, source, x)`` of the baseline, each method's best run and the F_ref design."""
    base = "the shipped reference arm" if problem.spec.source == str(default_problem_path()) else "the problem's base arm"
    out = [("baseline", base, problem.baseline_x)]
    for fname in ("compare.json", "league.json"):
        p = results / fname
        if not p.is_file():
            continue
        doc = json.loads(p.read_text())
        runs = [r for r in doc.get("runs", []) if "x" in r and "fitness" in r]
        for m in sorted({r["method"] for r in runs}):
            best = max((r for r in runs if r["method"] == m), key=lambda r: r["fitness"])
            out.append((f"{m} ({fname.split('.')[0]})", f"best run of {fname}: fitness {best['fitness']:.4f}",
                        np.asarray(best["x"], float)))
    p = results / "reference.json"
    if p.is_file():
        ref = json.loads(p.read_text())["reference"]
        out.append(("F_ref", f"reference.json: fitness {ref['fitness']:.4f}", np.asarray(ref["x"], float)))
    return out


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.density < 1:
        print(f"envelope_check: error: --density must be >= 1, got {args.density}", file=sys.stderr)
        return 2
    problem_path = problem_file("envelope_check", args)  # every check of the file, before any evaluation
    results = output_folder(args.results, False, problem_path)
    out = Path(args.out) if args.out else results
    err = check_out(out)
    for name in ("compare.json", "league.json", "reference.json"):  # designs of this problem only
        err = err or other_problem_error(results / name, problem_path)
    if err:
        print(f"envelope_check: error: {err}", file=sys.stderr)
        return 2
    problem = study_problem(problem_path)
    env = problem.envelope
    cases = designs(results, problem)
    checks = problem.envelope_check(np.vstack([x for _, _, x in cases]), density=args.density)
    rows, doc = [], {"density": args.density, "optimisation_grid": {"angles": env.shape[0], "loads": env.shape[1]},
                     "envelope": {"boom_angle_deg": [float(np.degrees(a)) for a in (env.angles_rad[0],
                                                                                     env.angles_rad[-1])],
                                  "mixing_resistance_n": list(env.load_range_n)}, "designs": []}
    for (name, source, x), c in zip(cases, checks):
        doc["designs"].append({"name": name, "source": source, "x": x.tolist(), **c})
        rows.append([name, "yes" if c["feasible"] else "NO", c["conditions"], len(c["failing"]), c["worst_constraint"],
                     f"{c['worst_value']:.4g}", f"{c['worst_at']['boom_angle_deg']:.2f} deg, "
                                                f"{c['worst_at']['mixing_resistance_n']:.0f} N"])
    fine = checks[0]
    md = ["# Every design against the whole working envelope", "",
          f"Each design as built (drives sized over the envelope) on a grid {args.density}x denser than the "
          f"optimisation grid per axis: {len(fine['angles_deg'])} boom angles "
          f"{fine['angles_deg'][0]:.2f}-{fine['angles_deg'][-1]:.2f} deg x {len(fine['loads_n'])} mean mixing "
          f"resistances {fine['loads_n'][0]:.0f}-{fine['loads_n'][-1]:.0f} N = {fine['conditions']} conditions; "
          "every constraint at every condition (`<= 0` met). Made by `python -m benchmarks.envelope_check` from "
          "the committed compare.json, league.json and reference.json.", "",
          markdown_table(["design", "serves the envelope", "conditions", "failing", "worst constraint", "value",
                          "at"], rows), ""]
    if problem_path is not None:  # another problem's check says which, as its studies do
        doc["problem_file"] = problem_setting(problem_path)
        md[2:2] = [f"**Problem file** `{doc['problem_file']['path']}` (sha256 `{doc['problem_file']['sha256'][:16]}`), "
                   "not the default problem.", ""]
    write_json(out / "envelope_check.json", doc)
    atomic_write(out / "envelope_check.md", "\n".join(md))
    print("\n".join(md))
    return 0 if all(c["feasible"] for c in checks) else 1


if __name__ == "__main__":
    sys.exit(main())
