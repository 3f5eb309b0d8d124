"""The mixing cycle: a periodic joint trajectory (finite Fourier series) and its load shape.

One stroke of period ``T`` (``w = 2 pi / T``):

* slew ``q_0(t) = (R / 2) sin(w t)``: the arm sweeps the pan over the joint-angle range
  ``R`` (the design gene of the paper's Table 3);
* boom ``q_1(t) = beta + A_1 sin(2 w t + phi_1)`` around the boom angle ``beta`` of the
  working condition; middle pitch joints likewise around their nominal angles;
* the last pitch joint holds the tool arm at the pitch ``tool_pitch`` (from the horizontal)
  at the nominal pose, ``q_n = tool_pitch - sum of the other pitch angles`` (a mixing arm's
  tool hangs vertical, ``-90 deg``), plus its own kneading term;
* the mixing resistance varies as ``1 + variation * sin(3 w t)``.

The cycle is the machine's own: its angles, the tool pitch among them, are measured from the
base's x-y plane (normal to the slew axis), whatever the direction of gravity; the evaluation
measures the loads, the stiffness and the tip height along gravity.

Samples are uniform over one period, ``t_k = k T / N``; for smooth periodic integrands the
rectangle rule on such a grid converges spectrally (Trefethen & Weideman, SIAM Review 2014),
so a few dozen samples suffice; the convergence study in ``benchmarks/sampling.py`` checks it.
Derivatives are exact (differentiated series, not finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca


@dataclass
class CycleSamples:
    q: list  # per sample, (n,) SX
    qd: list
    qdd: list
    load_shape: list  # per sample, scalar
    t_fraction: list  # k / N


def cycle_samples(samples: int, n: int, joint_range, boom_angle, K: dict) -> CycleSamples:
    w = 2 * math.pi / K["period_s"]
    nominal = [0, boom_angle] + [K[f"nominal_rad_{j}"] for j in range(2, n - 1)]
    nominal.append(K["tool_pitch_rad"] - sum(nominal[1:]))
    q, qd, qdd, shape, frac = [], [], [], [], []
    for k in range(samples):
        phase = 2 * math.pi * k / samples  # w t_k, independent of T
        amp0 = joint_range / 2
        qk = [amp0 * math.sin(phase)]
        qdk = [amp0 * w * math.cos(phase)]
        qddk = [-amp0 * w**2 * math.sin(phase)]
        for j in range(1, n):
            a, ph = K[f"knead_amplitude_rad_{j}"], K[f"knead_phase_rad_{j}"]
            arg = 2 * phase + ph
            qk.append(nominal[j] + a * ca.sin(arg))
            qdk.append(2 * w * a * ca.cos(arg))
            qddk.append(-4 * w**2 * a * ca.sin(arg))
        q.append(ca.vertcat(*qk))
        qd.append(ca.vertcat(*qdk))
        qdd.append(ca.vertcat(*qddk))
        shape.append(math.sin(3 * phase))
        frac.append(k / samples)
    return CycleSamples(q, qd, qdd, shape, frac)
