"""Declared constraint handling: every method says how it treats the constraints, and every
adapter whose library has its own constraint handling offers it (``constraints="native"``)
beside the protocol's penalty, and hands the library what it declares."""

from __future__ import annotations

import pytest
from test_league import F_REF, REF, fake, settings

from mixopt.optimisers import PEER_METHODS, base, methods, resolve, run
from mixopt.optimisers import testproblems as tp
from mixopt.optimisers.base import STATUS_SUCCESS
from mixopt.optimisers.peers import CONSTRAINT_HANDLING, NATIVE_METHODS, Objective
from mixopt.studies import league as L
from mixopt.studies.league_report import report, run_row

#: the NLopt gradient methods: the constraints always go to NLopt ("exact" on a CasADi model)
GRADIENT_PEERS = ("nlopt:MMA", "nlopt:SLSQP")
#: libraries that refuse or ignore constraints (pygmo's sade and pso_gen raise on them;
#: optuna's CMA-ES sampler does not read a trial's constraints)
PENALTY_ONLY = ("pygmo:sade", "pygmo:pso_gen", "optuna:CmaEs")


def _budget(method: str) -> int:
    return 12 if method == "egobox:Egor" else 60  # EGO refits its kriging models at every evaluation


def test_every_builtin_method_declares_its_handling():
    builtin = [m for m in methods() if m not in PEER_METHODS and resolve(m).__module__.startswith("mixopt.optimisers.")]
    assert {"ga", "pso", "de", "nsga2", "sqp", "ipopt-enum", "minlp", "memetic"} <= set(builtin)
    for m in builtin:
        assert m in base.CONSTRAINT_HANDLING, f"{m} does not declare its constraint handling"
        assert set(base.CONSTRAINT_HANDLING[m].split("+")) <= set(CONSTRAINT_HANDLING), m


def test_every_adapter_is_native_capable_penalty_only_or_gradient():
    assert set(NATIVE_METHODS) | set(PENALTY_ONLY) | set(GRADIENT_PEERS) == set(PEER_METHODS)
    assert len(NATIVE_METHODS) + len(PENALTY_ONLY) + len(GRADIENT_PEERS) == len(PEER_METHODS)


@pytest.mark.parametrize("method", PENALTY_ONLY)
def test_native_is_refused_where_the_library_has_none(method):
    with pytest.raises(ValueError, match=rf"{method}: option 'constraints' must be one of \('penalty',\)"):
        run(tp.material_trap(), method, budget=10, constraints="native")


@pytest.mark.parametrize("method", GRADIENT_PEERS)
def test_the_nlopt_gradient_methods_refuse_the_penalty(method):
    with pytest.raises(ValueError, match=rf"{method}: option 'constraints' must be one of \('native',\)"):
        run(tp.material_trap(), method, budget=10, constraints="penalty")


CASES = ([(m, "native", "native") for m in NATIVE_METHODS] + [(m, "penalty", "penalty") for m in PEER_METHODS
                                                               if m not in GRADIENT_PEERS]
         + [(m, None, "exact") for m in GRADIENT_PEERS])


@pytest.mark.parametrize(("method", "constraints", "declared"), CASES,
                         ids=[f"{m}-{c or 'default'}" for m, c, _ in CASES])
def test_the_library_gets_what_the_record_declares(monkeypatch, method, constraints, declared):
    """A run that declares "native" or "exact" never asks for the penalised fitness, and a
    "penalty" run never for the unpenalised fitness and the constraints (the other one
    raises, and a raising objective ends the run in an error record)."""
    def refused(*args, **kwargs):
        raise AssertionError(f"{method} declared {declared!r} but asked for the other objective")

    monkeypatch.setattr(Objective, "native" if declared == "penalty" else "fitness", refused)
    kw = {} if constraints is None else {"constraints": constraints}
    rec = run(tp.material_trap(), method, budget=_budget(method), rng=0, **kw)
    assert rec.status == STATUS_SUCCESS, rec.message
    assert rec.extra["constraint_handling"] == declared
    assert rec.options.get("constraints", "penalty") == ("native" if declared == "exact" else declared)


@pytest.mark.parametrize("method", ["pymoo:GA", "pymoo:DE"])
def test_pymoo_feasibility_rules_choose_as_the_penalty_does(method):
    """The protocol's penalty orders designs as Deb's feasibility rules, pymoo's own handling of
    ``G``, do: the same seed gives the same designs under both (and without ``G``, pymoo would
    maximise the unpenalised fitness, which G04's constraints cut)."""
    pen, nat = (run(tp.g04(), method, budget=1000, rng=3, constraints=c) for c in ("penalty", "native"))
    assert nat.extra["constraint_handling"] == "native" and pen.extra["constraint_handling"] == "penalty"
    assert nat.x == pen.x and nat.fitness == pen.fitness and nat.feasible
    assert nat.history.best == pen.history.best


def test_the_league_carries_the_declaration():
    """league.json's rows and league.md's table show each run's declared handling (a method
    whose runs differ shows both)."""
    n = L.MIN_CHAMPION_RUNS
    recs = [{**fake("ipopt-enum", i, F_REF * 1.0001), "extra": {"constraint_handling": "exact"}} for i in range(n)]
    recs += [{**fake("pymoo:DE", i, F_REF * 1.1), "extra": {"constraint_handling": ("penalty", "native")[i % 2]}}
             for i in range(n)]
    assert [run_row(r, F_REF, 2.0)["constraint_handling"] for r in recs[n:n + 2]] == ["penalty", "native"]
    doc = {"code_version": "test", "machine": {"cpus": 2}, "jobs": 1, "study_wall_time_s": 1.0,
           **L.analyse(recs, settings(("ipopt-enum", "pymoo:DE"), runs=n), REF)}
    table = report(doc).split("## Per method")[1].split("\n\n")[1]  # the first table after the heading
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in table.splitlines()}
    column = rows["method"].index("constraints")
    assert rows["ipopt-enum"][column] == "exact" and rows["pymoo:DE"][column] == "native/penalty"
