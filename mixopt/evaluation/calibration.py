"""One-off calibration of the baseline's free modelling constants.

The paper gives the baseline's mass (726 kg) and stiffness (960 N/mm) but not the data
behind them. We read them as the machine that serves its working envelope: the drives sized
over the whole envelope, the stiffness its mean over the envelope (the objective's own
reading; ``[envelope]`` of ``data/model.toml``). Two constants of our model are not fixed by geometry or Table 1: the
coefficient of the actuator-mass catalogue fit and the joint (gear + bearing + mounting)
stiffness per unit of rated torque. They are solved once so that the *baseline* lands on
the paper's two numbers, then written into ``data/model.toml`` and frozen: nothing about any
other design is calibrated. ``python3 tasks.py run calibrate`` reruns it and prints the
values beside the frozen ones.
"""

from __future__ import annotations

import copy

import numpy as np
from scipy.optimize import fsolve

from .model import constant_names

PAPER_BASELINE_MASS_KG = 726.0
PAPER_BASELINE_STIFFNESS_N_PER_MM = 960.0


def baseline_metrics(evaluator, actuator_mass_coefficient: float, joint_stiffness: float) -> dict[str, float]:
    names = constant_names(evaluator.n_seg)
    trial = copy.copy(evaluator)
    trial.constants = evaluator.constants.copy()
    trial.constants[names.index("actuator_mass_coefficient")] = actuator_mass_coefficient
    trial.constants[names.index("joint_stiffness_per_rated_torque")] = joint_stiffness
    m, _ = trial.evaluate(trial.design_vector(trial.base)[None, :])
    return dict(zip(evaluator.metric_names, m[0]))


def calibrate(evaluator, mass_kg: float = PAPER_BASELINE_MASS_KG,
              stiffness_n_per_mm: float = PAPER_BASELINE_STIFFNESS_N_PER_MM) -> dict[str, float]:
    """Solve (actuator-mass coefficient, joint stiffness per rated torque) for the targets."""

    def residual(z):
        b, kappa = np.exp(z)
        r = baseline_metrics(evaluator, b, kappa)
        return [r["mass_kg"] / mass_kg - 1, r["stiffness_n_per_mm"] / stiffness_n_per_mm - 1]

    z, info, ok, msg = fsolve(residual, np.log([0.3, 2000.0]), full_output=True, xtol=1e-12)
    if ok != 1:
        raise RuntimeError(f"calibration did not converge: {msg}")
    b, kappa = np.exp(z)
    r = baseline_metrics(evaluator, b, kappa)
    return {"actuator_mass_coefficient": float(b), "joint_stiffness_per_rated_torque": float(kappa),
            "mass_kg": float(r["mass_kg"]), "stiffness_n_per_mm": float(r["stiffness_n_per_mm"])}
