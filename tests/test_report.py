"""The verdict table and the report page are generated from the results folder alone.

Runs on copies of the committed results in a temporary folder (``results/`` is never written):
each claim gets a row with the JSON's verdict; a missing study gives "not run" and a study
JSON without the fields read gives an "unknown" row that says so; the README table is
inserted once and replaced in place; the page inlines every figure and links every JSON.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import pytest

from mixopt.commands.report import main as report_main
from mixopt.harness.html_page import markdown_tables, table
from mixopt.studies.catalogue import claim_sources
from mixopt.studies.claims import claims
from mixopt.studies.site import index_html
from mixopt.studies.verdicts import BEGIN, END, readme_with_table, verdict_markdown, verdict_rows

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"
VERDICTS = {"reproduced", "partly reproduced", "not reproduced"}


@pytest.fixture()
def results(tmp_path) -> Path:
    for p in [*RESULTS.glob("*.json"), *RESULTS.glob("*.md"), *RESULTS.glob("*.png")]:
        shutil.copy2(p, tmp_path / p.name)
    return tmp_path


def test_every_claim_has_a_row_with_the_verdict_its_json_gives(results):
    rows = verdict_rows(results)
    assert [r.claim for r in rows] == list(claim_sources()) == [f"C{i}" for i in range(1, 20)]  # C1-C19, in order
    for r in rows:
        assert r.verdict in VERDICTS, r
        study = claim_sources()[r.claim]
        raw = study.read(results)["claims"][r.claim]["verdict"]  # the committed JSON, as the contract reads it
        assert r.verdict == raw and r.source == study.document
        assert r.ours and not r.ours.startswith("(not in")
        if r.claim in claims():
            assert r.paper == claims()[r.claim]["claim"] and r.where == claims()[r.claim]["where"]


def test_our_figure_comes_from_the_json(results):
    p = results / "before_after.json"
    doc = json.loads(p.read_text())
    doc["claims"]["C1"]["ours_pct"] = -42.25
    p.write_text(json.dumps(doc))
    (c1,) = [r for r in verdict_rows(results) if r.claim == "C1"]
    assert c1.ours == "-42.2 %" or c1.ours == "-42.3 %"


def test_a_missing_study_and_a_stale_one_show_in_the_table(results):
    (results / "sensitivity.json").unlink()
    p = results / "surfaces.json"
    doc = json.loads(p.read_text())
    del doc["claims"]["C15"]["ours"]
    p.write_text(json.dumps(doc))
    rows = {r.claim: r for r in verdict_rows(results)}
    assert rows["C12"].verdict == "not run"
    assert rows["C15"].verdict == "unknown" and rows["C15"].ours.startswith("(not in surfaces.json")


def test_the_readme_table_is_inserted_once_then_replaced_in_place():
    md = verdict_markdown(verdict_rows(RESULTS))
    readme = "# results/\n\nSome text.\n"
    once = readme_with_table(readme, md)
    assert once.startswith("# results/\n\n" + BEGIN) and once.count(BEGIN) == once.count(END) == 1
    assert once.endswith("Some text.\n")
    assert readme_with_table(once, md) == once
    changed = readme_with_table(once, md.replace("reproduced", "REPRO"))
    assert changed.count(BEGIN) == 1 and "REPRO" in changed and changed.endswith("Some text.\n")


def test_the_report_command_writes_the_page_and_the_readme_table(results, capsys):
    assert report_main(["--results", str(results)]) == 0
    assert (results / "index.html").exists()
    text = (results / "README.md").read_text()
    assert text.count(BEGIN) == 1 and text.index(BEGIN) < text.index("## The design problem")
    assert report_main(["--results", str(results / "nope")]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_the_page_inlines_every_figure_and_links_every_json(results):
    page = index_html(results)
    pngs = sorted(results.glob("*.png"))
    assert page.count('<img src="data:image/png;base64,') == len(pngs) > 0
    for p in results.glob("*.json"):
        assert f'href="{p.name}"' in page
    assert not re.search(r'(src|href)="https?://', page)
    assert page.count('class="sortable"') >= 1 + sum(len(markdown_tables((results / n).read_text()))
                                                      for n in ("compare.md", "league.md"))


def test_markdown_tables_reads_headings_cells_and_escaped_pipes():
    md = "# A\n\n| x | y |\n|---|---|\n| 1 | `a \\| b` |\n| 2 | **c** |\n\ntext\n## B\n| z |\n|---|\n| 3 |\n"
    assert markdown_tables(md) == [("A", ["x", "y"], [["1", "a | b"], ["2", "c"]]), ("B", ["z"], [["3"]])]


def test_table_escapes_cells_and_refuses_a_ragged_row():
    assert "&lt;b&gt;" in table(["a"], [["<b>"]])
    with pytest.raises(ValueError, match="2 cells, the header 1"):
        table(["a"], [["1", "2"]])
