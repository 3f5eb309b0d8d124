"""The problem file: everything about one design problem, as a frozen, validated :class:`ProblemSpec`.

A problem file (TOML, ``kind = "problem"``) holds::

    kind = "problem"
    name = "my mixing arm"
    arm = "my_arm.toml"            # a tube-level arm file (relative to this file), or an inline [arm] table
    model = "my_model.toml"        # optional: evaluation-model constants (default: the shipped model.toml)
    gravity_m_per_s2 = [0, 0, -9.81]   # optional: overrides the arm file's

    [design]                       # gene bounds, for every segment (lengths in mm, range in deg)
    length_mm = [820, 1460]
    outer_diameter_mm = [110, 245]
    wall_thickness_mm = [4, 20]
    joint_range_deg = [25, 170]
    materials = ["Q345", "Q460"]   # optional: the material choices (default: the whole catalogue)
    fixed = ["joint_range_deg", "length_mm_2"]   # optional: genes held at the base arm's values
                                   # (continuous genes; a material is fixed by giving one choice)
    [[design.segment]]             # optional, one per segment, in order: per-segment bounds and choices
    length_mm = [1000, 1400]

    [cycle] / [load] / [envelope] / [drive] / [constraints] / [calibration]
                                   # optional overrides of the model file's sections (same keys)

    [[objective]]                  # one per objective, chosen from the evaluation's metrics
    metric = "mass_kg"
    sense = "min"                  # optional: the metric table's sense, repeated for the reader
    criterion = "mass"             # optional: the AHP row's label (default: the table's short name)

    [ahp]                          # pairwise comparison of the objectives, upper triangle by rows
    upper_triangle = [[1.5, 1.0, 1.5], [1.5, 1.0], [1.5]]

    [constraint_set]
    use = ["torque_limit", "overload", "joint_speed", "safety_factor", "deflection",
           "natural_frequency", "material_cost", "reach", "tip_height"]   # default: all of CONSTRAINT_FAMILIES

    [normalisation]                # the Latin hypercube sample that anchors the min-max scores
    samples = 2000
    seed = 20240601

An objective's facts (its sense, how it aggregates over the working envelope, its unit and
labels) are its metric's, from the metric table (``mixopt.spec.metrics``): a file may
repeat the sense, and one that contradicts the table is refused.

The spec checks what it can know (types, bounds, metrics and senses against the table,
families, a consistent AHP matrix); the problem layer (:func:`mixopt.problem.load_problem`)
checks the metric names and the model overrides against the evaluation model when it builds
the problem (a family member such as ``peak_torque_nm_7`` exists only on an arm with that
joint), still at load time.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from importlib import resources
from pathlib import Path
from typing import Any

from .checks import SpecError, finite, vector
from .checks import check_keys as _check_keys
from .checks import named_source as _named
from .config import mixing_arm_from_dict
from .constants import AHP_MAX_RATIO
from .metrics import SENSE_WORDS, facts, is_metric, metric_table, metrics_path
from .mixing_arm import MixingArmSpec

#: the constraint families of the mixing-arm evaluation, each ``g <= 0`` feasible:
#: ``torque_limit`` (rated torque within the largest drive), ``overload`` (peak within rated),
#: ``joint_speed``, ``safety_factor`` (von Mises), ``deflection`` (tool load, worst direction),
#: ``natural_frequency`` (f1 above the cycle's harmonics), ``material_cost`` (budget),
#: ``reach`` and ``tip_height`` (the tool in the pan at the nominal pose). Their limits are the
#: ``[constraints]`` keys of the model file.
CONSTRAINT_FAMILIES = ("torque_limit", "overload", "joint_speed", "safety_factor", "deflection", "natural_frequency",
                       "material_cost", "reach", "tip_height")
#: the continuous genes per segment, then the one joint-range gene; their bound keys
SEGMENT_GENES = ("length_mm", "outer_diameter_mm", "wall_thickness_mm")
RANGE_GENE = "joint_range_deg"
#: model-file sections a problem may override
MODEL_SECTIONS = ("cycle", "load", "envelope", "drive", "constraints", "calibration")
_TOP_KEYS = {"kind", "name", "arm", "model", "gravity_m_per_s2", "design", "objective", "ahp", "constraint_set",
             "normalisation", *MODEL_SECTIONS}


@dataclass(frozen=True, slots=True)
class Objective:
    metric: str
    sense: int  # +1 larger is better, -1 smaller is better
    criterion: str


@dataclass(frozen=True, slots=True)
class SegmentGenes:
    """Bounds ``(lo, hi)`` of one segment's genes and its material choices (catalogue keys)."""

    length_mm: tuple[float, float]
    outer_diameter_mm: tuple[float, float]
    wall_thickness_mm: tuple[float, float]
    materials: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class ProblemSpec:
    """One design problem. Build with :func:`load_problem_spec` or :func:`problem_spec_from_dict`."""

    name: str
    arm: MixingArmSpec
    segments: tuple[SegmentGenes, ...]
    joint_range_deg: tuple[float, float]
    objectives: tuple[Objective, ...]
    ahp_upper_triangle: tuple[tuple[float, ...], ...]
    constraint_families: tuple[str, ...]
    model_path: str | None  # None: the shipped model.toml
    model_overrides: tuple[tuple[str, tuple[tuple[str, object], ...]], ...]  # (section, ((key, value), ...))
    normalisation_samples: int
    normalisation_seed: int
    source: str = "<dict>"
    #: continuous genes held at the base arm's values (``[design] fixed``), in layout order
    fixed_genes: tuple[str, ...] = ()

    @property
    def objective_names(self) -> tuple[str, ...]:
        return tuple(o.metric for o in self.objectives)

    @property
    def senses(self) -> tuple[int, ...]:
        return tuple(o.sense for o in self.objectives)

    @property
    def criteria(self) -> tuple[str, ...]:
        return tuple(o.criterion for o in self.objectives)


#: the physical range of each gene's bounds (unit of the key): a bound outside it is no tube
#: or sweep a machine has, and every design of the box would fail to evaluate
GENE_RANGES = {"length_mm": (1.0, 1e7), "outer_diameter_mm": (1.0, 1e5), "wall_thickness_mm": (0.01, 5e4),
               RANGE_GENE: (0.1, 360.0)}


def _bounds(field: str, value: object) -> tuple[float, float]:
    lo, hi = vector(field, value, 2)
    if not lo < hi:
        raise SpecError(f"{field} must be [low, high] with low < high (did you swap the limits?), got {value!r}")
    if lo <= 0:
        raise SpecError(f"{field} must be positive, got {value!r}")
    least, most = GENE_RANGES[field.rsplit(".", 1)[-1]]
    if lo < least or hi > most:
        unit = field.rsplit("_", 1)[-1]
        raise SpecError(f"{field} must lie within [{least:g}, {most:g}] {unit} (no machine's tube or sweep lies "
                        f"outside: a typo in the exponent?), got {value!r}")
    return lo, hi


def _tube_bounds(where: str, bounds: dict[str, tuple[float, float]]) -> None:
    """Every tube of the box must be a tube: the thickest wall below the smallest outer radius."""
    t_hi, d_lo = bounds["wall_thickness_mm"][1], bounds["outer_diameter_mm"][0]
    if t_hi >= d_lo / 2:
        raise SpecError(f"{where}.wall_thickness_mm = {list(bounds['wall_thickness_mm'])!r} must stay below the "
                        f"smallest outer radius, {d_lo / 2:g} mm ({where}.outer_diameter_mm starts at {d_lo:g}): "
                        "the thickest wall on the thinnest tube is no tube")


def _arm_file(path: Path) -> dict[str, Any]:
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:  # its line and column are the arm file's: name it
        raise SpecError(f"arm file {str(path)!r} is not valid TOML: {e}") from None
    except (OSError, UnicodeDecodeError) as e:
        raise SpecError(f"cannot read the arm file {str(path)!r}: {getattr(e, 'strerror', None) or e}") from None


def load_problem_spec(path: str | Path) -> ProblemSpec:
    """Load a problem file (see the module docstring)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as e:
        raise SpecError(f"{path}: not valid TOML: {e}") from None
    except OSError as e:
        raise SpecError(f"problem file {str(path)!r} cannot be read: {e.strerror}") from None
    except UnicodeDecodeError as e:
        raise SpecError(f"problem file {str(path)!r} is not UTF-8 text ({e})") from None
    return problem_spec_from_dict(data, source=str(path), base=path.parent)


def problem_spec_from_dict(data: dict[str, Any], *, source: str = "<dict>", base: Path | None = None) -> ProblemSpec:
    """A :class:`ProblemSpec` from parsed TOML; every error names ``source`` and the field."""
    with _named(source):
        return _problem(data, source, base or Path("."))


def _problem(data: dict[str, Any], source: str, base: Path) -> ProblemSpec:
    if data.get("kind") in ("mixing_arm", "dh") or ("kind" not in data and {"link", "segment"} & set(data)):
        raise SpecError(f"this is an arm file (kind = {data.get('kind', 'dh')!r}), not a problem file: a problem file "
                        "has kind = \"problem\" and names its arm (arm = \"<arm file>\"), see "
                        "mixopt/spec/data/pump_boom_problem.toml")
    _check_keys(source, data, _TOP_KEYS, {"kind", "arm", "objective", "ahp"})
    if data["kind"] != "problem":
        raise SpecError(f"kind must be 'problem' in a problem file, got {data['kind']!r}")
    arm_field = data["arm"]
    if isinstance(arm_field, str):
        arm_path = base / arm_field
        arm = mixing_arm_from_dict(_arm_file(arm_path), source=str(arm_path), base=arm_path.parent)
    elif isinstance(arm_field, dict):
        arm = mixing_arm_from_dict(arm_field, source=f"{source} [arm]", base=base)
    else:
        raise SpecError(f"arm must be a path to a mixing-arm file or an inline [arm] table, got {arm_field!r}")
    if "gravity_m_per_s2" in data:
        gx, gy, gz = vector("gravity_m_per_s2", data["gravity_m_per_s2"], 3)
        arm = replace(arm, gravity_m_per_s2=(gx, gy, gz))
    catalogue_keys = tuple(arm.catalogue.keys)

    design = data.get("design", {})
    _check_keys("design", design, {*SEGMENT_GENES, RANGE_GENE, "materials", "segment", "fixed"},
                {*SEGMENT_GENES, RANGE_GENE})
    rows = design.get("segment", [{}] * len(arm.segments))
    if not isinstance(rows, list) or len(rows) != len(arm.segments):
        raise SpecError(f"design.segment must hold one table per segment of the arm ({len(arm.segments)}), got {rows!r}")

    def materials(field: str, value: object) -> tuple[str, ...]:
        if not isinstance(value, list) or not value or not all(isinstance(v, str) for v in value) \
                or len(set(value)) != len(value):
            raise SpecError(f"{field} must be a non-empty list of distinct catalogue keys, got {value!r}")
        unknown = [k for k in value if k not in catalogue_keys]
        if unknown:
            raise SpecError(f"{field} names unknown materials {unknown!r}; the catalogue has {list(catalogue_keys)!r}")
        # catalogue order, so a gene's value k is the k-th of the choices whatever the file's order
        return tuple(k for k in catalogue_keys if k in value)

    default_mats = materials("design.materials", design["materials"]) if "materials" in design else catalogue_keys
    segments = []
    for s, row in enumerate(rows):
        where = f"design.segment[{s}]"
        _check_keys(where, row, {*SEGMENT_GENES, "materials"})
        bounds = {g: _bounds(f"{where}.{g}" if g in row else f"design.{g}", row.get(g, design[g])) for g in SEGMENT_GENES}
        _tube_bounds(where if {"wall_thickness_mm", "outer_diameter_mm"} & set(row) else "design", bounds)
        mats = materials(f"{where}.materials", row["materials"]) if "materials" in row else default_mats
        segments.append(SegmentGenes(**bounds, materials=mats))
    joint_range = _bounds(f"design.{RANGE_GENE}", design[RANGE_GENE])
    fixed = _fixed_genes(design.get("fixed", []), len(arm.segments))

    objectives = data["objective"]
    if not isinstance(objectives, list) or not objectives:
        raise SpecError(f"expected one or more [[objective]] tables, got {objectives!r}")
    objs = _objectives(objectives)

    ahp_table = data["ahp"]
    _check_keys("ahp", ahp_table, {"upper_triangle"}, {"upper_triangle"})
    tri = ahp_table["upper_triangle"]
    n = len(objs)
    if not isinstance(tri, list) or [len(r) if isinstance(r, list) else None for r in tri] != list(range(n - 1, 0, -1)):
        raise SpecError(f"ahp.upper_triangle must have rows of lengths {list(range(n - 1, 0, -1))} for {n} objectives, "
                        f"got {tri!r}")
    upper = tuple(tuple(finite(f"ahp.upper_triangle[{i}][{j}]", v) for j, v in enumerate(r)) for i, r in enumerate(tri))
    bad = [(i, j, v) for i, r in enumerate(upper) for j, v in enumerate(r) if v <= 0]
    if bad:
        raise SpecError(f"ahp.upper_triangle entries must be > 0 (importance ratios), got {bad[0][2]!r} at "
                        f"[{bad[0][0]}][{bad[0][1]}]")
    bad = [(i, j, v) for i, r in enumerate(upper) for j, v in enumerate(r) if not 1 / AHP_MAX_RATIO <= v <= AHP_MAX_RATIO]
    if bad:
        raise SpecError(f"ahp.upper_triangle[{bad[0][0]}][{bad[0][1]}] must be an importance ratio within "
                        f"[{1 / AHP_MAX_RATIO:g}, {AHP_MAX_RATIO:g}] (Saaty's scale: 1/9 to 9), got {bad[0][2]!r}")

    cset = data.get("constraint_set", {})
    _check_keys("constraint_set", cset, {"use"})
    use = cset.get("use", list(CONSTRAINT_FAMILIES))
    if not isinstance(use, list) or not use or any(u not in CONSTRAINT_FAMILIES for u in use) or len(set(use)) != len(use):
        raise SpecError(f"constraint_set.use must be a non-empty list of distinct families from "
                        f"{list(CONSTRAINT_FAMILIES)!r}, got {use!r}")
    families = tuple(f for f in CONSTRAINT_FAMILIES if f in use)

    model_path = None
    if "model" in data:
        model_path = str(base / data["model"])
        if not Path(model_path).is_file():
            raise SpecError(f"model = {data['model']!r}: no file at {model_path!r}")
    overrides = []
    for sec in MODEL_SECTIONS:
        if sec in data:
            if not isinstance(data[sec], dict):
                raise SpecError(f"[{sec}] must be a table of model-file keys, got {data[sec]!r}")
            overrides.append((sec, tuple(sorted((k, _freeze(v)) for k, v in data[sec].items()))))

    norm = data.get("normalisation", {})
    _check_keys("normalisation", norm, {"samples", "seed"})
    samples, seed = norm.get("samples", 2000), norm.get("seed", 20240601)
    for field, v, lo in (("normalisation.samples", samples, 10), ("normalisation.seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise SpecError(f"{field} must be an integer >= {lo}, got {v!r}")
    return ProblemSpec(str(data.get("name", Path(source).stem)), arm, tuple(segments), joint_range, tuple(objs), upper,
                       families, model_path, tuple(overrides), samples, seed, source, fixed)


def _objectives(rows: list[Any]) -> list[Objective]:
    """The ``[[objective]]`` tables: metrics of the metric table, each taking the table's sense
    (a ``sense`` the file gives must agree) and, unless the file names one, its short name as
    the AHP criterion."""
    for i, row in enumerate(rows):
        _check_keys(f"objective[{i}]", row, {"metric", "sense", "criterion"}, {"metric"})
        if "sense" in row and (not isinstance(row["sense"], str) or row["sense"] not in SENSE_WORDS):
            raise SpecError(f"objective[{i}].sense must be 'min' or 'max', got {row['sense']!r}")
        if not isinstance(row["metric"], str):
            raise SpecError(f"objective[{i}].metric must be a metric name, got {row['metric']!r}")
        if "criterion" in row and (not isinstance(row["criterion"], str) or not row["criterion"]):
            raise SpecError(f"objective[{i}].criterion must be a non-empty string, got {row['criterion']!r}")
    names = [row["metric"] for row in rows]
    unknown = [k for k in names if not is_metric(k)]
    if unknown:
        raise SpecError(f"objective metrics {unknown!r} are not metrics of the evaluation: the metric table "
                        f"({metrics_path().name}) has no entry for them; it has {[m.name for m in metric_table()]}")
    if len(set(names)) != len(names):
        raise SpecError(f"objective metrics must be distinct, got {names!r}")
    objs = []
    for i, row in enumerate(rows):
        metric = facts(row["metric"])
        if "sense" in row and SENSE_WORDS[row["sense"]] != metric.sense:
            raise SpecError(f"objective[{i}].sense = {row['sense']!r} contradicts the metric table: "
                            f"{metric.name} is {metric.sense_word}imised ({metrics_path().name} gives each "
                            f"metric's sense with its reason); write sense = {metric.sense_word!r} or leave it out")
        objs.append(Objective(metric.name, metric.sense, row.get("criterion", metric.short)))
    return objs


def _fixed_genes(value: object, n_seg: int) -> tuple[str, ...]:
    """``design.fixed``: distinct continuous gene names, returned in gene-layout order."""
    layout = [f"{g}_{s}" for s in range(n_seg) for g in SEGMENT_GENES] + [RANGE_GENE]
    if not isinstance(value, list) or any(not isinstance(v, str) for v in value) or len(set(value)) != len(value):
        raise SpecError(f"design.fixed must be a list of distinct gene names, got {value!r}")
    materials = [v for v in value if v.startswith("material_")]
    if materials:
        raise SpecError(f"design.fixed names material genes {materials!r}: fix a material by giving its segment one "
                        "choice (design.segment[s].materials = [\"<key>\"])")
    unknown = [v for v in value if v not in layout]
    if unknown:
        raise SpecError(f"design.fixed names unknown genes {unknown!r}; the continuous genes of this "
                        f"{n_seg}-segment arm are {layout!r}")
    if len(value) == len(layout):
        raise SpecError(f"design.fixed names every continuous gene; at least one must stay free, got {value!r}")
    return tuple(g for g in layout if g in value)


def _freeze(v: object) -> object:
    # TOML arrays (lists) become tuples, at any depth: the frozen spec holds no mutable value
    return tuple(_freeze(x) for x in v) if isinstance(v, list) else v


DEFAULT_PROBLEM_FILE = "mixing_arm_problem.toml"


def default_problem_path() -> Path:
    """The shipped default problem file (the paper's mixing-arm problem)."""
    return Path(str(resources.files("mixopt.spec.data").joinpath(DEFAULT_PROBLEM_FILE)))


def default_problem_spec() -> ProblemSpec:
    return load_problem_spec(default_problem_path())


#: the problems shipped with the package, by name
SHIPPED_PROBLEMS = {"mixing_arm": DEFAULT_PROBLEM_FILE, "pump_boom": "pump_boom_problem.toml"}


def shipped_problem_path(name: str) -> Path:
    """The path of a shipped problem file: ``"mixing_arm"`` (the default) or ``"pump_boom"``."""
    if name not in SHIPPED_PROBLEMS:
        raise SpecError(f"shipped problem must be one of {sorted(SHIPPED_PROBLEMS)!r}, got {name!r}")
    return Path(str(resources.files("mixopt.spec.data").joinpath(SHIPPED_PROBLEMS[name])))


__all__ = ["CONSTRAINT_FAMILIES", "DEFAULT_PROBLEM_FILE", "Objective", "ProblemSpec", "SegmentGenes",
           "SHIPPED_PROBLEMS", "default_problem_path", "default_problem_spec", "load_problem_spec",
           "problem_spec_from_dict", "shipped_problem_path"]
