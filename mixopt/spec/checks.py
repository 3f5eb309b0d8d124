"""Small validators shared by the spec dataclasses.

Every check raises :class:`SpecError` (a ``ValueError``) whose message names the field
and repeats the offending value, so a user can find the bad line of a config file.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence, Set
from contextlib import contextmanager
from typing import TypeVar

import numpy as np

_T = TypeVar("_T")


class SpecError(ValueError):
    """A configuration or design value is invalid; the message names field and value."""


def finite(field: str, value: object) -> float:
    # float() would turn True into 1.0 and "10" into 10.0: a config typo (``mass_kg = true``,
    # a quoted number) must be an error, not a silent value
    if isinstance(value, (bool, np.bool_, str, bytes)):
        raise SpecError(f"{field} must be a number, got {value!r} ({type(value).__name__})")
    try:
        x = float(value)  # type: ignore[arg-type]  # any object: float() is the check
    except (TypeError, ValueError):
        raise SpecError(f"{field} must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise SpecError(f"{field} must be finite, got {value!r}")
    return x


#: magnitudes beyond any machine this package describes, per unit: a value past one is a typo
#: (an exponent too many) and would overflow the dynamics silently (a link of 1e308 kg gives
#: G = NaN, an ``a_m`` of 1e308 gives G = inf); well inside float range for every product the
#: model forms (mass x length^2 x gravity)
MAGNITUDE_LIMITS = {"m": 1e4, "kg": 1e9, "kg m^2": 1e17}


def bounded(field: str, value: object, unit: str) -> float:
    """:func:`finite`, and within +- :data:`MAGNITUDE_LIMITS` ``[unit]``."""
    x = finite(field, value)
    limit = MAGNITUDE_LIMITS[unit]
    if abs(x) > limit:
        raise SpecError(f"{field} must be within +-{limit:g} {unit} (larger than any machine this package "
                        f"describes: a typo in the exponent?), got {value!r}")
    return x


def positive(field: str, value: object) -> float:
    x = finite(field, value)
    if x <= 0.0:
        raise SpecError(f"{field} must be > 0, got {value!r}")
    return x


def non_negative(field: str, value: object) -> float:
    x = finite(field, value)
    if x < 0.0:
        raise SpecError(f"{field} must be >= 0, got {value!r}")
    return x


def vector(field: str, value: object, size: int) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=object)
    if arr.shape != (size,):
        raise SpecError(f"{field} must have shape ({size},), got {value!r}")
    return tuple(finite(f"{field}[{i}]", v) for i, v in enumerate(arr))


#: the named keys of an inertia tensor (about the COM, link axes); the products are the
#: tensor's off-diagonal entries, ``ixy = I[0, 1]`` (the URDF and MuJoCo convention, no sign flip)
INERTIA_KEYS = ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")


def _row3(field: str, arr: np.ndarray, i: int) -> tuple[float, float, float]:
    # row i of a 3x3 object array, each entry checked (unpacked so its length is in the type)
    x, y, z = (finite(f"{field}[{i}][{j}]", arr[i, j]) for j in range(3))
    return (x, y, z)


def matrix3(field: str, value: object) -> tuple[tuple[float, float, float], ...]:
    """A 3x3 matrix from a nested sequence, or from a table of the named :data:`INERTIA_KEYS`.

    A flat 6-vector is accepted only when its three products are zero: toolboxes order them
    differently (``ixy, ixz, iyz`` here and in URDF; ``Ixy, Iyz, Ixz`` in Robotics Toolbox),
    so a copied vector with non-zero products would load silently wrong.
    """
    if isinstance(value, dict):
        extra = sorted(set(value) - set(INERTIA_KEYS))
        missing = [k for k in INERTIA_KEYS[:3] if k not in value]
        if extra or missing:
            raise SpecError(f"{field} takes the keys {list(INERTIA_KEYS)!r} (products default to 0); "
                            f"unknown {extra!r}, missing {missing!r}, got {value!r}")
        ixx, iyy, izz, ixy, ixz, iyz = (finite(f"{field}.{k}", value.get(k, 0.0)) for k in INERTIA_KEYS)
        return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    arr = np.asarray(value, dtype=object)
    if arr.shape == (6,):
        ixx, iyy, izz, *products = (finite(f"{field}[{i}]", v) for i, v in enumerate(arr))
        if any(products):
            raise SpecError(
                f"{field}: a flat 6-vector with products of inertia is ambiguous (here and in URDF the order "
                f"is ixx, iyy, izz, ixy, ixz, iyz; Robotics Toolbox uses Ixx, Iyy, Izz, Ixy, Iyz, Ixz): give "
                f"named keys {{ixx = .., iyy = .., izz = .., ixy = .., ixz = .., iyz = ..}} or a 3x3 matrix, "
                f"got {value!r}")
        return ((ixx, 0.0, 0.0), (0.0, iyy, 0.0), (0.0, 0.0, izz))
    if arr.shape != (3, 3):
        raise SpecError(f"{field} must be a 3x3 matrix, a table of {list(INERTIA_KEYS)!r}, or a diagonal "
                        f"(ixx, iyy, izz, 0, 0, 0), got {value!r}")
    return tuple(_row3(field, arr, i) for i in range(3))


def inertia_tensor(field: str, value: object, *, massless: bool = False) -> tuple[tuple[float, float, float], ...]:
    """A physical rotational inertia: symmetric, positive semi-definite, triangle inequality.

    Semi-definite, not definite: a thin rod has a zero moment about its axis, a point mass none
    at all. ``massless``: the
    body has no mass, so its inertia must be zero (a massless link is a pure frame).
    """
    m = matrix3(field, value)
    a = np.array(m)
    if massless:
        if np.any(a != 0.0):
            raise SpecError(f"{field} must be zero for a massless link (mass_kg = 0), got {m!r}")
        return m
    scale = max(np.abs(a).max(), 1e-300)
    if np.abs(a - a.T).max() > 1e-9 * scale:
        raise SpecError(f"{field} must be symmetric, got {m!r}")
    eig = np.linalg.eigvalsh(a)
    if eig.min() < -1e-12 * scale:
        raise SpecError(f"{field} must be positive semi-definite (eigenvalues {eig.tolist()!r}), got {m!r}")
    if 2.0 * eig.max() > eig.sum() * (1.0 + 1e-9):
        raise SpecError(
            f"{field} breaks the triangle inequality of principal moments "
            f"(eigenvalues {eig.tolist()!r}): no rigid body has it, got {m!r}"
        )
    return m


def rotation(field: str, value: object) -> tuple[tuple[float, float, float], ...]:
    """A proper rotation matrix (orthonormal, determinant +1)."""
    arr = np.asarray(value, dtype=object)
    if arr.shape != (3, 3):
        raise SpecError(f"{field} must be a 3x3 rotation matrix, got {value!r}")
    m = tuple(_row3(field, arr, i) for i in range(3))
    a = np.array(m)
    if np.abs(a @ a.T - np.eye(3)).max() > 1e-9 or np.linalg.det(a) < 0:
        raise SpecError(f"{field} must be a rotation matrix (orthonormal, det +1), got {m!r}")
    return m


def one_of(field: str, value: _T, choices: Sequence[_T]) -> _T:
    if value not in choices:
        raise SpecError(f"{field} must be one of {list(choices)!r}, got {value!r}")
    return value


def check_keys(where: str, table: object, allowed: Set[str], required: Set[str] = frozenset()) -> None:
    """A config table's keys: no unknown ones (a typo must not be ignored), none missing."""
    if not isinstance(table, dict):
        raise SpecError(f"{where} must be a table, got {table!r}")
    extra = set(table) - set(allowed)
    if extra:
        raise SpecError(f"{where} has unknown fields {sorted(extra)!r}; allowed: {sorted(allowed)!r}")
    missing = set(required) - set(table)
    if missing:
        raise SpecError(f"{where} lacks required fields {sorted(missing)!r}")


@contextmanager
def named_source(source: str) -> Iterator[None]:
    """Prefix the file to a field error that does not name it yet (checks deep in the spec
    classes know the field, not the file)."""
    try:
        yield
    except SpecError as e:
        if str(e).startswith(f"{source}: "):
            raise
        raise SpecError(f"{source}: {e}") from None
