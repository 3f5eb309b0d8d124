# How tests/data/default_problem_reference.json was made (once, from the code before problem files):
#   git archive 5bbc516 | tar -x -C /tmp/base && cd /tmp/base && PYTHONPATH=/tmp/base python <this file> OUT.json
"""Reference outputs of the default problem computed by the pre-problem-file code (commit 5bbc516)."""
import json
import sys

import numpy as np

import mixopt
from mixopt.problem import MixingArmProblem

print(mixopt.__file__, file=sys.stderr)
p = MixingArmProblem()
rng = np.random.default_rng(1501)
X = [p.baseline_x]
for _ in range(5):
    x = p.xl + rng.random(p.n_var) * (p.xu - p.xl)
    x[p.integrality] = rng.integers(0, 4, int(p.integrality.sum()))
    X.append(x)
X = np.array(X)
ev = p.evaluate(X)


def h(a):
    return [float(v).hex() for v in np.ravel(a)]


out = {"commit": "5bbc516", "X": h(X), "n_var": p.n_var, "metric_names": list(ev.metric_names),
       "constraint_names": list(ev.constraint_names), "metrics": h(ev.metrics), "constraints": h(ev.constraints),
       "objectives": h(ev.objectives), "fitness": h(ev.fitness), "fitness_raw": h(ev.fitness_raw),
       "weights": h(p.weights), "xl": h(p.xl), "xu": h(p.xu), "norm_min": h(p.normalisation.minimum),
       "norm_max": h(p.normalisation.maximum), "var_names": list(p.var_names)}
with open(sys.argv[1], "w") as fh:
    json.dump(out, fh, indent=1)
print("ok", ev.fitness, file=sys.stderr)
