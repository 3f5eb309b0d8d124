"""Small validators shared by the spec dataclasses.

Every check raises :class:`SpecError` (a ``ValueError``) whose message names the field
and repeats the offending value, so a user can find the bad line of a config file.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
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


def matrix3(field: str, value: object) -> tuple[tuple[float, float, float], ...]:
    arr = np.asarray(value, dtype=object)
    if arr.shape == (6,):  # (ixx, iyy, izz, ixy, ixz, iyz)
        ixx, iyy, izz, ixy, ixz, iyz = (finite(f"{field}[{i}]", v) for i, v in enumerate(arr))
        return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    if arr.shape != (3, 3):
        raise SpecError(f"{field} must be a 3x3 matrix or (ixx, iyy, izz, ixy, ixz, iyz), got {value!r}")
    c = [[finite(f"{field}[{i}][{j}]", arr[i, j]) for j in range(3)] for i in range(3)]
    return tuple((r[0], r[1], r[2]) for r in c)


def inertia_tensor(field: str, value: object) -> tuple[tuple[float, float, float], ...]:
    """A physical rotational inertia: symmetric, positive definite, triangle inequality."""
    m = matrix3(field, value)
    a = np.array(m)
    scale = max(np.abs(a).max(), 1e-300)
    if np.abs(a - a.T).max() > 1e-9 * scale:
        raise SpecError(f"{field} must be symmetric, got {m!r}")
    eig = np.linalg.eigvalsh(a)
    if eig.min() <= 1e-12 * scale:
        raise SpecError(f"{field} must be positive definite (eigenvalues {eig.tolist()!r}), got {m!r}")
    if 2.0 * eig.max() > eig.sum() * (1.0 + 1e-9):
        raise SpecError(
            f"{field} breaks the triangle inequality of principal moments "
            f"(eigenvalues {eig.tolist()!r}): no rigid body has it, got {m!r}"
        )
    return m


def one_of(field: str, value: _T, choices: Sequence[_T]) -> _T:
    if value not in choices:
        raise SpecError(f"{field} must be one of {list(choices)!r}, got {value!r}")
    return value
