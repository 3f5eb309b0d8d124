"""Working-condition surfaces: ``python -m benchmarks.surfaces [--quick] [--out results]``.

Fitness of the baseline and the optimised design (best GA run of ``compare.json``), as built,
over a grid of tool load (0-600 N, the mean mixing resistance) x joint angle (boom angle 0-180
deg), the paper's Figure 4 and claim C14; and Figure 5 / claim C15: points sampled from MuJoCo
high-fidelity runs (an independent simulation, not a physical test) against a least-squares
response surface. Writes ``surfaces.json``, ``surfaces.md`` and ``surfaces_*.png``.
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
REFUSED = ("it draws the paper's Figures 4 and 5 (claims C14, C15) for the mixing arm and reads the default "
           "problem's compare.json and validation.json")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt surfaces", description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="smoke-test size (4 x 4 grid, 4 coarse-step MuJoCo runs)")
    p.add_argument("--out", default=None, help="output folder (default: results/; --quick: results/quick/)")
    p.add_argument("--allow-quick", action="store_true",
                   help="accept a quick (smoke-test) compare.json / validation.json as input (implied by --quick)")
    p.add_argument("--optimised", default="auto", choices=("auto", "compare", "lhs"),
                   help="the optimised design: best GA run of compare.json ('compare'), the fittest feasible design of "
                        "a Latin hypercube sample ('lhs'), or compare if available else lhs ('auto', default)")
    p.add_argument("--basis", default=None, choices=("linear", "quadratic", "cubic"),
                   help="response-surface basis (default cubic; --quick: quadratic)")
    p.add_argument("--timestep", type=float, default=None,
                   help="MuJoCo step (s); default: the converged step of validation.json, else 0.001")
    add_problem(p, refused=REFUSED)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_file("surfaces", args)  # refused, with the reason, before any work
    check_timestep("surfaces", args.timestep)
    from mixopt.studies.surfaces import SurfaceSettings, run_surfaces
    from mixopt.studies.surfaces_report import write_outputs

    out = output_folder(args.out, args.quick)
    allow = args.allow_quick or args.quick  # a quick run writes to the quick folder
    compare = study_input("surfaces", out, "compare.json", allow)
    validation = study_input("surfaces", out, "validation.json", allow)
    kw = dict(optimised=args.optimised, compare_path=str(compare), validation_path=str(validation))
    if args.basis:
        kw["basis"] = args.basis
    if args.timestep is not None:
        kw["timestep_s"] = args.timestep
    settings = SurfaceSettings.quick_settings(**kw) if args.quick else SurfaceSettings(**kw)
    return run_study_command("surfaces", lambda progress: run_surfaces(settings, progress=progress), write_outputs,
                             out)


if __name__ == "__main__":
    sys.exit(main())
