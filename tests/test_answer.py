"""The benchmark's answer opens the report (mixopt.studies.answer): the suite's sentences and
figures when the folder has the full suite, the league's answer (and the command that computes
the suite) otherwise; never a quick suite; README.md and index.html open with it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from PIL import Image

from mixopt.commands import report as report_command
from mixopt.studies import answer as A
from mixopt.studies.site import index_html
from mixopt.studies.verdicts import BEGIN as VERDICTS_BEGIN

RESULTS = Path(__file__).resolve().parents[1] / "results"


def _suite_doc(quick: bool = False) -> dict:
    return {"quick": quick, "budgets": [300, 1000, 50000], "problems": {"g6": {}, "mixing_arm": {}},
            "summary": ["up to 1,000 evaluation-equivalents the evolutionary family wins on 2 of 2 problems",
                        "above, the gradient family wins on 1 of 1"]}


@pytest.fixture
def folder(tmp_path) -> Path:
    """The committed league.json (the fallback answer) and its ECDF, in a fresh folder."""
    for name in ("league.json", "league_ecdf.png"):
        shutil.copy2(RESULTS / name, tmp_path / name)
    return tmp_path


def _with_suite(folder: Path, quick: bool = False) -> Path:
    (folder / "suite.json").write_text(json.dumps(_suite_doc(quick)))
    for f in A.ANSWER_FIGURES:
        Image.new("RGB", (4, 3), "white").save(folder / f)
    return folder


def test_the_suite_gives_the_answer_with_its_figures(folder):
    md = A.answer_markdown(_with_suite(folder))
    assert md.startswith(f"## {A.HEADING}")
    assert "- Up to 1,000 evaluation-equivalents the evolutionary family wins on 2 of 2 problems." in md
    assert "2 problems, budgets 300 to 50,000" in md
    assert all(f"({f})" in md for f in A.ANSWER_FIGURES) and "has not been computed" not in md


def test_without_the_suite_the_league_answers_and_names_the_command(folder):
    md = A.answer_markdown(folder)
    assert "has not been computed" in md and f"`{A.SUITE_COMMAND}`" in md
    assert "at equal cost" in md.lower()  # the league's own sentences
    assert "(league_ecdf.png)" in md and "suite_winner_map" not in md


def test_a_quick_suite_is_never_the_answer(folder):
    md = A.answer_markdown(_with_suite(folder, quick=True))
    assert "has not been computed" in md and "suite_winner_map" not in md


def test_a_damaged_suite_document_falls_back_to_the_league(folder):
    (folder / "suite.json").write_text('{"quick": false, "summ')
    assert "has not been computed" in A.answer_markdown(folder)


def test_nothing_at_all_says_what_is_missing(tmp_path):
    lines, figures = A.answer_lines(tmp_path)
    assert figures == [] and any("league.json" in line and "missing" in line for line in lines)


def test_the_page_opens_with_the_answer_and_shows_each_figure_once(folder):
    page = index_html(_with_suite(folder))
    assert page.index('id="answer"') < page.index('id="verdicts"')
    assert page.count("<img") == len(list(folder.glob("*.png")))
    assert "**" not in page.split('id="answer"')[1].split("</section>")[0]  # Markdown turned into HTML


def test_the_readme_opens_with_the_answer_and_a_rewrite_replaces_it(folder):
    readme = folder / "README.md"
    readme.write_text(f"# results/\n\n{VERDICTS_BEGIN}\nold table\n<!-- end of the verdict table -->\n\ntext\n")
    A.write_readme_answer(folder)
    first = readme.read_text()
    assert first.index(A.BEGIN) < first.index(VERDICTS_BEGIN) and first.endswith("text\n")
    _with_suite(folder)
    A.write_readme_answer(folder)
    second = readme.read_text()
    assert second.count(A.BEGIN) == 1 and "has not been computed" not in second and "Up to 1,000" in second
    A.write_readme_answer(folder)
    assert readme.read_text() == second


def test_the_report_command_writes_the_answer_above_the_verdicts(tmp_path):
    for p in [*RESULTS.glob("*.json"), *RESULTS.glob("*.md"), *RESULTS.glob("*.png")]:
        shutil.copy2(p, tmp_path / p.name)
    assert report_command.main(["--results", str(tmp_path)]) == 0
    text = (tmp_path / "README.md").read_text()
    assert text.index(A.BEGIN) < text.index(VERDICTS_BEGIN)
