"""The study report: the answer and the verdict table into ``results/README.md``, and one self-contained ``results/index.html``.

Reads only the committed files of the results folder (no run). The benchmark's answer
(:mod:`mixopt.studies.answer`: the suite's, or the league's until the suite is computed) opens
``README.md`` and ``index.html``; the verdict table, claim by claim, is generated from the
study JSON and ``mixopt/studies/data/claims.toml`` and written below the answer in
``README.md`` there (between two marker comments, replacing the previous table);
``index.html`` shows the same table, the comparison's and the league's tables (sortable), every
figure (inlined) and links to the JSON. Open it straight from disk: it needs no server and
loads nothing from the network. ``mixopt figures`` redraws the figures first, if wanted.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from mixopt.commands.common import RESULTS, OneLineParser
from mixopt.studies.answer import write_readme_answer
from mixopt.studies.catalogue import claim_sources
from mixopt.studies.site import build_index, table_reports
from mixopt.studies.verdicts import verdict_markdown, verdict_rows, write_readme_table


def inputs_error(results: Path) -> str | None:
    """Why the report cannot be made from ``results`` (one line), or None: no study document
    there at all (the table would be "not run" throughout, over the committed one), or one
    that is damaged (truncated, not UTF-8, not JSON), named with the command that rewrites it."""
    documents = {study.document: study.command for study in claim_sources().values()}
    present = [n for n in documents if (results / n).is_file()]
    if not present:
        return (f"no study document in {str(results)!r} (none of {sorted(documents)}): run the studies first, or "
                "give --results the folder that holds them")
    for name in [*present, *(n for n, _ in table_reports() if (results / n).is_file())]:
        path = results / name
        try:
            text = path.read_bytes().decode("utf-8")
            if name.endswith(".json"):
                json.loads(text)
        except ValueError as e:  # UnicodeDecodeError and JSONDecodeError alike
            redo = documents.get(name) or documents.get(name.replace(".md", ".json"), "the study")
            return f"{path} is damaged ({type(e).__name__}: {e}); regenerate it with `{redo}`, or remove it"
    return None


def main(argv=None) -> int:
    p = OneLineParser(prog="mixopt report", description=__doc__.splitlines()[0])
    p.add_argument("--results", default=None, help="results folder to read and write (default: results/)")
    p.add_argument("--no-readme", action="store_true",
                   help="leave README.md as it is (write index.html only)")
    p.add_argument("--print", dest="print_table", action="store_true",
                   help="also print the verdict table (Markdown) on stdout")
    args = p.parse_args(argv)
    results = Path(args.results) if args.results else RESULTS
    if not results.is_dir():
        print(f"report: error: --results {str(results)!r} is not a folder", file=sys.stderr)
        return 2
    err = inputs_error(results)
    if err:
        print(f"report: error: {err}", file=sys.stderr)
        return 2
    rows = verdict_rows(results)
    written = [build_index(results)]
    if not args.no_readme:
        write_readme_table(results)
        written.append(write_readme_answer(results))  # the answer above the verdict table
    if args.print_table:
        print(verdict_markdown(rows))
    counts: dict[str, int] = {}
    for r in rows:
        counts[r.verdict] = counts.get(r.verdict, 0) + 1
    print("report: " + ", ".join(f"{n} {v}" for v, n in counts.items()) + "; wrote:")
    for w in written:
        print(f"  {w}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
