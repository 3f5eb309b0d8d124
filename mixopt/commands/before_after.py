"""Before / after: ``python3 tasks.py run before_after [--quick] [--out results]``.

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
    add_design_study_options,
    add_problem,
    add_timestep,
    check_timestep,
    design_study_inputs,
    problem_file,
    run_study_command,
)

#: why this study serves the default problem only (``--problem`` is refused with it)
REFUSED = ("it sets the mixing arm's baseline against the paper's Table 6 and prototype numbers (claims C1-C8, "
           "C13, C19) and reads the default problem's compare.json and validation.json")


def parser() -> argparse.ArgumentParser:
    p = OneLineParser(prog="mixopt before_after", description=__doc__.splitlines()[0])
    add_design_study_options(p, "smoke-test size (3 loads x 3 angles, coarse MuJoCo step, no FE check)")
    add_timestep(p)
    add_problem(p, refused=REFUSED)
    return p


def main(argv=None) -> int:
    args = parser().parse_args(argv)
    problem_file("before_after", args)  # refused, with the reason, before any work
    check_timestep("before_after", args.timestep)
    from mixopt.studies.before_after import BeforeAfterSettings, run_before_after
    from mixopt.studies.before_after_report import write_outputs

    out, kw = design_study_inputs("before_after", args)
    settings = BeforeAfterSettings.quick_settings(**kw) if args.quick else BeforeAfterSettings(**kw)
    return run_study_command("before_after", lambda progress: run_before_after(settings, progress=progress),
                             write_outputs, out)


if __name__ == "__main__":
    sys.exit(main())
