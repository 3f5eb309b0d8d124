"""Model-validation study: ``python3 tasks.py run validate [--quick] [--out results]``.

Checks the design model against independent models - MuJoCo (the same ideal rigid model, then
one with joint friction, rotor inertia and different drive losses standing in for the paper's
ADAMS runs and prototype), a PyNiteFEA frame model, a closed-loop linearisation, D-H calibration
from synthetic measurements and a rainflow fatigue assessment - and writes
``validation.json``, ``validation.md`` and ``validation_*.png`` to the output folder. The
paper's "prototype" rows are an independent simulation here, not a physical test.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from mixopt.commands.common import OneLineParser, add_design_study_options, add_problem, design_study_inputs, problem_file

#: why this study serves the default problem only (``--problem`` is refused with it)
REFUSED = ('its MuJoCo, frame and calibration models are built for the mixing arm and checked against the '
           "paper's numbers")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt validate", description=__doc__.splitlines()[0])
    add_design_study_options(p, "smoke-test size (two cycles, coarse steps, few designs)")
    p.add_argument("--cycle-convergence", default="reuse", choices=("reuse", "run", "skip"),
                   help="evaluation time-sampling study: reuse results/sampling.json if it matches the model "
                        "(default), run it, or skip it")
    p.add_argument("--seed", type=int, default=2024, help="seed of every random draw (default 2024)")
    add_problem(p, refused=REFUSED)
    return p


def cycle_convergence(mode: str, quick: bool, sampling_path: Path) -> tuple[dict | None, str]:
    """The evaluation's time-sampling convergence study: reused from sampling.json when it was
    made by this model version, else run (quick: 2 designs, 8-32 samples)."""
    from mixopt.fitness.provenance import model_fingerprint

    if mode == "skip":
        return None, "skipped (--cycle-convergence skip)"
    if mode == "reuse" and sampling_path.exists():
        doc = json.loads(sampling_path.read_text())
        if "convergence" in doc and doc.get("model") == model_fingerprint():
            return doc["convergence"], f"reused {sampling_path.name} (model {doc['model']})"
    from mixopt.studies.sampling import convergence_study

    if quick:
        return convergence_study(n_designs=2, resolutions=(8, 16, 32)), "run now (quick: 2 designs, 8-32 samples)"
    return convergence_study(), "run now (benchmarks.sampling.convergence_study, 12 designs)"


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_file("validate", args)  # refused, with the reason, before any work
    from mixopt.commands.common import RESULTS, check_out, output_folder, run_study_command
    from mixopt.studies.claims import claims
    from mixopt.validation.report import write_outputs
    from mixopt.validation.suite import ValidationSettings, run_validation

    out = output_folder(args.out, args.quick)
    err = f"--seed must be >= 0, got {args.seed}" if args.seed < 0 else check_out(out)
    if err:  # before the convergence study, which can take minutes
        print(f"validate: error: {err}", file=sys.stderr)
        return 2
    _, kw = design_study_inputs("validate", args, ("compare.json",))
    conv, conv_src = cycle_convergence(args.cycle_convergence, args.quick, RESULTS / "sampling.json")
    kw.update(seed=args.seed, cycle_convergence=conv, cycle_convergence_source=conv_src)
    settings = ValidationSettings.quick_settings(**kw) if args.quick else ValidationSettings(**kw)
    return run_study_command("validate", lambda progress: run_validation(settings, paper=claims(), progress=progress),
                             write_outputs, out)


if __name__ == "__main__":
    sys.exit(main())
