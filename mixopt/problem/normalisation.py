"""The normalisation sample of a problem, on demand: computed once, cached outside the package, keyed.

The min-max scores of the fitness are anchored on a Latin hypercube sample of the design
space. That sample belongs to one problem: its arm, its design space, its model constants,
its objectives. :func:`problem_fingerprint` hashes exactly these (and the model code, through
:func:`mixopt.fitness.provenance.model_fingerprint`); :func:`normalisation_for`

* gives the default problem the sample shipped in the package
  (``mixopt/fitness/data/normalisation.json``, which records the problem fingerprint it was
  made for), so its numbers stay those of the paper's study;
* computes any other problem's sample the first time it is asked for, and stores it in the
  user cache (``$MIXOPT_CACHE_DIR`` or ``~/.cache/mixopt``, folder ``normalisation/``) under
  its fingerprint;
* refuses a stored sample whose fingerprint is not the problem's (never reuses it).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from ..fitness.fitness import Normalisation, load_normalisation
from ..fitness.provenance import model_fingerprint
from ..model.libcache import cache_dir
from ..spec.checks import SpecError
from ..spec.mixing_arm import ACTUATOR_DENSITY_KG_PER_M3

NORMALISATION_DIR = "normalisation"


def problem_data(problem) -> dict:
    """Everything that moves a problem's objective values over its design space, as JSON data
    (the constraint set and limits and the AHP weights do not: the sample is unfiltered)."""
    base = problem.base
    arm = {"tubes": [[t.label, t.length_m, t.section.outer_diameter_m, t.section.wall_thickness_m, t.material.key,
                      t.line_mass_kg_per_m] for t in base.tubes],
           "materials": {m.key: [m.density_kg_per_m3, m.youngs_modulus_pa, m.shear_modulus_pa, m.yield_strength_pa,
                                 m.relative_cost_per_kg] for m in base.catalogue},
           "joints": [[j.name, j.q_min_rad, j.q_max_rad, j.actuator_mass_kg, j.theta_offset_rad,
                       j.viscous_friction_nm_s_per_rad, j.coulomb_friction_nm] for j in base.joints],
           "head": [base.head_mass_kg, base.head_radius_m], "gravity": list(base.gravity_m_per_s2),
           "working_range_rad": base.working_range_rad}
    if base.actuator_density_kg_per_m3 != ACTUATOR_DENSITY_KG_PER_M3:  # absent at the default: its key stays
        arm["actuator_density_kg_per_m3"] = base.actuator_density_kg_per_m3
    layout = problem.evaluator.layout
    if not layout.straight_turret:  # a bent or offset turret row (absent for the default: its key stays)
        arm["turret_row"] = [layout.turret_a_m, layout.turret_alpha_rad]
    cfg = problem.evaluator.config
    space = problem.space
    return {"arm": arm, "model": {f.name: getattr(cfg, f.name) for f in dataclasses.fields(cfg)},
            "space": {"xl": space.xl.tolist(), "xu": space.xu.tolist(), "materials": space.segment_materials,
                      # which genes are fixed (absent when none: the default problem's key stays)
                      **({"fixed": list(space.fixed)} if space.fixed else {})},
            "objectives": [list(problem.objective_names), list(problem.objective_senses)],
            "sample": [problem.settings.samples, problem.settings.seed]}


def problem_fingerprint(problem) -> str:
    """16 hex digits of the SHA-256 of :func:`problem_data` (the model code is recorded beside it
    in the cache key, see :func:`cache_path`)."""
    text = json.dumps(problem_data(problem), sort_keys=True, default=list)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def cache_path(fingerprint: str) -> Path:
    """Where a problem's sample is cached: keyed by the problem and the model code."""
    return cache_dir() / NORMALISATION_DIR / f"{fingerprint}-{model_fingerprint()}.json"


def compute_normalisation(problem, fingerprint: str) -> Normalisation:
    """Sample the design space (``problem.settings.samples`` designs, seed ``problem.settings.seed``)."""
    X = problem.space.latin_hypercube(problem.settings.samples, problem.settings.seed)
    metrics, _ = problem.evaluate_metrics(X)
    names = problem.evaluator.metric_names
    objectives = metrics[:, [names.index(k) for k in problem.objective_names]]
    if not np.any(np.all(np.isfinite(objectives), axis=1)):
        raise SpecError(f"normalisation: no design of the {len(X)}-design sample has finite objectives")
    return Normalisation.from_sample(objectives, {"samples": problem.settings.samples, "seed": problem.settings.seed,
                                                  "model": model_fingerprint(), "problem": fingerprint,
                                                  "method": "scipy.stats.qmc.LatinHypercube"},
                                     problem.objective_names, problem.objective_senses)


def normalisation_for(problem, *, default_fingerprint: str | None = None) -> Normalisation:
    """The problem's sample: the shipped one for the default problem (``default_fingerprint``),
    else the cached one, computed and cached on first use."""
    fp = problem_fingerprint(problem)
    names, senses = tuple(problem.objective_names), tuple(problem.objective_senses)
    if fp == default_fingerprint:
        return load_normalisation(objectives=names, senses=senses, problem=fp)
    path = cache_path(fp)
    if path.exists():
        return load_normalisation(path, objectives=names, senses=senses, problem=fp)
    norm = compute_normalisation(problem, fp)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".tmp")
    with os.fdopen(fd, "w") as fh:  # write then rename: a reader never sees half a file
        json.dump(norm.to_json(), fh, indent=2)
    os.replace(tmp, path)
    return norm


__all__ = ["cache_path", "compute_normalisation", "normalisation_for", "problem_data", "problem_fingerprint"]
