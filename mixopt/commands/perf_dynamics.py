"""Dynamics speed and size: ``python3 tasks.py run perf_dynamics``.

Prints, for the reference arm: the expression size (``n_instructions``) of M, C, G and the
inverse dynamics; the per-sample time of inverse dynamics batched over N samples, for the
CasADi interpreter, the compiled C library in its fast build (``-O3 -march=native``, what
``arm.dynamics()`` loads, with lane-vectorised batch loops: :mod:`mixopt.model.lanes`), in its
portable build (``MIXOPT_PORTABLE=1``: ``-O2``, the scalar loop) and in the fast build with the
scalar batch loop (every build before the lane loops); the
per-sample time of a Python loop over MuJoCo's ``mj_inverse`` on the same arm (the C++ engine
baseline); and the ratios. All times are measured in this run (best of several repeats, the
three builds timed in alternation), so the ratios compare like with like.
Target (DESIGN.md): compiled batched >= 10x faster per sample than the MuJoCo loop (issue 16:
>= 20x for the fast build).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import mixopt
from mixopt.commands.common import add_json, best_time, counts_error, write_json_option
from mixopt.interop.mujoco_engine import inverse_dynamics_loop, mujoco_model
from mixopt.model import compiled as cmod
from mixopt.model import dynamics as dmod


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="mixopt perf_dynamics", description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=10_000, help="batch size N (default 10000)")
    ap.add_argument("--repeats", type=int, default=5, help="timings per variant; the best is kept (default 5)")
    add_json(ap)
    args = ap.parse_args(argv)
    if counts_error("perf_dynamics", args, "samples", "repeats"):
        return 2

    arm = mixopt.reference_arm()
    n, N = arm.n_joints, args.samples
    rng = np.random.default_rng(0)
    lim = arm.joint_limits_rad
    q = rng.uniform(lim[:, :1], lim[:, 1:], size=(n, N))
    qd = rng.uniform(-1.5, 1.5, size=(n, N))
    qdd = rng.uniform(-3.0, 3.0, size=(n, N))

    compiled = arm.dynamics(compiled=True)
    interp = arm.dynamics(compiled=False)
    sizes = {k: v for k, v in compiled.n_instructions().items()
             if k in ("mass_matrix", "coriolis_matrix", "gravity", "inverse_dynamics", "inverse_dynamics_lagrange")}
    model, data = mujoco_model(arm)

    tau_c = compiled.inverse_dynamics(q, qd, qdd)
    tau_m = inverse_dynamics_loop(model, data, q, qd, qdd)
    agree = float(np.abs(tau_c - tau_m).max() / np.abs(tau_m).max())

    # The portable build of the same library, called directly (ArmDynamics loads the fast one).
    portable = cmod.load_or_build("mixopt_dyn", (n,), dmod.SOURCES, lambda: dict(dmod.symbolic_functions(n)),
                                  flags=cmod.compiler_flags(portable=True))["inverse_dynamics"]
    scalar = cmod.load_or_build("mixopt_dyn", (n,), dmod.SOURCES, lambda: dict(dmod.symbolic_functions(n)),
                                lanes=False)["inverse_dynamics"]
    fast = compiled.topology["inverse_dynamics"]
    assert isinstance(fast, cmod.BatchedFunction) and len({fast.path, portable.path, scalar.path}) == 3
    w, p = np.zeros((6, N)), arm.parameters()
    agree_builds = float(np.abs(portable(q, qd, qdd, w, p)[0] - tau_c).max() / np.abs(tau_c).max())
    agree_loops = float(np.abs(scalar(q, qd, qdd, w, p)[0] - tau_c).max() / np.abs(tau_c).max())
    t_fast = t_port = t_scal = float("inf")
    for _ in range(args.repeats):  # alternating, so a slow spell of the machine hits every build
        t_fast = min(t_fast, best_time(lambda: fast(q, qd, qdd, w, p), 1))
        t_port = min(t_port, best_time(lambda: portable(q, qd, qdd, w, p), 1))
        t_scal = min(t_scal, best_time(lambda: scalar(q, qd, qdd, w, p), 1))
    t_fast, t_port, t_scal = t_fast / N, t_port / N, t_scal / N
    t_comp = best_time(lambda: compiled.inverse_dynamics(q, qd, qdd), args.repeats) / N
    t_int = best_time(lambda: interp.inverse_dynamics(q, qd, qdd), max(1, args.repeats // 2)) / N
    t_muj = best_time(lambda: inverse_dynamics_loop(model, data, q, qd, qdd), max(1, args.repeats // 2)) / N

    res = {
        "arm": arm.name, "n_joints": n, "samples": N,
        "n_instructions": sizes,
        "us_per_sample": {"casadi_interpreted_batched": t_int * 1e6, "casadi_compiled_batched": t_comp * 1e6,
                          "compiled_fast_build_raw_call": t_fast * 1e6, "compiled_portable_build_raw_call": t_port * 1e6,
                          "compiled_fast_build_scalar_loop_raw_call": t_scal * 1e6,
                          "mujoco_python_loop": t_muj * 1e6},
        "compiler_flags": {"fast": list(cmod.compiler_flags(portable=False)),
                           "portable": list(cmod.compiler_flags(portable=True))},
        "speedup_compiled_vs_mujoco_loop": t_muj / t_comp,
        "speedup_fast_build_vs_mujoco_loop": t_muj / t_fast,
        "speedup_portable_build_vs_mujoco_loop": t_muj / t_port,
        "fast_vs_portable_build": t_port / t_fast,
        "lane_loop_vs_scalar_loop": t_scal / t_fast,
        "speedup_scalar_loop_vs_mujoco_loop": t_muj / t_scal,
        "max_relative_torque_difference_lane_vs_scalar_loop": agree_loops,
        "max_relative_torque_difference_fast_vs_portable": agree_builds,
        "speedup_interpreted_vs_mujoco_loop": t_muj / t_int,
        "max_relative_torque_difference_vs_mujoco": agree,
    }
    print(f"reference arm: {n} joints, batch of {N} samples")
    print("expression size (n_instructions):")
    for k, v in sizes.items():
        print(f"  {k:28s} {v:8d}")
    print("inverse dynamics, microseconds per sample:")
    for k, v in res["us_per_sample"].items():
        print(f"  {k:40s} {v:8.3f}")
    print(f"speed-up, compiled batched vs MuJoCo Python loop: {res['speedup_compiled_vs_mujoco_loop']:.1f}x "
          f"(target >= 10x)")
    print(f"speed-up, fast build ({' '.join(res['compiler_flags']['fast'])}) vs MuJoCo Python loop: "
          f"{res['speedup_fast_build_vs_mujoco_loop']:.1f}x (target >= 20x)")
    print(f"speed-up, portable build ({' '.join(res['compiler_flags']['portable'])}) vs MuJoCo Python loop: "
          f"{res['speedup_portable_build_vs_mujoco_loop']:.1f}x")
    print(f"speed-up, fast build with the scalar loop vs MuJoCo Python loop: "
          f"{res['speedup_scalar_loop_vs_mujoco_loop']:.1f}x")
    print(f"lane loop vs scalar loop (fast build): {res['lane_loop_vs_scalar_loop']:.2f}x "
          f"(max relative torque difference {agree_loops:.1e})")
    print(f"fast build vs portable build: {res['fast_vs_portable_build']:.2f}x "
          f"(max relative torque difference {agree_builds:.1e})")
    print(f"speed-up, interpreted batched vs MuJoCo Python loop: {res['speedup_interpreted_vs_mujoco_loop']:.2f}x")
    print(f"max relative torque difference vs MuJoCo: {agree:.2e}")
    write_json_option(args.json, res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
