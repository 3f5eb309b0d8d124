"""Every adapter seeds through its library: the record depends on ``rng`` alone, not on the
global ``random`` and ``numpy.random`` states, and those states are left as they were.

``tests/test_plugins.py`` checks that the states are kept and that a seed repeats its record
with the global states unchanged in between; here the global states differ between the two
runs of a seed, so an adapter (or a library inside it) that drew from them unseeded would
give two records. Every handling each adapter offers is run: its default, ``"native"``
where it has it, and the NLopt gradient methods on the material trap's CasADi model
(``"exact"``; the default problem's model is in ``tests/test_peers_nlopt.py``).
"""

from __future__ import annotations

import json
import random

import numpy as np
import pytest

from mixopt.optimisers import PEER_METHODS, run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.peers import NATIVE_METHODS

CASES = [(m, None) for m in PEER_METHODS] + [(m, "native") for m in NATIVE_METHODS]


def _global_state():
    return random.getstate(), np.random.get_state()[1].tobytes(), np.random.get_state()[2]  # noqa: NPY002 - the global stream under test


def _comparable(rec) -> str:
    d = rec.to_json()
    for k in rec.TIMING_FIELDS:
        d.pop(k)
    return json.dumps(d, sort_keys=True)


@pytest.mark.parametrize(("method", "constraints"), CASES, ids=[f"{m}-{c or 'default'}" for m, c in CASES])
def test_the_record_depends_on_the_seed_alone(method, constraints):
    budget = 12 if method == "egobox:Egor" else 60
    kw = {} if constraints is None else {"constraints": constraints}
    recs = []
    for global_seed in (12345, 678):
        random.seed(global_seed)
        np.random.seed(global_seed)  # noqa: NPY002 - a known global state, different for each run
        before = _global_state()
        recs.append(run(tp.material_trap(), method, budget=budget, rng=3, **kw))
        assert _global_state() == before, "the run changed the global random state"
    a, b = recs
    assert a.status == 0, a.message
    assert _comparable(a) == _comparable(b)
    if method in ("nlopt:MMA", "nlopt:SLSQP"):
        assert a.extra["constraint_handling"] == "exact" and a.njev > 0
