"""The study report: the verdict table into ``results/README.md`` and one self-contained ``results/index.html``.

Reads only the committed files of the results folder (no run): the verdict table, claim by
claim, is generated from the study JSON and ``mixopt/studies/data/claims.toml`` and written at
the top of ``README.md`` there (between two marker comments, replacing the previous table);
``index.html`` shows the same table, the comparison's and the league's tables (sortable), every
figure (inlined) and links to the JSON. Open it straight from disk: it needs no server and
loads nothing from the network. ``mixopt figures`` redraws the figures first, if wanted.
"""

from __future__ import annotations

import sys
from pathlib import Path

from mixopt.commands.common import RESULTS, OneLineParser
from mixopt.studies.site import build_index
from mixopt.studies.verdicts import verdict_markdown, verdict_rows, write_readme_table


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
    rows = verdict_rows(results)
    written = [build_index(results)]
    if not args.no_readme:
        written.append(write_readme_table(results))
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
