"""Wall-time budgets: ``run(..., seconds=S)`` ends every kind of method once the clock runs out."""

from __future__ import annotations

import time

import numpy as np
import pytest

from mixopt.optimisers import run
from mixopt.optimisers.base import STATUS_STOPPED
from mixopt.optimisers.testproblems import material_trap, sphere

BIG = 10**7  # an evaluation budget no run below could spend in a test's time


class Slow:
    """``problem`` whose every ``evaluate`` call takes at least ``delay`` seconds."""

    def __init__(self, problem, delay: float):
        self._p, self._delay = problem, delay

    def __getattr__(self, name):
        return getattr(self._p, name)

    def evaluate(self, X):
        time.sleep(self._delay)
        return self._p.evaluate(X)


@pytest.mark.parametrize("method", ("ga", "pso", "de", "pymoo:DE"))
def test_population_methods_stop_on_the_clock(method):
    r = run(Slow(sphere(), 0.01), method, budget=BIG, seconds=0.3, rng=0)
    assert r.nfev < BIG and r.extra["wall_budget"] == {"seconds": 0.3, "spent": True}
    assert r.status != STATUS_STOPPED and "wall budget of 0.3 s spent" in r.message
    assert r.wall_time_s >= 0.3  # it ran until the clock, not less


def test_without_seconds_the_budget_alone_decides():
    r = run(Slow(sphere(), 0.001), "de", budget=400, rng=0)
    assert r.nfev == 400 and "wall_budget" not in r.extra


def test_a_users_stop_stays_a_stop():
    r = run(sphere(), "ga", budget=BIG, seconds=60.0, rng=0, callback=lambda h: len(h.gen) >= 3)
    assert r.status == STATUS_STOPPED and "wall_budget" not in r.extra


def test_gradient_method_stops_inside_and_before_solves():
    p = Slow(material_trap(), 0.2)  # the screening batch alone takes 0.2 s
    late = run(p, "ipopt-enum", budget=BIG, seconds=0.05, rng=0)
    assert late.extra["wall_budget"]["spent"] and late.extra["solves"][0]["return_status"].startswith("wall budget")
    assert late.njev == 0 and np.isfinite(late.fitness)
    free = run(material_trap(), "ipopt-enum", budget=BIG, rng=0)
    assert free.njev > 0 and "wall_budget" not in free.extra


@pytest.mark.parametrize("bad", (0, -1.0, float("nan"), "3", True))
def test_bad_seconds_named(bad):
    with pytest.raises(ValueError, match="seconds must be a positive number"):
        run(sphere(), "ga", budget=100, seconds=bad)
