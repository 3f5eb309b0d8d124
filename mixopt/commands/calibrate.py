"""Re-solve the baseline calibration: ``python3 tasks.py run calibrate``.

Prints the two constants that put the baseline on the paper's 726 kg and 960 N/mm, beside
the values frozen in ``mixopt/evaluation/data/model.toml``. ``--write`` replaces the frozen
values (do this only when the model itself changes, and regenerate every result after).
"""

from __future__ import annotations

import argparse
import re
import sys
from importlib import resources
from pathlib import Path

from mixopt.evaluation import Evaluator, default_config
from mixopt.evaluation.calibration import calibrate


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt calibrate", description=__doc__.splitlines()[0])
    ap.add_argument("--write", action="store_true", help="write the solved constants into model.toml")
    args = ap.parse_args(argv)
    cfg = default_config()
    res = calibrate(Evaluator(cfg))
    print(f"actuator_mass_coefficient        solved {res['actuator_mass_coefficient']!r}  "
          f"frozen {cfg.actuator_mass_coefficient!r}")
    print(f"joint_stiffness_per_rated_torque solved {res['joint_stiffness_per_rated_torque']!r}  "
          f"frozen {cfg.joint_stiffness_per_rated_torque!r}")
    print(f"baseline with solved constants: {res['mass_kg']:.3f} kg, {res['stiffness_n_per_mm']:.3f} N/mm")
    if args.write:
        path = Path(str(resources.files("mixopt.evaluation.data").joinpath("model.toml")))
        text = path.read_text()
        for key in ("actuator_mass_coefficient", "joint_stiffness_per_rated_torque"):
            text, n = re.subn(rf"^{key} = .*$", f"{key} = {res[key]!r}", text, flags=re.M)
            if n != 1:
                print(f"calibrate: could not find {key} in {path}", file=sys.stderr)
                return 1
        path.write_text(text)
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
