"""Before / after: ``python -m benchmarks.before_after [--quick] [--out results]``.

The best GA design of ``compare.json`` against the baseline: the headline changes (C1-C5), a
table in the form of the paper's Table 6 over working conditions (C13), the prototype rows
(C6-C8; their stand-ins are simulations, not physical tests), energy and cycle time per cycle
(C19), and Figures 1-3. Writes ``before_after.json``, ``before_after.md`` and
``before_after_*.png``.
"""

from __future__ import annotations

import argparse
import sys

from mixopt.commands.common import (
    OneLineParser,
    add_problem,
    check_timestep,
    output_folder,
    problem_file,
    run_study_command,
    study_input,
)

#: why this study serves the default problem only (``--problem`` is refused with it)
REFUSED = ("it sets the mixing arm's baseline against the paper's Table 6 and prototype numbers (claims C1-C8, "
           "C13, C19) and reads the default problem's compare.json and validation.json")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt before_after", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smoke-test size (3 loads x 3 angles, coarse MuJoCo step, "
                                                        "no FE check)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--allow-quick", action="store_true",
                   help="accept a quick (smoke-test) compare.json / validation.json as input (implied by --quick)")
    p.add_argument("--optimised", default="auto", choices=("auto", "compare", "lhs"),
                   help="the optimised design: best GA run of compare.json ('compare'), the fittest feasible design of "
                        "a Latin hypercube sample ('lhs'), or compare if available else lhs ('auto', default)")
    p.add_argument("--timestep", type=float, default=None,
                   help="MuJoCo step (s); default: the converged step of validation.json, else 0.001")
    add_problem(p, refused=REFUSED)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_file("before_after", args)  # refused, with the reason, before any work
    check_timestep("before_after", args.timestep)
    from mixopt.studies.before_after import BeforeAfterSettings, run_before_after
    from mixopt.studies.before_after_report import write_outputs

    out = output_folder(args.out, args.quick)
    allow = args.allow_quick or args.quick  # a quick run writes to the quick folder
    compare = study_input("before_after", out, "compare.json", allow)
    validation = study_input("before_after", out, "validation.json", allow)
    kw = dict(optimised=args.optimised, compare_path=str(compare), validation_path=str(validation))
    if args.timestep is not None:
        kw["timestep_s"] = args.timestep
    settings = BeforeAfterSettings.quick_settings(**kw) if args.quick else BeforeAfterSettings(**kw)
    return run_study_command("before_after", lambda progress: run_before_after(settings, progress=progress),
                             write_outputs, out)


if __name__ == "__main__":
    sys.exit(main())
