"""The hybrid design space (paper Table 3): continuous geometry genes plus material genes.

Gene layout for an arm of ``S`` segments (the reference arm has 3)::

    length_mm_s, outer_diameter_mm_s, wall_thickness_mm_s   for s = 0..S-1   (continuous)
    joint_range_deg                                         (continuous)
    material_s                                              for s = 0..S-1   (categorical)

Bounds: lengths 820-1460 mm and diameters 110-245 mm as in Table 3, for every segment;
wall thickness 4-20 mm (the paper gives none: the usual range of hot-finished structural
tube walls for these diameters, EN 10210-2, and it always stays below the smallest outer
radius of 55 mm); joint range 25-170 deg (Table 3). Table 3's fourth gene, "material
strength 340-815 MPa", is a material choice in disguise: it becomes one categorical gene per
segment over the Table 1 catalogue (index into ``Catalogue.materials``).

A problem may fix continuous genes at the base arm's values (``fixed``, e.g.
``("joint_range_deg", "length_mm_2")``): they leave the gene vector, which keeps the order
above with those genes left out, so the optimisers see fewer variables; the evaluation still
receives the full design (:meth:`DesignSpace.expand`). A material is fixed by giving its
segment one choice.

The joint range is the angle the slew sweeps in one mixing stroke (see
:mod:`mixopt.evaluation.cycle`): a wider range does more mixing work per stroke (efficiency)
but raises speeds and inertial loads (actuator mass, torque, stress).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import cached_property

import numpy as np

from ..evaluation.evaluator import material_row
from ..spec.checks import SpecError
from ..spec.materials import Catalogue, Material
from ..spec.mixing_arm import MixingArmSpec

LENGTH_MM = (820.0, 1460.0)
DIAMETER_MM = (110.0, 245.0)
WALL_MM = (4.0, 20.0)
JOINT_RANGE_DEG = (25.0, 170.0)

#: the kinds of gene a problem declares: real-valued, ordered integer, unordered category
CONTINUOUS, INTEGER, CATEGORICAL = "continuous", "integer", "categorical"
#: every kind, in that order
KINDS = (CONTINUOUS, INTEGER, CATEGORICAL)


def repair_box(X, xl, xu, integrality) -> np.ndarray:
    """The nearest evaluable population: ``X`` clipped to ``[xl, xu]``, integer and
    categorical genes (``integrality``) rounded to the nearest value (half to even).

    What a library that proposes continuous values needs before ``evaluate``: categorical
    values ``k`` stand for ``choices[k - xl]``, so each category owns the interval
    ``[k - 0.5, k + 0.5]`` (widen an integer gene's box by 0.5 a side, a hair inside, to give
    the end categories full-width intervals).
    """
    xl, xu = np.asarray(xl, float), np.asarray(xu, float)
    integ = np.asarray(integrality, bool)
    X = np.clip(np.asarray(X, float), xl, xu)
    if integ.any():
        X[..., integ] = np.clip(np.rint(X[..., integ]), xl[integ], xu[integ])
    return X


@dataclass(frozen=True)
class DesignSpace:
    """Bounds, kinds and the mapping between gene vectors and arm specs.

    Parameters
    ----------
    base : MixingArmSpec - the baseline arm (its turret, joints and head stay fixed)
    segment_bounds : optional, per segment the ``(lo, hi)`` bounds of length_mm,
        outer_diameter_mm and wall_thickness_mm; default: the Table 3 ranges above for every segment
    range_bounds_deg : optional ``(lo, hi)`` of the joint-range gene; default ``JOINT_RANGE_DEG``
    materials : optional, per segment the catalogue keys its material gene chooses from (in
        catalogue order; value ``k`` is ``materials[s][k]``); default: the whole catalogue
    fixed : optional, names of continuous genes held at the base arm's values and left out
        of the gene vector (default: none)
    """

    base: MixingArmSpec
    segment_bounds: tuple | None = None
    range_bounds_deg: tuple[float, float] | None = None
    materials: tuple[tuple[str, ...], ...] | None = None
    fixed: tuple[str, ...] = ()

    def __post_init__(self):
        S = len(self.base.segments)
        for name, v in (("segment_bounds", self.segment_bounds), ("materials", self.materials)):
            if v is not None and len(v) != S:
                raise SpecError(f"design space {name} must hold one entry per segment ({S}), got {v!r}")
        if self.materials is not None:
            keys = list(self.base.catalogue.keys)
            for s, mats in enumerate(self.materials):
                if not mats or any(k not in keys for k in mats) or list(mats) != sorted(set(mats), key=keys.index):
                    raise SpecError(f"design space materials[{s}] must be distinct catalogue keys in catalogue order "
                                    f"({keys!r}), got {mats!r}")
        continuous = self._all_names[:3 * S + 1]
        wrong = [g for g in self.fixed if g not in continuous]
        if wrong or len(set(self.fixed)) != len(self.fixed):
            raise SpecError(f"design space fixed must name distinct continuous genes of {list(continuous)!r} (a "
                            f"material is fixed by giving its segment one choice), got {list(self.fixed)!r}")
        if len(self.fixed) == len(continuous):
            raise SpecError(f"design space fixed names every continuous gene; at least one must stay free, got "
                            f"{list(self.fixed)!r}")

    @property
    def n_seg(self) -> int:
        return len(self.base.segments)

    @property
    def catalogue(self) -> Catalogue:
        return self.base.catalogue

    @cached_property
    def segment_materials(self) -> tuple[tuple[str, ...], ...]:
        """Per segment: the catalogue keys its material gene chooses from."""
        if self.materials is None:
            return (tuple(self.catalogue.keys),) * self.n_seg
        return tuple(tuple(m) for m in self.materials)

    def material(self, s: int, value: float) -> Material:
        """The :class:`~mixopt.spec.materials.Material` of segment ``s`` at gene value ``value``."""
        return self.catalogue[self.segment_materials[s][int(round(value))]]

    @cached_property
    def _bounds(self) -> tuple[np.ndarray, np.ndarray]:
        segs = self.segment_bounds or ((LENGTH_MM, DIAMETER_MM, WALL_MM),) * self.n_seg
        rng = self.range_bounds_deg or JOINT_RANGE_DEG
        lo = [b[0] for seg in segs for b in seg] + [rng[0]] + [0.0] * self.n_seg
        hi = ([b[1] for seg in segs for b in seg] + [rng[1]]
              + [float(len(m) - 1) for m in self.segment_materials])
        free = self._free
        return np.array(lo, float)[free], np.array(hi, float)[free]

    @cached_property
    def _all_names(self) -> tuple[str, ...]:
        """Every gene of the layout, the fixed ones included."""
        geo = [f"{k}_{s}" for s in range(self.n_seg) for k in ("length_mm", "outer_diameter_mm", "wall_thickness_mm")]
        return tuple(geo + ["joint_range_deg"] + [f"material_{s}" for s in range(self.n_seg)])

    @cached_property
    def _free(self) -> np.ndarray:
        """Over the whole layout: True for a gene of the gene vector, False for a fixed one."""
        return _frozen(np.array([k not in self.fixed for k in self._all_names]))

    @cached_property
    def _fixed_values(self) -> np.ndarray:
        """The whole layout at the base arm (where the fixed genes take their values)."""
        return _frozen(self._encode_all(self.base))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(k for k in self._all_names if k not in self.fixed)

    @property
    def n_var(self) -> int:
        return 4 * self.n_seg + 1 - len(self.fixed)

    @property
    def n_continuous(self) -> int:
        return 3 * self.n_seg + 1 - len(self.fixed)

    def expand(self, X) -> np.ndarray:
        """Gene rows ``(n, n_var)`` -> rows of the whole layout ``(n, 4 S + 1)``, the fixed
        genes at the base arm's values (``X`` itself when nothing is fixed)."""
        X = np.asarray(X, float)
        if not self.fixed:
            return X
        full = np.broadcast_to(self._fixed_values, X.shape[:-1] + self._fixed_values.shape).copy()
        full[..., self._free] = X
        return full

    def full_continuous(self, values: list) -> list:
        """The continuous genes of the whole layout from the free ones ``values`` (any scalar
        type, e.g. CasADi symbols): the fixed ones are the base arm's floats."""
        it = iter(values)
        n = 3 * self.n_seg + 1
        return [next(it) if f else float(v) for f, v in zip(self._free[:n], self._fixed_values[:n])]

    @property
    def integrality(self) -> np.ndarray:
        """True for categorical (integer-valued) genes."""
        return np.arange(self.n_var) >= self.n_continuous

    @property
    def kinds(self) -> tuple[str, ...]:
        """Per gene: ``"continuous"`` (geometry, joint range) or ``"categorical"`` (materials)."""
        return tuple(CATEGORICAL if i else CONTINUOUS for i in self.integrality)

    @property
    def choices(self) -> tuple[tuple[str, ...] | None, ...]:
        """Per gene: the material keys a categorical gene chooses from (value k: ``keys[k]``), else None."""
        return (None,) * self.n_continuous + self.segment_materials

    def repair(self, X) -> np.ndarray:
        """Clip to the bounds and round the material genes (:func:`repair_box`)."""
        return repair_box(X, self._xl, self._xu, self._integrality)

    # the bounds as read-only arrays built once: check() runs on every evaluate call
    @cached_property
    def _xl(self) -> np.ndarray:
        return _frozen(self.xl)

    @cached_property
    def _xu(self) -> np.ndarray:
        return _frozen(self.xu)

    @cached_property
    def _integrality(self) -> np.ndarray:
        return _frozen(self.integrality)

    @cached_property
    def _tol(self) -> np.ndarray:
        return _frozen(1e-9 * np.maximum(1.0, np.abs(self.xu)))

    @cached_property
    def _material_table(self) -> np.ndarray:
        return _frozen(np.array([material_row(m) for m in self.catalogue]))

    @cached_property
    def _material_index(self) -> np.ndarray | None:
        """Per segment, gene value -> catalogue index (None: every segment takes the whole catalogue)."""
        if self.materials is None:
            return None
        keys = list(self.catalogue.keys)
        width = max(len(m) for m in self.segment_materials)
        return _frozen(np.array([[keys.index(m[min(k, len(m) - 1)]) for k in range(width)]
                                 for m in self.segment_materials]))

    @property
    def xl(self) -> np.ndarray:
        return self._bounds[0].copy()

    @property
    def xu(self) -> np.ndarray:
        return self._bounds[1].copy()

    # -- checks --------------------------------------------------------------------------
    def check(self, X) -> np.ndarray:
        """Validate a population ``(n_pop, n_var)``; raise naming the gene, row and value."""
        raw = np.asarray(X)
        if raw.dtype.kind not in "biuf":  # float() would parse "1300" silently
            odd = next((v for v in raw.flat if not isinstance(v, (int, float, np.number))), None)
            if odd is not None:
                raise SpecError(f"population must hold numbers (genes {list(self.names)}), got an array of "
                                f"{raw.dtype} holding {odd!r}")
        X = np.asarray(raw, dtype=float)
        if X.ndim != 2 or X.shape[1] != self.n_var:
            raise SpecError(f"population must have shape (n_pop, {self.n_var}) with genes {list(self.names)}, "
                            f"got shape {np.shape(X)}")
        bad = ~np.isfinite(X)
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise SpecError(f"gene {self.names[c]!r} (column {c}) of design {r} must be finite, got {X[r, c]:g}")
        xl, xu, tol = self._xl, self._xu, self._tol
        for mask, word, bound in ((X < xl - tol, "below its lower", xl), (X > xu + tol, "above its upper", xu)):
            if mask.any():
                r, c = np.argwhere(mask)[0]
                raise SpecError(f"gene {self.names[c]!r} (column {c}) of design {r} is {word} bound "
                                f"{bound[c]:g}: got {X[r, c]:g}")
        mats = X[:, self._integrality]
        frac = np.abs(mats - np.round(mats)) > 1e-9
        if frac.any():
            r, c = np.argwhere(frac)[0]
            mats = self.segment_materials[c]
            c += self.n_continuous
            raise SpecError(f"gene {self.names[c]!r} (column {c}) of design {r} must be an integer material index "
                            f"in [0, {len(mats) - 1}] ({list(mats)}), got {X[r, c]:g}")
        return X

    # -- mapping -------------------------------------------------------------------------
    def to_evaluation(self, X: np.ndarray, *, checked: bool = False) -> np.ndarray:
        """Gene rows -> evaluation-layer design rows (SI units, material properties).

        ``checked=True``: ``X`` has passed :meth:`check` already (skip the second check). The
        gradient model writes the same mapping in CasADi (:func:`mixopt.problem.graph.parts`,
        where the one-ulp difference of its joint range is explained);
        ``tests/test_score_mappings.py`` holds the two together.
        """
        X = self.expand(X if checked else self.check(X))
        S = self.n_seg
        geo = X[:, :3 * S] / 1e3
        rng = np.radians(X[:, 3 * S:3 * S + 1])
        table = self._material_table
        idx = np.round(X[:, 3 * S + 1:]).astype(int)
        if self._material_index is not None:
            idx = self._material_index[np.arange(S), idx]
        mats = table[idx].reshape(len(X), idx.shape[1] * table.shape[1])
        return np.hstack([geo, rng, mats])

    def encode(self, arm: MixingArmSpec) -> np.ndarray:
        """An arm's gene vector (its materials must be in this space's choices, its fixed genes
        at the base arm's values)."""
        x = self._encode_all(arm)
        if self.fixed:
            off = ~self._free & ~np.isclose(x, self._fixed_values, rtol=1e-12, atol=0.0)
            if off.any():
                i = int(np.argmax(off))
                raise SpecError(f"gene {self._all_names[i]!r} is fixed at {self._fixed_values[i]:g} in this design "
                                f"space, the arm has {x[i]:g}")
        return x[self._free]

    def _encode_all(self, arm: MixingArmSpec) -> np.ndarray:
        geo = [v for t in arm.segments for v in (t.length_m * 1e3, t.section.outer_diameter_m * 1e3,
                                                 t.section.wall_thickness_m * 1e3)]
        mats = []
        for s, t in enumerate(arm.segments):
            if t.material.key not in self.segment_materials[s]:
                raise SpecError(f"segment {s} ({t.label}) is of {t.material.key!r}, not one of this design space's "
                                f"choices {list(self.segment_materials[s])!r}")
            mats.append(float(self.segment_materials[s].index(t.material.key)))
        return np.array(geo + [math.degrees(arm.working_range_rad)] + mats)

    def decode(self, x) -> MixingArmSpec:
        """A gene vector's arm (turret, joints, head from the base arm)."""
        x = self.expand(self.check(np.asarray(x, dtype=float)[None, :]))[0]
        arm = self.base
        S = self.n_seg
        for s in range(S):
            arm = arm.replace_segment(s, length_m=x[3 * s] / 1e3, outer_diameter_m=x[3 * s + 1] / 1e3,
                                      wall_thickness_m=x[3 * s + 2] / 1e3,
                                      material=self.material(s, x[3 * S + 1 + s]))
        return replace(arm, working_range_rad=math.radians(x[3 * S]))

    def latin_hypercube(self, n: int, seed: int) -> np.ndarray:
        """A Latin hypercube sample (scipy ``qmc``) of the space; material genes by floor."""
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=self.n_var, rng=np.random.default_rng(seed)).random(n)
        X = self.xl + u * (self.xu - self.xl)
        k = np.array([len(m) for m in self.segment_materials], float)
        X[:, self.integrality] = np.minimum(np.floor(u[:, self.integrality] * k), k - 1)
        return X


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a
