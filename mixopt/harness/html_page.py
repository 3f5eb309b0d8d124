"""One self-contained HTML page: escaped tables (sortable by a click on a header), images inlined
as base64 data URIs, and Markdown pipe tables read back into rows.

Nothing the page shows loads from the network or needs a server: the style sheet and the few
lines of sorting script are inline, and every image is a ``data:image/png;base64,...`` URI.
Links (to the JSON files beside the page) are relative, so the page works from any folder the
results are copied to.
"""

from __future__ import annotations

import base64
import html
import re
from pathlib import Path

__all__ = ["data_uri", "figure", "markdown_tables", "page", "table"]

#: sorts a table by the clicked column: numerically when both cells read as numbers, else as text;
#: a second click reverses the order
SORT_JS = """
document.querySelectorAll("table.sortable th").forEach(function (th) {
  th.addEventListener("click", function () {
    var table = th.closest("table"), body = table.tBodies[0], col = th.cellIndex;
    var asc = th.getAttribute("data-order") !== "asc";
    table.querySelectorAll("th").forEach(function (h) { h.removeAttribute("data-order"); });
    th.setAttribute("data-order", asc ? "asc" : "desc");
    var num = function (s) { var v = parseFloat(s.replace(/[^0-9eE+.\\-]/g, "")); return isNaN(v) ? null : v; };
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = a.cells[col].textContent.trim(), y = b.cells[col].textContent.trim();
      var nx = num(x), ny = num(y);
      var c = (nx !== null && ny !== null) ? nx - ny : x.localeCompare(y);
      return asc ? c : -c;
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
"""

STYLE = """
body { font-family: system-ui, sans-serif; margin: 1.5em auto; max-width: 80em; padding: 0 1em; color: #222; }
table { border-collapse: collapse; margin: 0.6em 0 1.2em; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.5em; text-align: left; vertical-align: top; }
th { background: #eef; }
table.sortable th { cursor: pointer; }
table.sortable th[data-order="asc"]::after { content: " \\25B2"; }
table.sortable th[data-order="desc"]::after { content: " \\25BC"; }
figure { display: inline-block; margin: 0.5em 1em 1em 0; max-width: 100%; vertical-align: top; }
figure img { max-width: 100%; height: auto; border: 1px solid #ddd; }
.answer-figures figure { max-width: 48%; }
.answer-figures img { max-height: 55vh; width: auto; }
figcaption { font-size: 0.85em; color: #555; }
.verdict-reproduced { background: #e3f4e3; }
.verdict-partly { background: #fff4d6; }
.verdict-not { background: #fbe3e3; }
nav a { margin-right: 1em; }
"""


def data_uri(path: str | Path, mime: str = "image/png") -> str:
    """The file at ``path`` as a ``data:`` URI (base64)."""
    return f"data:{mime};base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def figure(path: str | Path, caption: str) -> str:
    """An inlined PNG with its caption."""
    cap = html.escape(caption)
    return f'<figure><img src="{data_uri(path)}" alt="{cap}"><figcaption>{cap}</figcaption></figure>'


def _verdict_class(text: str) -> str:
    t = text.strip().lower()
    if t.startswith("not"):
        return "verdict-not"
    if t.startswith("partly"):
        return "verdict-partly"
    if t.startswith("reproduced"):
        return "verdict-reproduced"
    return ""


def table(header: list[str], rows: list[list], *, sortable: bool = True, verdict_column: str | None = None,
          raw_columns: tuple[str, ...] = ()) -> str:
    """An HTML table; every cell is escaped except those of ``raw_columns`` (already HTML).
    Cells of ``verdict_column`` are coloured by their verdict."""
    if any(len(r) != len(header) for r in rows):
        bad = next(r for r in rows if len(r) != len(header))
        raise ValueError(f"table row has {len(bad)} cells, the header {len(header)}: {bad!r}")
    raw = {header.index(c) for c in raw_columns if c in header}
    vcol = header.index(verdict_column) if verdict_column in header else None
    out = [f'<table class="{"sortable" if sortable else "plain"}"><thead><tr>']
    out += [f"<th>{html.escape(str(h))}</th>" for h in header]
    out.append("</tr></thead><tbody>")
    for r in rows:
        cells = []
        for i, c in enumerate(r):
            text = str(c) if i in raw else html.escape(str(c))
            cls = f' class="{_verdict_class(str(c))}"' if i == vcol and _verdict_class(str(c)) else ""
            cells.append(f"<td{cls}>{text}</td>")
        out.append("<tr>" + "".join(cells) + "</tr>")
    out.append("</tbody></table>")
    return "".join(out)


def _clean(text: str) -> str:
    return text.replace("`", "").replace("**", "")


def _cells(line: str) -> list[str]:
    return [c.strip().replace("\\|", "|") for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]


def markdown_tables(markdown: str) -> list[tuple[str, list[str], list[list[str]]]]:
    """Every pipe table of a Markdown text as ``(heading, header, rows)``; ``heading`` is the
    nearest ``#`` heading above the table ('' if none). Backticks and ``**`` are dropped."""
    out, heading, lines, i = [], "", markdown.splitlines(), 0
    while i < len(lines):
        line = lines[i]
        if line.startswith("#"):
            heading = line.lstrip("#").strip()
        if line.startswith("|") and i + 1 < len(lines) and re.match(r"^\|\s*:?-{3,}", lines[i + 1]):
            header = [_clean(c) for c in _cells(line)]
            rows, i = [], i + 2
            while i < len(lines) and lines[i].startswith("|"):
                rows.append([_clean(c) for c in _cells(lines[i])])
                i += 1
            out.append((_clean(heading), header, [r for r in rows if len(r) == len(header)]))
            continue
        i += 1
    return out


def page(title: str, body: str) -> str:
    """A complete HTML document: ``body`` (HTML) under ``title``, with the inline style and the
    table-sorting script."""
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f'<meta name="viewport" content="width=device-width, initial-scale=1">'
            f"<title>{html.escape(title)}</title><style>{STYLE}</style></head>\n"
            f"<body>\n<h1>{html.escape(title)}</h1>\n{body}\n<script>{SORT_JS}</script>\n</body></html>\n")
