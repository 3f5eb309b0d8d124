"""D-H calibration from synthetic pose measurements (paper section 2.2, "iterative least squares
within physically plausible bounds").

A "true" arm is the reference arm with its D-H rows ``(a, alpha, d, theta_offset)`` perturbed
uniformly within manufacturing tolerances; "measured" tool poses (position and orientation) at
random joint angles carry Gaussian measurement noise. The parameters are recovered by
``scipy.optimize.least_squares`` (trust-region reflective, within bounds of 2.5 tolerances),
residuals weighted by the noise (maximum likelihood), with the exact Jacobian of the forward
kinematics with respect to the parameter vector from CasADi.

Identifiability is decided, not assumed: the parameter Jacobian at the nominal arm over the
identification poses, columns scaled by the tolerances, is factorised by QR with column
pivoting; parameters beyond its numerical rank are unidentifiable from these measurements and
are *fixed* at their nominal values (the identified ones then absorb them). For the mixing arm
(three parallel pitch axes) the offsets ``d`` along parallel axes add up, so only their sum is
identifiable; if the measurement frame is not the base frame and its pose is fitted too
(``fit_base=True``), the slew's angle offset and the turret height also merge into the base pose.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cache

import casadi as ca
import numpy as np
from scipy.linalg import qr
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from ..model.dynamics import symbolic_functions
from ..spec.arm import GLOBAL_PARAMS, LINK_PARAMS, n_params

DH_NAMES = ("a", "alpha", "d", "theta_offset")
BASE_NAMES = ("base_x", "base_y", "base_z", "base_rx", "base_ry", "base_rz")


@dataclass(frozen=True)
class CalibrationSetup:
    """Tolerances, noise and bounds (SI units)."""

    length_tolerance_m: float = 0.002  # +-2 mm on a and d
    angle_tolerance_rad: float = math.radians(0.2)  # +-0.2 deg on alpha and theta offsets
    position_noise_m: float = 1e-4  # 0.1 mm (1 sigma), e.g. a laser tracker
    orientation_noise_rad: float = math.radians(0.01)  # 0.01 deg (1 sigma)
    bound_factor: float = 2.5  # bounds: nominal +- 2.5 tolerances
    base_length_tolerance_m: float = 0.01  # unknown measurement-frame placement (fit_base)
    base_angle_tolerance_rad: float = math.radians(1.0)
    rank_tolerance: float = 1e-6  # relative to the largest pivot of the scaled Jacobian


def dh_indices(n: int) -> list[int]:
    """Positions of ``(a, alpha, d, theta_offset)`` of every link in the parameter vector."""
    g, L = len(GLOBAL_PARAMS), len(LINK_PARAMS)
    return [g + L * i + LINK_PARAMS.index(k) for i in range(n) for k in DH_NAMES]


def parameter_names(n: int, fit_base: bool) -> list[str]:
    names = [f"{k}_{i + 1}" for i in range(n) for k in DH_NAMES]
    return names + (list(BASE_NAMES) if fit_base else [])


def _rot_xyz(r):
    cx, sx, cy, sy, cz, sz = ca.cos(r[0]), ca.sin(r[0]), ca.cos(r[1]), ca.sin(r[1]), ca.cos(r[2]), ca.sin(r[2])
    Rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cx, -sx), ca.horzcat(0, sx, cx))
    Ry = ca.vertcat(ca.horzcat(cy, 0, sy), ca.horzcat(0, 1, 0), ca.horzcat(-sy, 0, cy))
    Rz = ca.vertcat(ca.horzcat(cz, -sz, 0), ca.horzcat(sz, cz, 0), ca.horzcat(0, 0, 1))
    return ca.mtimes([Rz, Ry, Rx])


@cache
def pose_residual_function(n: int, fit_base: bool) -> ca.Function:
    """``(theta, p_rest, q, p_meas, R_meas, sigma) -> (r (6,), dr/dtheta (6 x n_theta))`` for one pose.

    ``theta``: the D-H entries (``4 n``) and, with ``fit_base``, the measurement frame's pose in
    the base frame (x, y, z, then Rz Ry Rx angles); ``p_rest``: the full parameter vector (its D-H
    entries are overwritten). Residual: model minus measurement, position and the small-angle
    rotation ``vee(R_meas^T R - R^T R_meas) / 2``, each divided by its noise ``sigma`` (2,).
    """
    nt = 4 * n + (6 if fit_base else 0)
    th, p0 = ca.SX.sym("theta", nt), ca.SX.sym("p", n_params(n))
    q, pm, Rm, sig = ca.SX.sym("q", n), ca.SX.sym("p_meas", 3), ca.SX.sym("R_meas", 3, 3), ca.SX.sym("sigma", 2)
    idx = dh_indices(n)
    p = ca.vertcat(*[th[idx.index(k)] if k in idx else p0[k] for k in range(n_params(n))])
    T = symbolic_functions(n)["forward_kinematics"](q, p)
    pos, R = T[:3, 3], T[:3, :3]
    if fit_base:
        Rb = _rot_xyz(th[4 * n + 3:4 * n + 6])
        # measured in a frame whose pose in the base frame is (t, Rb): x_meas = Rb^T (x - t)
        pos, R = ca.mtimes(Rb.T, pos - th[4 * n:4 * n + 3]), ca.mtimes(Rb.T, R)
    E = ca.mtimes(Rm.T, R)
    rot = 0.5 * ca.vertcat(E[2, 1] - E[1, 2], E[0, 2] - E[2, 0], E[1, 0] - E[0, 1])
    r = ca.vertcat((pos - pm) / sig[0], rot / sig[1])
    return ca.Function("pose_residual", [th, p0, q, pm, Rm, sig], [r, ca.jacobian(r, th)],
                       ["theta", "p", "q", "p_meas", "R_meas", "sigma"], ["r", "J"])


def forward_poses(arm, p, Q) -> tuple[np.ndarray, np.ndarray]:
    """Tool positions (3, N) and rotations (N, 3, 3) of parameter vector ``p`` at joint angles ``Q`` (n, N)."""
    N = Q.shape[1]
    T = np.array(symbolic_functions(arm.n_joints)["forward_kinematics"].map(N)(Q, p))  # 4 x 4N
    T = T.reshape(4, N, 4).transpose(1, 0, 2)
    return T[:, :3, 3].T, T[:, :3, :3]


def _base_apply(xi, pos, R):
    Rb = np.array(ca.evalf(_rot_xyz(ca.DM(xi[3:]))))
    return Rb.T @ (pos - np.asarray(xi[:3])[:, None]), np.einsum("ji,njk->nik", Rb, R)


def pose_errors(arm, p, Q, pos_meas, R_meas, base=None) -> dict:
    pos, R = forward_poses(arm, p, Q)
    if base is not None:
        pos, R = _base_apply(base, pos, R)
    dp = np.linalg.norm(pos - pos_meas, axis=0) * 1e3
    ang = np.degrees(np.array([np.arccos(np.clip((np.trace(Rm.T @ Ri) - 1) / 2, -1, 1)) for Rm, Ri in zip(R_meas, R)]))
    return {"position_rms_mm": float(np.sqrt((dp**2).mean())), "position_max_mm": float(dp.max()),
            "orientation_rms_deg": float(np.sqrt((ang**2).mean())), "orientation_max_deg": float(ang.max())}


def _noisy_rotation(rng, R, sigma):
    return np.einsum("nij,njk->nik", R, Rotation.from_rotvec(rng.normal(0, sigma, (len(R), 3))).as_matrix())


def identifiable(J: np.ndarray, scale: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Identifiability of the columns of ``J`` (scaled by ``scale``).

    Returns ``keep`` (a maximal identifiable subset, by QR with column pivoting), the singular
    values, and ``X`` (n_keep x n_param, physical units): fixing the other parameters, the kept
    ones identify ``phi = theta_keep + X theta`` (``X`` is zero on kept columns), i.e. each kept
    parameter absorbs the fixed ones it is coupled with (exact for a linear model; the
    first-order statement here).
    """
    Js = J * scale[None, :]
    _, Rq, piv = qr(Js, mode="economic", pivoting=True)
    d = np.abs(np.diag(Rq))
    rank = int((d > tol * d[0]).sum())
    keep = np.zeros(J.shape[1], bool)
    keep[piv[:rank]] = True
    X = np.zeros((rank, J.shape[1]))
    drop = np.flatnonzero(~keep)
    if drop.size:
        coef = np.linalg.lstsq(Js[:, keep], Js[:, drop], rcond=None)[0]  # scaled units
        coef[np.abs(coef) < 1e-9] = 0.0
        X[:, drop] = coef * scale[keep][:, None] / scale[drop][None, :]
    return keep, np.linalg.svd(Js, compute_uv=False), X


def calibrate(arm, n_poses: int = 40, *, seed: int = 2024, setup: CalibrationSetup = CalibrationSetup(),
              fit_base: bool = False) -> dict:
    """Perturb, measure, identify, recover; report pose errors before/after and parameter errors."""
    rng = np.random.default_rng([seed, 5, int(fit_base)])
    n = arm.n_joints
    idx = dh_indices(n)
    p_nom = arm.parameters()
    tol = np.array([setup.length_tolerance_m, setup.angle_tolerance_rad, setup.length_tolerance_m,
                    setup.angle_tolerance_rad] * n)
    p_true = p_nom.copy()
    p_true[idx] += rng.uniform(-1, 1, 4 * n) * tol
    base_true = None
    if fit_base:
        btol = np.array([setup.base_length_tolerance_m] * 3 + [setup.base_angle_tolerance_rad] * 3)
        base_true = rng.uniform(-1, 1, 6) * btol
        tol = np.concatenate([tol, btol])
    lo, hi = arm.joint_limits_rad.T
    Q_id, Q_val = (lo[:, None] + rng.random((n, n_poses)) * (hi - lo)[:, None] for _ in range(2))
    sigma = np.array([setup.position_noise_m, setup.orientation_noise_rad])

    def measure(Q):
        pos, R = forward_poses(arm, p_true, Q)
        if fit_base:
            pos, R = _base_apply(base_true, pos, R)
        return pos + rng.normal(0, sigma[0], pos.shape), _noisy_rotation(rng, R, sigma[1])

    pm_id, Rm_id = measure(Q_id)
    pm_val, Rm_val = measure(Q_val)
    theta_nom = np.concatenate([p_nom[idx], np.zeros(6) if fit_base else np.zeros(0)])
    theta_true = np.concatenate([p_true[idx], base_true if fit_base else np.zeros(0)])
    fn = pose_residual_function(n, fit_base).map(n_poses)
    Rm_flat = np.hstack([R for R in Rm_id])  # 3 x 3N, column-major per pose as CasADi expects

    def res_jac(theta):
        r, J = fn(theta, p_nom, Q_id, pm_id, Rm_flat, sigma)
        r = np.array(r).T.ravel()  # pose-major
        J = np.array(J).reshape(6, n_poses, -1).transpose(1, 0, 2).reshape(6 * n_poses, -1)
        return r, J

    _, J0 = res_jac(theta_nom)
    keep, sv, X = identifiable(J0, tol, setup.rank_tolerance)
    names = parameter_names(n, fit_base)
    width = setup.bound_factor * tol[keep]

    def full(x):
        th = theta_nom.copy()
        th[keep] = x
        return th

    sol = least_squares(lambda x: res_jac(full(x))[0], theta_nom[keep], jac=lambda x: res_jac(full(x))[1][:, keep],
                        bounds=(theta_nom[keep] - width, theta_nom[keep] + width), x_scale=tol[keep], method="trf",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    theta_hat = full(sol.x)
    p_hat = p_nom.copy()
    p_hat[idx] = theta_hat[:4 * n]
    base_hat = theta_hat[4 * n:] if fit_base else None
    before = pose_errors(arm, p_nom, Q_val, pm_val, Rm_val, np.zeros(6) if fit_base else None)
    after = pose_errors(arm, p_hat, Q_val, pm_val, Rm_val, base_hat)
    truth = pose_errors(arm, p_true, Q_val, pm_val, Rm_val, base_true)  # the noise floor
    # what the kept parameters identify: phi = theta_keep + X theta (the fixed ones absorbed)
    phi_err = np.zeros(len(names))
    phi_err[keep] = (theta_hat[keep] + X @ theta_nom) - (theta_true[keep] + X @ theta_true)
    absorbs = {int(i): [(names[c], float(X[r, c])) for c in np.flatnonzero(X[r])]
               for r, i in enumerate(np.flatnonzero(keep))}
    is_len = np.array([nm.split("_")[0] in ("a", "d") or nm in BASE_NAMES[:3] for nm in names])
    unit = np.where(is_len, 1e3, 180 / math.pi)  # mm or deg
    params = []
    for i, nm in enumerate(names):
        params.append({"name": nm, "unit": "mm" if is_len[i] else "deg", "identified": bool(keep[i]),
                       "perturbation": float((theta_true[i] - theta_nom[i]) * unit[i]),
                       "error_before": float((theta_nom[i] - theta_true[i]) * unit[i]),
                       "error_after": float((theta_hat[i] - theta_true[i]) * unit[i]),
                       "absorbs": [{"parameter": c, "coefficient": v} for c, v in absorbs.get(i, [])],
                       "combination_error_after": float(phi_err[i] * unit[i]) if keep[i] else None,
                       "at_bound": bool(keep[i] and np.isclose(abs(theta_hat[i] - theta_nom[i]),
                                                               setup.bound_factor * tol[i], rtol=1e-6))})
    ident = [q for q in params if q["identified"]]
    return {"fit_base": fit_base, "poses": n_poses, "setup": asdict(setup), "success": bool(sol.success),
            "message": sol.message, "nfev": int(sol.nfev), "cost": float(sol.cost),
            "fixed_unidentifiable": [nm for nm, k in zip(names, keep) if not k],
            "scaled_singular_values": sv.tolist(),
            "pose_error_before": before, "pose_error_after": after, "pose_error_true_parameters": truth,
            "parameters": params,
            "max_identified_length_error_mm": _max_abs(ident, "combination_error_after", "mm"),
            "max_identified_angle_error_deg": _max_abs(ident, "combination_error_after", "deg"),
            "max_uncoupled_error": {u: _max_abs([q for q in ident if not q["absorbs"]], "error_after", u)
                                    for u in ("mm", "deg")}}


def _max_abs(rows, key, unit) -> float:
    return max((abs(q[key]) for q in rows if q["unit"] == unit), default=0.0)


def calibration_study(arm, n_poses: int = 40, *, seed: int = 2024,
                      setup: CalibrationSetup = CalibrationSetup()) -> dict:
    """Calibration in the base frame (the tracker registered to it: the default) and with the
    measurement frame's pose fitted as well."""
    return {"base_frame": calibrate(arm, n_poses, seed=seed, setup=setup, fit_base=False),
            "fitted_frame": calibrate(arm, n_poses, seed=seed, setup=setup, fit_base=True)}


__all__ = ["BASE_NAMES", "CalibrationSetup", "DH_NAMES", "calibrate", "calibration_study", "dh_indices",
           "forward_poses", "identifiable", "parameter_names", "pose_errors", "pose_residual_function"]
