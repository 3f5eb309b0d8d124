"""The study contract of the harness: the one JSON writer, the one header, the verdict vocabulary,
the contract's document checks, the reading of documents written before it, and discovery."""

from __future__ import annotations

import json
import re
import sys
import tomllib
import types
from pathlib import Path

import numpy as np
import pytest

from mixopt.harness.contract import LEGACY_VERDICTS, MissingRuns, StudyContract, Verdict, discover, require_finished
from mixopt.harness.io import HEADER, header, jsonable, write_json


def _study(**kw) -> StudyContract:
    return StudyContract(**{"name": "demo", "title": "Demo", "analysis": len, "report": lambda doc: "# Demo\n",
                            "outputs": lambda doc, out: [out / "demo.png"], **kw})


def test_the_writer_takes_numpy_values_and_names_what_it_cannot(tmp_path):
    p = write_json(tmp_path / "a.json", {"b": np.bool_(True), "i": np.int32(3), "f": np.float64(0.5),
                                         "a": np.arange(3)}, indent=1)
    assert json.loads(p.read_text()) == {"b": True, "i": 3, "f": 0.5, "a": [0, 1, 2]}
    assert p.read_text().endswith("}\n")
    with pytest.raises(TypeError, match="set is not JSON serializable"):
        jsonable({1})
    with pytest.raises(ValueError):
        write_json(tmp_path / "nan.json", {"x": float("nan")}, allow_nan=False)
    assert not (tmp_path / "nan.json").exists()


def test_the_header_opens_the_document_in_its_order():
    h = header({"seed": 1}, quick=0)
    assert tuple(h) == HEADER and h["settings"] == {"seed": 1} and h["quick"] is False
    assert len(h["code_version"]) == 16 and h["machine"]["cpus"] >= 1
    doc = {**h, "settings": {"seed": 2}, "body": 1}  # an analysis' settings keep the header's place
    assert tuple(doc)[:4] == HEADER and doc["settings"] == {"seed": 2}


def test_one_verdict_vocabulary():
    assert Verdict.read("partly") is Verdict.PARTLY == "partly reproduced"  # the old spelling
    assert Verdict.read(" reproduced ") is Verdict.REPRODUCED
    assert LEGACY_VERDICTS == {"partly": "partly reproduced"}
    with pytest.raises(ValueError, match="unknown verdict 'mostly'"):
        Verdict.read("mostly")
    assert json.dumps({"v": Verdict.PARTLY}) == '{"v": "partly reproduced"}' and f"{Verdict.PARTLY}" == "partly reproduced"
    R, N, P = Verdict.REPRODUCED, Verdict.NOT_REPRODUCED, Verdict.PARTLY
    assert Verdict.combine([R, R]) is R and Verdict.combine([N, "not reproduced"]) is N
    assert Verdict.combine([R, N]) is P and Verdict.combine([R, None]) is P and Verdict.combine([R, "partly"]) is P
    assert Verdict.combine([]) is Verdict.NOT_MEASURED


def test_a_contract_names_its_files_and_refuses_what_it_cannot_be():
    s = _study(claims={"C3": str})
    assert (s.document, s.report_file, s.command) == ("demo.json", "demo.md", "python3 tasks.py run demo")
    with pytest.raises(ValueError, match="lower-case identifier"):
        _study(name="Demo Study")
    with pytest.raises(ValueError, match="claim ids are C<number>"):
        _study(claims={"claim 3": str})
    with pytest.raises(ValueError, match="names claims it does not judge"):
        _study(legacy_claims={"C1": ("paper", "C1")})
    with pytest.raises(ValueError, match="report must be a function"):
        _study(report=None)


def test_the_writer_of_a_study_refuses_a_document_without_the_header_or_with_an_old_verdict(tmp_path):
    s = _study(claims={"C3": str}, indent=2)
    good = {**header({"x": 1}, quick=True), "claims": {"C3": {"verdict": Verdict.PARTLY}}, "v": np.float32(1.5)}
    assert s.problems(good) == [] and s.with_header({"settings": {"x": 1}, "b": 2}, quick=True, e=3) == {
        **header({"x": 1}, quick=True), "e": 3, "b": 2}
    # the document, then the report, then the outputs
    assert s.write_outputs(good, tmp_path) == [tmp_path / "demo.json", tmp_path / "demo.md", tmp_path / "demo.png"]
    p = tmp_path / "demo.json"
    assert (tmp_path / "demo.md").read_text() == "# Demo\n"
    assert p.read_bytes() == write_json(tmp_path / "b.json", good).read_bytes()
    stored = _study(store=lambda doc: {**doc, "v": 0})
    stored.write_outputs(good, tmp_path / "s")
    assert json.loads((tmp_path / "s" / "demo.json").read_text())["v"] == 0
    bad = [({"settings": {}, **good}, "opens with the header"),
           ({**good, "claims": {"C3": {"verdict": "partly"}}}, "claims.C3.verdict must be one of"),
           ({k: v for k, v in good.items() if k != "claims"}, "holds them under 'claims'"),
           ({**good, "quick": "no"}, "quick a truth value")]
    for doc, msg in bad:
        assert any(msg in e for e in s.problems(doc)), (msg, s.problems(doc))
        with pytest.raises(ValueError, match=msg):
            s.write_document(doc, tmp_path / "refused")
    assert not (tmp_path / "refused").exists()  # nothing written


def test_a_document_written_before_the_contract_reads_as_today(tmp_path):
    s = _study(claims={"C9": str, "C12": str}, legacy_claims={"C9": ("paper", "C9"), "C12": ("c12",)})
    old = {"settings": {}, "paper": {"C9": {"verdict": "partly", "verdicts": {"a": "partly", "b": "reproduced"},
                                            "rows": {"r": {"verdict": "partly"}}}},
           "c12": {"verdict": "not reproduced", "parts": {"best": {"verdict": "partly"}}},
           "notes": {"verdict": "partly"}}
    new = s.upgrade(old)
    assert new["claims"]["C9"] == {"verdict": "partly reproduced", "verdicts": {"a": "partly reproduced",
                                                                                "b": "reproduced"},
                                   "rows": {"r": {"verdict": "partly reproduced"}}}
    assert new["claims"]["C12"]["parts"]["best"]["verdict"] == "partly reproduced"
    assert new["notes"] == {"verdict": "partly"} and new["paper"] == old["paper"]  # the rest as it was
    assert s.upgrade({"x": 1}) == {"x": 1}
    (tmp_path / "demo.json").write_text(json.dumps(old))
    assert s.read(tmp_path)["claims"]["C9"]["verdict"] == "partly reproduced"
    drawn = _study(claims=s.claims, legacy_claims=s.legacy_claims, view=lambda doc: {**doc, "seen": 1},
                   outputs=lambda doc, out: [out / doc["claims"]["C12"]["verdict"], doc["seen"]])  # read upgraded
    assert drawn.figures_from_results(tmp_path) == [tmp_path / "demo.md", tmp_path / "not reproduced", 1]
    assert drawn.figures_from_results(tmp_path / "empty") == []


def test_discovery_finds_each_study_once(tmp_path, monkeypatch):
    pkg = tmp_path / "somestudies"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    make = ("from mixopt.harness.contract import StudyContract\n"
            "STUDY = StudyContract(name={!r}, title='T', analysis=len, report=str, order={})\n")
    (pkg / "b.py").write_text(make.format("second", 1))
    (pkg / "a.py").write_text(make.format("first", 2))
    (pkg / "helper.py").write_text("STUDY = 'not a contract'\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    import somestudies

    assert [s.name for s in discover(somestudies)] == ["second", "first"]  # by order
    (pkg / "c.py").write_text(make.format("first", 3))
    for m in [m for m in sys.modules if m.startswith("somestudies.")]:
        monkeypatch.delitem(sys.modules, m)
    with pytest.raises(ValueError, match="two studies are named 'first': somestudies.a and somestudies.c"):
        discover(somestudies)


def test_missing_runs_are_named_and_stop_the_analysis():
    recs = [{"method": "ga", "task": {"run": 0}, "status": 0, "fitness": 1.0},
            {"method": "ga", "task": {"run": 1}, "status": -1, "message": "boom"}]
    with pytest.raises(MissingRuns, match=r"^2 runs have no finished result \(ga-001, ga-002\)") as e:
        require_finished(["ga-000", "ga-001", "ga-002"], recs)
    assert e.value.missing == {"ga-001": "failed: boom", "ga-002": "not run"}
    assert require_finished(["ga-000", "ga-002"], recs, allow_missing=True) == {"ga-002": "not run"}
    assert require_finished(["ga-000"], recs) == {}


def test_every_committed_document_keeps_its_bytes_through_the_writer():
    """The writer and each study's layout (indent, NaN) give the committed files back byte for byte."""
    from mixopt.studies.catalogue import contracts

    results = Path(__file__).resolve().parents[1] / "results"
    checked = 0
    for c in contracts():
        p = results / c.document
        if p.exists():
            text = p.read_text()
            assert json.dumps(json.loads(text), indent=c.indent, allow_nan=c.allow_nan, default=jsonable) + "\n" == text
            checked += 1
    assert checked >= 12


def _worked_example() -> tuple[str, str, str]:
    """The TOML, the study module and the command of CONTRIBUTING's worked example, as written there."""
    text = (Path(__file__).resolve().parents[1] / "CONTRIBUTING.md").read_text()
    part = text.split("#### Worked example", 1)[1].split("\n## ", 1)[0]
    (toml_text,), (study, command) = re.findall(r"```toml\n(.*?)```", part, re.S), re.findall(r"```python\n(.*?)```",
                                                                                            part, re.S)
    return toml_text, study, command


def test_the_worked_example_of_contributing_follows_the_contract(tmp_path, monkeypatch):
    """CONTRIBUTING's three files of a new study, as they stand there: the study module passes the
    architecture test's contract check and is discovered; its command runs it (2 GA runs),
    writes a document the contract accepts, and its report is redrawn from it; its claim gets
    our figure and the analysis refuses missing runs."""
    from test_architecture import contract_breaches

    from mixopt.studies import claims as C

    toml_text, study_src, command_src = _worked_example()
    table = {**C.claims(), **tomllib.loads(toml_text)}
    monkeypatch.setattr(C, "claims", lambda: table)  # claims.toml with the example's C20
    pkg = tmp_path / "examplepkg"
    (pkg / "studies").mkdir(parents=True)
    for init in (pkg / "__init__.py", pkg / "studies" / "__init__.py"):
        init.write_text("")
    (pkg / "studies" / "ga_spread.py").write_text(study_src)
    assert contract_breaches(pkg, "examplepkg") == []
    monkeypatch.syspath_prepend(str(tmp_path))
    import examplepkg.studies

    (study,) = discover(examplepkg.studies)
    mod = sys.modules["examplepkg.studies.ga_spread"]
    monkeypatch.setitem(sys.modules, "mixopt.studies.ga_spread", mod)  # where the command imports it from
    command = types.ModuleType("ga_spread_command")
    exec(compile(command_src, "commands/ga_spread.py", "exec"), command.__dict__)  # the example as written
    out = tmp_path / "out"
    assert command.main(["--runs", "2", "--jobs", "1", "--no-progress", "--out", str(out)]) == 0
    doc = json.loads((out / "ga_spread.json").read_text())
    assert study.problems(doc) == [] and doc["quick"] is True and len(doc["fitness"]) == 2
    assert doc["claims"]["C20"]["verdict"] in ("reproduced", "not reproduced")
    md = (out / "ga_spread.md").read_text()
    (out / "ga_spread.md").unlink()
    assert study.figures_from_results(out) == [out / "ga_spread.md"] and (out / "ga_spread.md").read_text() == md
    assert re.fullmatch(r"spread \d+\.\d % over seeds", study.claims["C20"](doc["claims"]["C20"]))
    with pytest.raises(MissingRuns, match="ga-000"):
        mod.analyse([], doc["settings"])
