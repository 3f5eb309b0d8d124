"""Shared helpers for the mixopt test suite.

Random arms are built from numpy ``default_rng`` seeds (never global seeding), so every
failure names a seed that reproduces it. ``arm_bank`` caches a handful of arms per
topology (number of joints) for the hypothesis property tests, which then draw an index and
a state seed rather than building new arms (building is cheap, but hypothesis health checks
dislike fixtures and it keeps the examples fast).
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

from mixopt.spec import ArmSpec, Inertial, dh_link

G0 = 9.81

#: D-H twists drawn by random_arm: the common +-90 deg (slewing / wrist) and 0, plus general values.
_SPECIAL_ALPHAS_DEG = (0.0, 90.0, -90.0)


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """A uniformly random proper rotation matrix (QR of a Gaussian matrix, signs fixed)."""
    Q, R = np.linalg.qr(rng.standard_normal((3, 3)))
    Q = Q @ np.diag(np.sign(np.diag(R)))
    if np.linalg.det(Q) < 0:
        Q[:, 0] = -Q[:, 0]
    return Q


def random_inertia(rng: np.random.Generator, mass: float) -> np.ndarray:
    """Inertia about the COM of a random solid box or ellipsoid of ``mass``, randomly rotated.

    Principal moments from a real mass distribution are positive and satisfy the triangle
    inequality by construction; R diag(I) R^T keeps both properties and fills the products.
    """
    sides = rng.uniform(0.05, 1.2, 3)  # box side lengths / ellipsoid diameters, m
    sx, sy, sz = sides**2
    if rng.random() < 0.5:  # box: I_xx = m (b^2 + c^2) / 12
        principal = mass / 12.0 * np.array([sy + sz, sx + sz, sx + sy])
    else:  # ellipsoid with semi-axes s/2: I_xx = m (b^2 + c^2) / 5
        principal = mass / 20.0 * np.array([sy + sz, sx + sz, sx + sy])
    R = random_rotation(rng)
    inertia = R @ np.diag(principal) @ R.T
    return 0.5 * (inertia + inertia.T)


def random_arm(rng: np.random.Generator, n: int, *, random_gravity: bool | None = None,
               name: str = "random arm") -> ArmSpec:
    """A random physical serial revolute arm with ``n`` joints (built through ``dh_link``)."""
    links = []
    for i in range(n):
        alpha_deg = float(rng.choice(_SPECIAL_ALPHAS_DEG)) if rng.random() < 0.6 else float(rng.uniform(-180.0, 180.0))
        a = float(rng.uniform(-1.0, 1.0)) if rng.random() < 0.8 else 0.0
        d = float(rng.uniform(-0.8, 0.8)) if rng.random() < 0.7 else 0.0
        offset_deg = float(rng.uniform(-180.0, 180.0)) if rng.random() < 0.7 else 0.0
        mass = float(np.exp(rng.uniform(math.log(0.5), math.log(50.0))))
        com = rng.uniform(-0.5, 0.5, 3)
        inertia = random_inertia(rng, mass)
        links.append(dh_link(f"j{i + 1}", a_m=a, alpha_deg=alpha_deg, d_m=d, theta_offset_deg=offset_deg,
                             inertial=Inertial(mass, tuple(com), tuple(map(tuple, inertia)), label=f"j{i + 1}")))
    if random_gravity is None:
        random_gravity = rng.random() < 0.4
    if random_gravity:
        g = rng.standard_normal(3)
        gravity = G0 * g / np.linalg.norm(g)
    else:
        gravity = np.array([0.0, 0.0, -G0])
    tool = rng.uniform(-0.3, 0.3, 3)
    return ArmSpec(name, tuple(links), tuple(gravity), tuple(tool))


def random_state(rng: np.random.Generator, n: int, qd_scale: float = 2.0, qdd_scale: float = 5.0):
    """(q, qd, qdd): angles anywhere on the circle, moderate rates and accelerations."""
    return (rng.uniform(-math.pi, math.pi, n), rng.uniform(-qd_scale, qd_scale, n),
            rng.uniform(-qdd_scale, qdd_scale, n))


def random_wrench(rng: np.random.Generator, size: int = 6) -> np.ndarray:
    """A tool force (N) or wrench [force N; moment N m] of the size of link weights."""
    return rng.uniform(-200.0, 200.0, size)


#: Topologies covered by the property and cross-check tests.
TOPOLOGIES = (2, 3, 4, 5, 6)
ARMS_PER_TOPOLOGY = 3


@cache
def arm_bank(n: int, k: int) -> ArmSpec:
    """The ``k``-th cached random arm with ``n`` joints (seed depends only on n and k)."""
    return random_arm(np.random.default_rng([20240601, n, k]), n, name=f"bank_{n}_{k}")


@cache
def bank_dynamics(n: int, k: int, compiled: bool = True):
    return arm_bank(n, k).dynamics(compiled=compiled)


def rel_err(actual, expected, floor: float = 1e-12) -> float:
    """||actual - expected|| / max(||expected||, floor) (Frobenius / 2-norm)."""
    actual, expected = np.asarray(actual, float), np.asarray(expected, float)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), floor))


def assert_rel_close(actual, expected, rtol: float, floor: float = 1e-12, what: str = ""):
    """Relative closeness of whole vectors/matrices, with a tiny absolute floor for zeros."""
    err = rel_err(actual, expected, floor)
    assert err <= rtol, f"{what}: relative error {err:.3e} > {rtol:.1e}\nactual=\n{actual}\nexpected=\n{expected}"



def build_libraries(problem_file=None):
    """A problem's compiled libraries (dynamics, evaluation, the gradient solvers' tangents),
    built in this process, with no timeout; returns the problem (``problem_file``: None for the
    default problem)."""
    from mixopt import load_problem
    from mixopt.evaluation.tangents import library_for
    from mixopt.problem import MixingArmProblem

    problem = MixingArmProblem() if problem_file is None else load_problem(problem_file)
    problem.evaluate(np.asarray(problem.baseline_x, float)[None, :])
    library_for(problem.evaluator)
    return problem


@pytest.fixture(scope="session")
def built_libraries():
    """The default problem's compiled libraries, built once per test session (see below).

    A test that runs a command in a subprocess gives it a timeout sized for the command's own
    work. On a cold cache the first gradient run would also compile the tangent library (about
    3 minutes on 2 cores, longer on a busy machine), which no such timeout can cover. With this
    fixture the subprocess finds the libraries in the shared cache (``MIXOPT_CACHE_DIR``, which
    the subprocess inherits); two xdist workers building at once wait on the cache's file lock.
    """
    return build_libraries()
