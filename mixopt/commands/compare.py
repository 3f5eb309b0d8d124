"""The paper's optimiser comparison: ``python3 tasks.py run compare``.

``--suite extended`` runs the league instead (:mod:`mixopt.studies.league`: the project's
gradient, hybrid and evolutionary methods and the library adapters, ``--runs`` each for the
project's methods and ``--peer-runs`` each for the adapters, at ``--budget``
evaluation-equivalents) and writes ``league.json``, ``league.md``, ``league_ecdf.png`` and
``league_boxplot.png``; the machine's cost ratio is measured once per code version and kept in
``<out>/runs/league_cost_ratio.json``. ``--suite extended --quick``: four methods, 2 runs,
1,000 evaluation-equivalents, into ``results/quick/``. The rest of this docstring is the
paper suite (the default).

Runs GA, PSO, DE and SQP (20 runs each by default, the paper's GA settings: population 100
x 150 generations, the same evaluation budget for PSO and DE; SQP from the baseline and 19
random starts) on the default design problem, and writes ``compare.json``, ``compare.csv``,
``compare.md`` and figures to the output folder (default ``results/``; ``results/quick/`` for
``--quick``). Finished runs are kept in ``<out>/runs/<study key>/`` and skipped on a rerun with
the same settings and code version; failed runs are retried.

A study smaller than the full one (``--quick``, fewer runs or a smaller budget) is marked
``"quick": true`` in ``compare.json``; the commands that read ``compare.json`` refuse it unless
given ``--allow-quick``, and this command refuses to write it over a full study. Exit status:
0 done; 1 some runs failed (nothing is analysed, the missing runs are listed; rerun to retry
them); 2 bad arguments; 130 interrupted (Ctrl-C: queued and in-flight runs are cancelled,
finished runs are kept).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mixopt.commands.common import (
    OneLineParser,
    add_no_progress,
    add_problem,
    check_out,
    check_scheduler,
    default_jobs,
    input_file,
    other_problem_error,
    output_folder,
    problem_file,
    run_interruptible,
    timing_fields,
    write_json,
)

QUICK = {"runs": 3, "budget": 1000}
FULL = {"runs": 20, "budget": 15_000}
#: the CI ranking check's study (tests/test_ranking.py): the full budget, fewer runs and an
#: independent seed. --quick cannot serve: at 1,000 evaluations PSO still leads (it is faster
#: early, claim C9), so the ranking of the full study does not hold there.
CI_CHECK = {"runs": 6, "budget": 15_000, "seed": 1}


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt compare", description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=None,
                   help="runs per method (default 20; --quick: 3); --suite extended: per project method (default 10; "
                        "--quick: 2)")
    p.add_argument("--budget", type=int, default=None,
                   help="evaluations per stochastic run (default 15000 = 100 x 150; --quick: 1000)")
    p.add_argument("--methods", default=None,
                   help="comma-separated methods (default ga,pso,de,sqp; --suite extended: its 18 methods); also "
                        "adapters such as pymoo:DE, pygmo:sade, and any package.module:function")
    p.add_argument("--suite", choices=("paper", "extended"), default="paper",
                   help="paper (default): the paper's GA/PSO/DE/SQP comparison; extended: the league of every "
                        "method family and library adapter (mixopt/studies/league.py)")
    p.add_argument("--peer-runs", type=int, default=None,
                   help="--suite extended: runs per library adapter (default 15; --quick: 2)")
    add_problem(p, note="paper suite only; the gaps to F_ref need that problem's reference.json (benchmarks.reference "
                       "--problem) in the output folder")
    p.add_argument("--seed", type=int, default=2024, help="study seed; per-run seeds derive from it (default 2024)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--jobs", type=int, default=default_jobs(),
                   help="worker processes (default: the CPUs this process may use)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler to run on instead")
    p.add_argument("--quick", action="store_true", help="a small study (3 runs, 1000 evaluations) for a smoke test")
    add_no_progress(p)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    if args.suite == "extended":
        if args.problem is not None:
            print("compare: error: --problem applies to the paper suite only: the league measures every run against "
                  "F_ref, which benchmarks.reference computes for the default problem", file=sys.stderr)
            return 2
        return main_extended(args)
    problem = problem_file("compare", args)  # every check of the file, before any run
    if args.peer_runs is not None:
        print("compare: error: --peer-runs applies to --suite extended only", file=sys.stderr)
        return 2
    args.methods = "ga,pso,de,sqp" if args.methods is None else args.methods
    runs = args.runs if args.runs is not None else (QUICK["runs"] if args.quick else FULL["runs"])
    budget = args.budget if args.budget is not None else (QUICK["budget"] if args.quick else FULL["budget"])
    quick = args.quick or runs < FULL["runs"] or budget < FULL["budget"]
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    out = output_folder(args.out, args.quick, problem)  # never over the default problem's results
    err = common_errors(runs, budget, args, methods)
    if err is None:
        err = check_out(out)
    if err is None and quick:
        err = _full_study_error(out)
    if err is None and problem is not None:  # the gaps are measured against this problem's reference only
        err = other_problem_error(out / "reference.json", problem)
    if err is None and args.scheduler:
        err = check_scheduler(args.scheduler)
    if err:
        print(f"compare: error: {err}", file=sys.stderr)
        return 2

    from mixopt.studies.compare import analyse, build_study, document, write_outputs

    study = build_study(out / "runs", methods=methods, runs=runs, budget=budget, seed=args.seed,
                        problem_file=problem)
    done = run_interruptible("compare", study, args, note="queued and in-flight runs cancelled; ", what="finished runs")
    if isinstance(done, int):  # interrupted, or runs without a result
        return done
    records, wall = done
    # the best-known optimum: the output folder's, else the committed one (a quick study in
    # results/quick/ still measures its gaps against results/reference.json)
    reference = out / "reference.json" if problem is not None else input_file(out, "reference.json")
    from mixopt.studies.reference_check import ReferenceBeaten

    try:
        analysis = analyse(records, study.settings, reference=str(reference))
    except ReferenceBeaten as e:  # the runs are saved; the reference must be recomputed first
        print(f"compare: error: {e}", file=sys.stderr)
        return 1
    timing = timing_fields(study, wall, out / "compare.json")
    paths = write_outputs(document(analysis, records, quick=quick, study_key=study.key, **timing, jobs=args.jobs,
                                   scheduler=args.scheduler), out)
    print(f"{len(records)} runs ({len(study.tasks)} in the study) in {wall:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for i, r in enumerate(analysis["ranking"], 1):
        print(f"  {i}. {r['method']}: median fitness {r['median']:.4f}" +
              (f", beats {', '.join(r['beats'])}" if r["beats"] else ""))
    for cid, c in analysis["claims"].items():
        print(f"  {cid}: {c['verdict']}")
    return 0


# -- --suite extended: the league (mixopt/studies/league.py) -------------------------------------
def league_cost_ratio(folder: Path, remeasure: bool = False) -> tuple[float, dict]:
    """The machine's cost ratio (a gradient evaluation in evaluation-equivalents), measured
    once by :func:`mixopt.commands.cost_ratio.measure` and kept in ``folder`` per code version.

    Kept, not re-measured on every call: the ratio is one of the study's settings, and a
    timing that moves by a per cent would otherwise give a new study key, and a rerun would
    start the study again instead of resuming it."""
    # a command's measurement, imported by another command on purpose (issue 32 item 5): the
    # cost ratio is a timing of this machine, not a study's analysis, and the league (like the
    # suite) stores it in its settings; the studies layer receives the number, never the timer
    from mixopt.commands.cost_ratio import measure
    from mixopt.harness.runner import code_version
    from mixopt.problem import MixingArmProblem

    p = folder / "league_cost_ratio.json"
    code = code_version()
    try:
        doc = json.loads(p.read_text()) if p.is_file() and not remeasure else None
    except ValueError:
        doc = None
    if not (isinstance(doc, dict) and doc.get("code") == code and doc.get("cost_ratio", 0) > 0):
        doc = {"code": code, **measure(MixingArmProblem())}
        write_json(p, doc)
    return float(doc["cost_ratio"]), doc


def main_extended(args) -> int:
    """``--suite extended``: every method family and the library adapters at one budget."""
    from mixopt.studies import league as L

    q = L.QUICK
    runs = args.runs if args.runs is not None else (q["runs"] if args.quick else L.DEFAULT_RUNS)
    peer_runs = args.peer_runs if args.peer_runs is not None else (q["peer_runs"] if args.quick else L.DEFAULT_PEER_RUNS)
    budget = args.budget if args.budget is not None else (q["budget"] if args.quick else FULL["budget"])
    methods = ([m.strip() for m in args.methods.split(",") if m.strip()] if args.methods is not None else
               list(q["methods"] if args.quick else L.EXTENDED_METHODS))
    quick = (args.quick or runs < L.DEFAULT_RUNS or peer_runs < L.DEFAULT_PEER_RUNS or budget < FULL["budget"]
             or set(L.EXTENDED_METHODS) - set(methods) != set())
    out = output_folder(args.out, args.quick)
    err = common_errors(runs, budget, args, methods)
    if err is None and peer_runs < 1:
        err = f"--peer-runs must be >= 1, got {peer_runs}"
    if err is None:
        err = check_out(out)
    if err is None and quick:
        err = _full_study_error(out, "league.json")
    if err is None and args.scheduler:
        err = check_scheduler(args.scheduler)
    if err:
        print(f"compare: error: {err}", file=sys.stderr)
        return 2
    from mixopt.studies.league_report import document, write_outputs

    ratio, ratio_doc = league_cost_ratio(out / "runs")
    print(f"cost ratio: one gradient evaluation = {ratio:.3f} evaluation-equivalents "
          f"({out / 'runs' / 'league_cost_ratio.json'})")
    study = L.build_study(out / "runs", cost_ratio=ratio, methods=methods, runs=runs, peer_runs=peer_runs,
                          budget=budget, seed=args.seed)
    done = run_interruptible("compare", study, args, what="finished runs")
    if isinstance(done, int):  # interrupted, or runs without a result
        return done
    records, wall = done
    from mixopt.studies.reference_check import ReferenceBeaten

    try:
        analysis = L.analyse(records, study.settings, reference=str(input_file(out, "reference.json")))
    except ReferenceBeaten as e:
        print(f"compare: error: {e}", file=sys.stderr)
        return 1
    timing = timing_fields(study, wall, out / "league.json")
    paths = write_outputs(document(analysis, records, quick=quick, study_key=study.key, **timing, jobs=args.jobs,
                                   scheduler=args.scheduler, cost_ratio_measurement=ratio_doc), out)
    print(f"{len(records)} runs ({len(study.tasks)} in the study) in {wall:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for axis, r in analysis["answer"].items():
        print(f"  {axis}: winner {r['winner']} (margin {r['margin_pct_points']} percentage points of median gap)")
    return 0


def common_errors(runs: int, budget: int, args, methods: list[str]) -> str | None:
    """The argument checks shared by both suites (one line, or None)."""
    if runs < 1:
        return f"--runs must be >= 1, got {runs}"
    if budget < 100:
        return f"--budget must be >= 100 evaluations, got {budget}"
    if args.jobs < 1:
        return f"--jobs must be >= 1, got {args.jobs}"
    if args.seed < 0:
        return f"--seed must be >= 0, got {args.seed}"
    if not methods:
        return "--methods is empty"
    if len(set(methods)) < len(methods):
        return f"--methods lists {sorted({m for m in methods if methods.count(m) > 1})} more than once"
    from mixopt.optimisers import methods as available
    from mixopt.optimisers import resolve

    unknown = []
    for m in methods:  # "lib:Name" adapters and "package.module:function" load here
        try:
            resolve(m)
        except ValueError as e:
            unknown.append(m if str(e).startswith("unknown method") else f"{m} ({e})")
    if unknown:
        return f"unknown method(s) {unknown}; available: {list(available())}"
    return None


def _full_study_error(out: Path, name: str = "compare.json") -> str | None:
    """A reduced study must not replace a full one's outputs."""
    p = out / name
    try:
        doc = json.loads(p.read_text()) if p.is_file() else None
    except ValueError:
        return None  # a damaged document is no full study to protect
    if isinstance(doc, dict) and not doc.get("quick", False):
        return (f"{p} holds a full study; a quick or reduced study would overwrite it: give another --out "
                f"(--quick alone writes to results/quick/)")
    return None


if __name__ == "__main__":
    sys.exit(main())
