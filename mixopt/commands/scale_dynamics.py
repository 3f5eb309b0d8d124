"""Cost of deriving and compiling a long arm's dynamics: ``python3 tasks.py run scale_dynamics``.

For each number of joints asked for (default 6 and 12), a fresh Python process builds a
random serial arm, calls ``arm.dynamics()`` and then every public function of it once (so
each compiled function is derived and compiled), in an empty library cache. It prints the
wall time of ``dynamics()`` alone, of ``dynamics()`` plus the Newton-Euler inverse dynamics
(the common use), of everything, the CPU time of it all (Python and compiler: what a loaded
machine does not inflate), and the peak resident memory of the process and of its compiler
runs; and the ratio of the longest arm's CPU time to the shortest one's, measured in the
same run. Target (issue 13): a 12-joint arm's full build under 60 s and under 1 GB.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile

from mixopt.commands.common import ROOT, OneLineParser, add_json, write_json_option

_CHILD = r"""
import json, resource, sys, time
import numpy as np
from mixopt.spec import ArmSpec, Inertial, dh_link

n = int(sys.argv[1])
rng = np.random.default_rng(n)
links = []
for i in range(n):
    m = float(rng.uniform(1, 10))
    links.append(dh_link(f"l{i}", a_m=float(rng.uniform(0.2, 1)), alpha_deg=float(rng.choice([0.0, 90.0, -90.0])),
                         d_m=float(rng.uniform(0, 0.3)),
                         inertial=Inertial(m, [-0.2, 0.01, 0.02], [0.1 * m, 0.2 * m, 0.2 * m, 0, 0, 0], label=f"l{i}")))
arm = ArmSpec("scale", tuple(links), (0.0, 0.0, -9.81), (0.0, 0.0, 0.0))
q, qd, qdd = rng.uniform(-1, 1, (3, n))
t0 = time.perf_counter()
d = arm.dynamics(compiled=True)
t_dyn = time.perf_counter() - t0
d.inverse_dynamics(q, qd, qdd)
t_id = time.perf_counter() - t0
d.M(q); d.C(q, qd); d.G(q); d.M_dot(q, qd); d.forward_dynamics(q, qd, qdd)
d.inverse_dynamics_lagrange(q, qd, qdd); d.forward_kinematics(q); d.jacobian(q)
d.kinetic_energy(q, qd); d.potential_energy(q)
t_all = time.perf_counter() - t0
mb = lambda who: resource.getrusage(who).ru_maxrss / 1024  # Linux: kB
cpu = lambda who: resource.getrusage(who).ru_utime + resource.getrusage(who).ru_stime
print(json.dumps({"n": n, "dynamics_s": t_dyn, "with_inverse_dynamics_s": t_id, "all_functions_s": t_all,
                  "cpu_s": cpu(resource.RUSAGE_SELF) + cpu(resource.RUSAGE_CHILDREN),
                  "peak_rss_mb": mb(resource.RUSAGE_SELF), "peak_compiler_rss_mb": mb(resource.RUSAGE_CHILDREN)}))
"""


def measure(n: int) -> dict:
    """Run the child for ``n`` joints with an empty cache; its measurements."""
    with tempfile.TemporaryDirectory(prefix="mixopt_scale_") as cache:
        env = {**os.environ, "MIXOPT_CACHE_DIR": cache, "PYTHONPATH": os.environ.get("PYTHONPATH", str(ROOT))}
        res = subprocess.run([sys.executable, "-c", _CHILD, str(n)], check=False, capture_output=True, text=True, env=env)
    if res.returncode != 0:
        raise RuntimeError(f"{n} joints: child failed:\n{res.stderr[-2000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = OneLineParser(prog="mixopt scale_dynamics", description=__doc__.splitlines()[0])
    ap.add_argument("--joints", default="6,12", help="comma-separated numbers of joints (default 6,12)")
    add_json(ap)
    args = ap.parse_args(argv)
    try:
        joints = sorted({int(j) for j in args.joints.split(",") if j.strip()})
    except ValueError:
        ap.error(f"--joints must be comma-separated integers, got {args.joints!r}")
    if not joints or joints[0] < 1:
        ap.error(f"--joints must be integers >= 1, got {args.joints!r}")
    rows = [measure(n) for n in joints]
    print("| joints | dynamics() s | + inverse_dynamics s | all functions s | CPU s (all, with compiler) | "
          "peak RSS MB | compiler peak MB |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['n']} | {r['dynamics_s']:.3g} | {r['with_inverse_dynamics_s']:.3g} | {r['all_functions_s']:.3g} | "
              f"{r['cpu_s']:.3g} | {r['peak_rss_mb']:.0f} | {r['peak_compiler_rss_mb']:.0f} |")
    if len(rows) > 1:
        a, b = rows[0], rows[-1]
        print(f"CPU time, {b['n']} joints / {a['n']} joints: {b['cpu_s'] / a['cpu_s']:.3g}x")
    write_json_option(args.json, rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
