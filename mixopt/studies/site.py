"""The study report in the browser: one self-contained ``results/index.html``.

It holds, from the results folder alone (no run, no server, nothing from the network): first
the benchmark's answer, gradient or evolutionary, with the suite's winner map and runtime ECDF
(:mod:`mixopt.studies.answer`); then the paper's claims: the
verdict table (:mod:`mixopt.studies.verdicts`); the tables of the studies whose contract asks for
them (:attr:`~mixopt.harness.contract.StudyContract.tables`: the comparison's and the league's),
read back from their Markdown reports and sortable by a click on a column header; every PNG of
the folder, inlined as a data URI and grouped by study (the study whose name starts its file
name, in the studies' order); and relative links to every JSON and Markdown file beside it.
"""

from __future__ import annotations

import html
from pathlib import Path

from mixopt.harness.html_page import figure, markdown_tables, page, table
from mixopt.harness.io import atomic_write
from mixopt.studies.answer import answer_html
from mixopt.studies.catalogue import contracts
from mixopt.studies.verdicts import verdict_rows

__all__ = ["build_index", "figure_groups", "index_html", "table_reports"]


def figure_groups() -> dict[str, str]:
    """Figure-name prefix (a study's name) -> the study's heading, in the order the page shows them."""
    return {c.name: c.title for c in contracts()}


def table_reports() -> tuple[tuple[str, str], ...]:
    """``(report, heading)`` of each study whose report's tables the page shows, sortable."""
    return tuple((c.report_file, c.tables) for c in contracts() if c.tables)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() else "-" for c in text.lower()).strip("-")


def _verdict_section(results: Path) -> str:
    rows = verdict_rows(results)
    body = [[r.claim, f"{r.paper} ({r.where})" if r.where else r.paper, r.ours, r.verdict,
             f"<code>{html.escape(r.command)}</code>", f'<a href="{html.escape(r.source)}">{html.escape(r.source)}</a>']
            for r in rows]
    header = ["claim", "paper (section)", "ours", "verdict", "command", "data"]
    return ('<section id="verdicts"><h2>Verdicts, claim by claim</h2>'
            "<p>Our figure beside the paper's for every claim, from the committed JSON and "
            "<code>mixopt/studies/data/claims.toml</code>. Click a column header to sort.</p>"
            + table(header, body, verdict_column="verdict", raw_columns=("command", "data")) + "</section>")


def _tables_section(results: Path) -> str:
    parts = []
    for name, title in table_reports():
        p = results / name
        if not p.exists():
            parts.append(f"<h3>{html.escape(title)}</h3><p>{html.escape(name)} is missing: run the study.</p>")
            continue
        parts.append(f'<h3 id="{_slug(title)}">{html.escape(title)} (<a href="{name}">{name}</a>)</h3>')
        for heading, header, rows in markdown_tables(p.read_text()):
            parts.append(f"<h4>{html.escape(heading)}</h4>" + table(header, rows))
    return '<section id="tables"><h2>Tables</h2>' + "".join(parts) + "</section>"


def _study_of(png: Path, studies: dict[str, str]) -> str:
    return next((k for k in sorted(studies, key=len, reverse=True) if png.stem.startswith(k)), "other")


def _figures_section(results: Path, shown: frozenset[str] = frozenset()) -> str:
    """Every PNG of ``results`` but those already ``shown`` (by the answer), grouped by study."""
    studies = figure_groups()
    groups: dict[str, list[Path]] = {}
    for png in sorted(p for p in results.glob("*.png") if p.name not in shown):
        groups.setdefault(_study_of(png, studies), []).append(png)
    parts = []
    for key in [*studies, "other"]:
        if key not in groups:
            continue
        title = studies.get(key, "Other figures")
        parts.append(f'<h3 id="fig-{_slug(key)}">{html.escape(title)}</h3>')
        parts += [figure(p, p.name) for p in groups[key]]
    return '<section id="figures"><h2>Figures</h2>' + "".join(parts) + "</section>"


def _files_section(results: Path) -> str:
    items = []
    for p in sorted([*results.glob("*.json"), *results.glob("*.md")]):
        kb = p.stat().st_size / 1024
        items.append(f'<li><a href="{html.escape(p.name)}">{html.escape(p.name)}</a> ({kb:.0f} kB)</li>')
    return ('<section id="files"><h2>Data and reports</h2><p>The files beside this page (relative links).</p><ul>'
            + "".join(items) + "</ul></section>")


def index_html(results: str | Path) -> str:
    """The whole page for the results folder ``results``."""
    results = Path(results)
    nav = ('<nav><a href="#answer">the answer</a><a href="#verdicts">verdicts</a><a href="#tables">tables</a>'
           '<a href="#figures">figures</a><a href="#files">data</a></nav>')
    intro = ("<p>Every number here is measured on <strong>our</strong> model of the arm, not the paper's "
             '(see <a href="README.md">README.md</a>). Regenerate this page with <code>mixopt report</code> '
             "(<code>python3 tasks.py run report</code>): it reads the committed files only.</p>")
    answer, shown = answer_html(results)
    body = nav + intro + answer + _verdict_section(results) + _tables_section(results) + \
        _figures_section(results, frozenset(shown)) + _files_section(results)
    return page("mixopt: gradient or evolutionary, and the paper's claims on our model", body)


def build_index(results: str | Path, out: str | Path | None = None) -> Path:
    """Write :func:`index_html` of ``results`` to ``out`` (default ``results/index.html``)."""
    out = Path(out) if out is not None else Path(results) / "index.html"
    return atomic_write(out, index_html(results))
