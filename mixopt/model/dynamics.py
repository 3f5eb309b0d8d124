"""Numeric front end of the symbolic dynamics: numpy in, numpy out, batched.

:class:`TopologyFunctions` holds the compiled (or interpreted) functions of one topology
(number of joints); :class:`ArmDynamics` binds them to one arm's parameter vector. Shapes:
a single state is ``(n,)``; a batch of ``N`` samples is ``(n, N)`` (one column a sample).
Batches go through ``Function.map`` in a single call, so Python costs one call per batch.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from functools import cache
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np
from numpy.typing import ArrayLike

from ..spec.arm import ArmSpec
from ..spec.checks import SpecError
from . import compiled as _compiled
from . import symbolic

FUNCTION_NAMES = tuple(symbolic.SIGNATURES)
SOURCES = (Path(symbolic.__file__), Path(_compiled.__file__), Path(symbolic.__file__).parents[1] / "spec" / "arm.py")


class TopologyFunctions:
    """The named functions of an ``n``-joint revolute arm, each built on first use.

    Parameters
    ----------
    n : int
        Number of joints.
    compiled : bool
        True: C code generated, compiled and cached on disk (see :mod:`mixopt.model.compiled`),
        one library per function. False: CasADi's SX virtual machine (no compiler needed, slower).

    ``self[name]`` is a batched callable (see :class:`mixopt.model.compiled.BatchedFunction`);
    :func:`symbolic_functions` gives the ``casadi.Function`` objects for use in other graphs. A
    function is derived (and compiled) only when first asked for: the Lagrangian ones
    (``coriolis_matrix``, ``inverse_dynamics_lagrange``) grow fastest with the number of joints,
    and a user of the Newton-Euler inverse dynamics never pays for them.
    """

    def __init__(self, n: int, compiled: bool) -> None:
        self.n, self.compiled = n, compiled
        self._fns: dict[str, _compiled.BatchedFunction | _compiled.InterpretedFunction] = {}

    def __reduce__(self) -> tuple[Any, tuple[int, bool]]:  # workers reload the cached libraries instead of pickling functions
        return topology_functions, (self.n, self.compiled)

    def __getitem__(self, name: str) -> _compiled.BatchedFunction | _compiled.InterpretedFunction:
        if name not in self._fns:
            if name not in FUNCTION_NAMES:
                raise KeyError(f"unknown dynamics function {name!r}; known: {list(FUNCTION_NAMES)}")
            if self.compiled:
                lib = _compiled.load_or_build(f"mixopt_dyn_{name}", (self.n,), SOURCES,
                                              lambda: {name: symbolic_function(self.n, name)})
                self._fns[name] = lib[name]
            else:
                self._fns[name] = _compiled.InterpretedFunction(symbolic_function(self.n, name))
        return self._fns[name]


@cache
def symbolic_function(n: int, name: str) -> ca.Function:
    """The SX ``casadi.Function`` ``name`` of an ``n``-joint arm (derived once per process)."""
    return symbolic.build_functions(n, [name])[name]


class SymbolicFunctions(Mapping[str, ca.Function]):
    """Read-only mapping name -> ``casadi.Function`` of an ``n``-joint arm; a function is
    derived on first access (iterating over ``items()`` derives them all)."""

    def __init__(self, n: int) -> None:
        self.n = n

    def __getitem__(self, name: str) -> ca.Function:
        if name not in FUNCTION_NAMES:
            raise KeyError(name)
        return symbolic_function(self.n, name)

    def __iter__(self) -> Iterator[str]:
        return iter(FUNCTION_NAMES)

    def __len__(self) -> int:
        return len(FUNCTION_NAMES)


@cache
def symbolic_functions(n: int) -> SymbolicFunctions:
    """The SX ``casadi.Function`` objects of an ``n``-joint arm, derived lazily, once per process."""
    return SymbolicFunctions(n)


@cache
def topology_functions(n: int, compiled: bool) -> TopologyFunctions:
    return TopologyFunctions(n, compiled)


class ArmDynamics:
    """Dynamics of one arm: ``M(q)``, ``C(q, qd)``, ``G(q)``, inverse and forward dynamics, kinematics.

    All angles in rad, lengths in m, torques in N m. Single samples are ``(n,)`` arrays;
    batches are ``(n, N)`` arrays whose columns are samples.
    """

    def __init__(self, arm: ArmSpec, *, compiled: bool | None = None) -> None:
        if compiled is None:
            compiled = _compiled.c_compiler() is not None
        self.arm = arm
        self.n = arm.n_joints
        self.p = arm.parameters()
        self.topology = topology_functions(self.n, bool(compiled))
        # the compiled functions run in frame 0; the base placement and the tool rotation are
        # applied here (None when they are the identity, so the common case pays nothing)
        self._base = arm.base_transform if arm.has_base_transform else None
        self._R_base = None if self._base is None else self._base[:3, :3]
        tool = np.eye(4)
        tool[:3, :3] = arm.tool_rotation
        self._tool = None if np.array_equal(tool, np.eye(4)) else tool

    # -- input handling -------------------------------------------------------------------
    def _state(self, name: str, x: ArrayLike, rows: int | None = None) -> np.ndarray:
        rows = self.n if rows is None else rows
        a = np.asarray(x, dtype=float)
        if a.ndim not in (1, 2) or a.shape[0] != rows:
            raise SpecError(f"{name} must have shape ({rows},) or ({rows}, N), got shape {np.shape(x)}")
        if a.ndim == 2 and a.shape[1] == 0:
            raise SpecError(f"{name} must hold at least one sample (column), got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            bad = np.argwhere(~np.isfinite(a))[0]
            raise SpecError(f"{name} must be finite, got {a[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}")
        return a

    def _wrench(self, f_ext: ArrayLike | None, N: int | None) -> np.ndarray:
        if f_ext is None:
            return np.zeros(6) if N is None else np.zeros((6, N))
        a = np.asarray(f_ext, dtype=float)
        if a.shape[:1] == (3,):
            a = np.concatenate([a, np.zeros_like(a)], axis=0)
        a = self._state("f_ext", a, rows=6)
        if N is not None and a.ndim == 1:
            a = np.repeat(a[:, None], N, axis=1)
        if N is None and a.ndim == 2:
            raise SpecError(f"f_ext must have shape (3,) or (6,) for a single state, got shape {np.shape(f_ext)}")
        if self._R_base is not None:  # world frame -> frame 0 (force and moment alike)
            Rt = self._R_base.T
            a = np.concatenate([Rt @ a[:3], Rt @ a[3:]], axis=0)
        return a

    def _call(self, name: str, *args: np.ndarray) -> np.ndarray:
        """Evaluate ``name``; ``(size,)`` out for single samples, ``(size, N)`` for batches."""
        N = args[0].shape[1] if args[0].ndim == 2 else None
        for a in args[1:]:
            if (a.shape[1] if a.ndim == 2 else None) != N:
                raise SpecError(f"{name}: all inputs must hold the same number of samples, got shapes "
                                f"{[x.shape for x in args]}")
        (out,) = self.topology[name](*args, self.p)
        return out[:, 0] if N is None else out

    def _matrix(self, name: str, rows: int, *args: np.ndarray) -> np.ndarray:
        """A matrix output (column-major in CasADi): ``(rows, cols)`` or ``(N, rows, cols)``."""
        out = self._call(name, *args)
        if out.ndim == 1:
            return out.reshape(rows, -1, order="F")
        return out.T.reshape(out.shape[1], -1, rows).transpose(0, 2, 1)

    # -- public quantities ----------------------------------------------------------------
    def M(self, q: ArrayLike) -> np.ndarray:
        """Joint-space mass matrix, ``(n, n)`` (``(N, n, n)`` for a batch)."""
        return self._matrix("mass_matrix", self.n, self._state("q", q))

    def C(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Coriolis/centrifugal matrix of the Christoffel symbols of M, ``(n, n)``."""
        return self._matrix("coriolis_matrix", self.n, self._state("q", q), self._state("qd", qd))

    def M_dot(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray:
        """Time derivative of M along ``qd``, ``(n, n)``."""
        return self._matrix("mass_matrix_dot", self.n, self._state("q", q), self._state("qd", qd))

    def G(self, q: ArrayLike) -> np.ndarray:
        """Gravity torques ``dV/dq``, ``(n,)`` (``(n, N)`` for a batch)."""
        return self._call("gravity", self._state("q", q))

    def inverse_dynamics(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, f_ext: ArrayLike | None = None) -> np.ndarray:
        """``tau = M qdd + C qd + G - J^T f_ext`` (recursive Newton-Euler).

        ``f_ext``: force (3,) or wrench [force; moment] (6,) in the base frame, exerted by
        the environment on the tool point; ``(3, N)``/``(6, N)`` per sample for a batch.
        """
        q, qd, qdd = self._state("q", q), self._state("qd", qd), self._state("qdd", qdd)
        w = self._wrench(f_ext, q.shape[1] if q.ndim == 2 else None)
        return self._call("inverse_dynamics", q, qd, qdd, w)

    def inverse_dynamics_lagrange(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike,
                                  f_ext: ArrayLike | None = None) -> np.ndarray:
        """The same torques from the explicit ``M qdd + C qd + G - J^T f_ext`` (slower; for checks)."""
        q, qd, qdd = self._state("q", q), self._state("qd", qd), self._state("qdd", qdd)
        w = self._wrench(f_ext, q.shape[1] if q.ndim == 2 else None)
        return self._call("inverse_dynamics_lagrange", q, qd, qdd, w)

    def forward_dynamics(self, q: ArrayLike, qd: ArrayLike, tau: ArrayLike, f_ext: ArrayLike | None = None) -> np.ndarray:
        """``qdd = M^{-1} (tau + J^T f_ext - C qd - G)``."""
        q, qd, tau = self._state("q", q), self._state("qd", qd), self._state("tau", tau)
        w = self._wrench(f_ext, q.shape[1] if q.ndim == 2 else None)
        return self._call("forward_dynamics", q, qd, tau, w)

    def forward_kinematics(self, q: ArrayLike) -> np.ndarray:
        """4x4 homogeneous world-to-tool transform (paper Eq. 8, between the base transform and
        the tool rotation); ``(N, 4, 4)`` for a batch."""
        T = self._matrix("forward_kinematics", 4, self._state("q", q))
        if self._base is not None:
            T = self._base @ T
        if self._tool is not None:
            T = T @ self._tool
        return T

    def jacobian(self, q: ArrayLike) -> np.ndarray:
        """6 x n geometric Jacobian of the tool point (linear rows first), world frame."""
        J = self._matrix("jacobian", 6, self._state("q", q))
        if self._R_base is not None:
            R = self._R_base
            J = np.concatenate([R @ J[..., :3, :], R @ J[..., 3:, :]], axis=-2)
        return J

    def kinetic_energy(self, q: ArrayLike, qd: ArrayLike) -> np.ndarray | float:
        out = self._call("kinetic_energy", self._state("q", q), self._state("qd", qd))
        return float(out[0]) if out.ndim == 1 else out.ravel()

    def potential_energy(self, q: ArrayLike) -> np.ndarray | float:
        out = self._call("potential_energy", self._state("q", q))
        return float(out[0]) if out.ndim == 1 else out.ravel()

    def n_instructions(self) -> dict[str, int]:
        """Expression size of each symbolic function (instructions of the SX graph)."""
        return {k: v.n_instructions() for k, v in symbolic_functions(self.n).items()}
