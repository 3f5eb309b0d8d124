"""The benchmark suite: every method on several problems at log-spaced budgets: ``python3 tasks.py run suite``.

Runs the league's methods on the suite's problems (:mod:`mixopt.studies.suite`: the mixing arm,
its variants, the pump boom and outside instances with published optima) at budgets from 300
to 50,000 evaluation-equivalents, 15 runs per (method, problem) and 20 on the default problem,
and writes ``suite.json``, ``suite.md``, ``suite_winner_map.png`` and ``suite_ecdf.png``.
Every (problem, budget) cell is a resumable study under ``<out>/runs/``: an interrupted suite
keeps every finished run, and a rerun computes only what is missing. ``--quick``: a smoke
test under 10 minutes on 2 cores (4 problems, budgets 300-3,000, 5 methods, 3 runs), into
``results/quick/``. The references of the problem files come from ``python3 tasks.py run
reference --problem FILE`` (``<out>/problems/<file>/reference.json``); an outside instance's is its
published optimum. ``--status`` runs nothing: it prints how many runs are finished and an
estimate of what the rest costs (:mod:`mixopt.studies.suite_status`). Exit status: 0 done;
1 runs failed or a reference is missing; 2 bad arguments; 130 interrupted.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mixopt.commands.common import (
    RESULTS,
    OneLineParser,
    add_no_progress,
    check_out,
    check_scheduler,
    default_jobs,
    output_folder,
    run_interruptible,
    write_json,
)


def parser():
    p = OneLineParser(prog="mixopt suite", description=__doc__.splitlines()[0])
    p.add_argument("--problems", default=None, help="comma-separated suite problems (default: all)")
    p.add_argument("--methods", default=None, help="comma-separated methods (default: the league's)")
    p.add_argument("--budgets", default=None, help="comma-separated budgets (default 300,1000,3000,10000,30000,50000)")
    p.add_argument("--runs", type=int, default=None,
                   help="runs per (method, problem) (default 15, 20 on the default problem; --quick: 3)")
    p.add_argument("--seed", type=int, default=2024, help="suite seed (default 2024)")
    p.add_argument("--out", default=None, help="output folder (default results/; --quick: results/quick/)")
    p.add_argument("--jobs", type=int, default=default_jobs(), help="worker processes (default: the CPUs available)")
    p.add_argument("--scheduler", default=None, help="address of a running Dask scheduler to run on instead")
    p.add_argument("--quick", action="store_true", help="a smoke test: 4 problems, budgets 300-3000, 3 runs")
    p.add_argument("--status", action="store_true",
                   help="run nothing: print the finished runs per problem and an estimate of the rest's compute")
    add_no_progress(p)
    return p


def _list(value: str | None, default, cast=str) -> list:
    return list(default) if value is None else [cast(v.strip()) for v in value.split(",") if v.strip()]


def cost_ratios(problems: list[str], methods: list[str], folder: Path) -> dict[str, float]:
    """Per problem with a model and a method that uses it: a gradient evaluation in
    evaluation-equivalents, measured once per code version (``<folder>/suite_cost_ratio.json``);
    the default problem's is the league's (``league_cost_ratio.json``)."""
    from mixopt.commands.compare import league_cost_ratio
    from mixopt.commands.cost_ratio import measure
    from mixopt.harness.runner import code_version
    from mixopt.studies import league as L
    from mixopt.studies import suite as SU

    if not any(m in L.GRADIENT_OPTION_METHODS for m in methods):
        return {}
    out: dict[str, float] = {}
    path = folder / "suite_cost_ratio.json"
    try:
        doc = json.loads(path.read_text()) if path.is_file() else {}
    except ValueError:
        doc = {}
    code = code_version()
    doc = doc if isinstance(doc, dict) and doc.get("code") == code else {"code": code, "problems": {}}
    for p in problems:
        if not SU.has_model(p):
            continue
        if SU.PROBLEMS[p].kind == "default":
            out[p] = league_cost_ratio(folder)[0]
            continue
        if p not in doc["problems"]:
            print(f"suite: measuring the cost ratio of {p} (a few seconds)")
            doc["problems"][p] = measure(SU.suite_problem(p))["cost_ratio"]
            write_json(path, doc)
        out[p] = float(doc["problems"][p])
    return out


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    from mixopt.studies import league as L
    from mixopt.studies import suite as SU

    q = SU.QUICK
    problems = _list(args.problems, q["problems"] if args.quick else SU.PROBLEMS)
    methods = _list(args.methods, q["methods"] if args.quick else L.EXTENDED_METHODS)
    try:
        budgets = _list(args.budgets, q["budgets"] if args.quick else SU.BUDGETS, int)
    except ValueError:
        print(f"suite: error: --budgets must be integers, got {args.budgets!r}", file=sys.stderr)
        return 2
    runs = args.runs if args.runs is not None else (q["runs"] if args.quick else None)
    out = output_folder(args.out, args.quick)
    from mixopt.commands.compare import common_errors

    err = common_errors(runs or 1, 100, args, methods)
    unknown = [p for p in problems if p not in SU.PROBLEMS]
    if err is None and unknown:
        err = f"unknown problem(s) {unknown}; the suite's problems: {list(SU.PROBLEMS)}"
    if err is None and (not budgets or min(budgets) < 100):
        err = f"--budgets must be >= 100 evaluation-equivalents, got {budgets}"
    if err is None:
        err = check_out(out)
    if err is None and args.scheduler:
        err = check_scheduler(args.scheduler)
    if err:
        print(f"suite: error: {err}", file=sys.stderr)
        return 2
    references = {}
    for p in problems:  # before any run: a missing reference study is named with its command
        rel = SU.reference_path(p, Path())
        root = out if rel is None or (out / rel).exists() else RESULTS  # the output folder's, else the committed one
        try:
            references[p] = SU.reference_fitness(p, root)
        except ValueError as e:
            print(f"suite: error: {e}", file=sys.stderr)
            return 1
    ratios = cost_ratios(problems, methods, out / "runs")
    studies = SU.build_studies(out / "runs", problems=problems, methods=methods, budgets=budgets, runs=runs,
                               seed=args.seed, cost_ratios=ratios)
    if args.status:
        from mixopt.studies.suite_status import status_lines, suite_status

        print("\n".join(status_lines(suite_status(studies), args.jobs)))
        return 0
    cells, wall = [], 0.0
    for k, (cell, study) in enumerate(studies, 1):
        at = "anytime methods" if cell["budget"] is None else f"budget {cell['budget']:,}"
        print(f"suite: [{k}/{len(studies)}] {cell['problem']}, {at}: {len(study.tasks)} runs")
        done = run_interruptible("suite", study, args, what="runs of this cell")
        if isinstance(done, int):
            return done
        records, w = done
        wall += w
        cells.append((cell, records, study.settings))
    from mixopt.studies.reference_check import ReferenceBeaten
    from mixopt.studies.suite_report import STUDY

    try:
        analysis = SU.analyse(cells, references, budgets, methods=methods)
    except ReferenceBeaten as e:
        print(f"suite: error: {e}", file=sys.stderr)
        return 1
    quick = args.quick or runs is not None or set(problems) != set(SU.PROBLEMS) or budgets != list(SU.BUDGETS)
    settings = {"problems": problems, "methods": methods, "budgets": budgets, "runs": runs, "seed": args.seed}
    paths = STUDY.write_outputs(STUDY.with_header(analysis, settings=settings, quick=quick, study_wall_time_s=wall,
                                                  jobs=args.jobs, scheduler=args.scheduler, methods=methods,
                                                  studies=[s.key for _, s in studies]), out)
    print(f"{sum(len(c[1]) for c in cells)} runs in {wall:.1f} s; wrote:")
    for p in paths:
        print(f"  {p}")
    for s in analysis["summary"]:
        print(f"  {s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
