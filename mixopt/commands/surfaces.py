"""Working-condition surfaces: ``python3 tasks.py run surfaces [--quick] [--out results]``.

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
    add_design_study_options,
    add_problem,
    add_timestep,
    check_timestep,
    design_study_inputs,
    problem_file,
    run_study_command,
)

#: why this study serves the default problem only (``--problem`` is refused with it)
REFUSED = ("it draws the paper's Figures 4 and 5 (claims C14, C15) for the mixing arm and reads the default "
           "problem's compare.json and validation.json")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt surfaces", description=__doc__.splitlines()[0])
    add_design_study_options(p, "smoke-test size (4 x 4 grid, 4 coarse-step MuJoCo runs)")
    p.add_argument("--basis", default=None, choices=("linear", "quadratic", "cubic"),
                   help="response-surface basis (default cubic; --quick: quadratic)")
    add_timestep(p)
    add_problem(p, refused=REFUSED)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_file("surfaces", args)  # refused, with the reason, before any work
    check_timestep("surfaces", args.timestep)
    from mixopt.studies.surfaces import SurfaceSettings, run_surfaces
    from mixopt.studies.surfaces_report import write_outputs

    out, kw = design_study_inputs("surfaces", args)
    if args.basis:
        kw["basis"] = args.basis
    settings = SurfaceSettings.quick_settings(**kw) if args.quick else SurfaceSettings(**kw)
    return run_study_command("surfaces", lambda progress: run_surfaces(settings, progress=progress), write_outputs,
                             out)


if __name__ == "__main__":
    sys.exit(main())
