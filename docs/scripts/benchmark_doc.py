"""Put a benchmark's report into docs/benchmark.md, keeping the page's hand-written part.

``contouring benchmark --out DIR`` writes ``DIR/report.md`` (tables only) and ``DIR/img/``;
this script replaces the part of ``docs/benchmark.md`` between the two markers below with
that report (its title left out: the page has its own) and copies the figures to
``docs/img/``.  Everything outside the markers (the Reading, written by hand from the
numbers) is kept as it is.  Run::

    .venv/bin/contouring benchmark --out results/bench
    .venv/bin/python docs/scripts/benchmark_doc.py results/bench
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]
BEGIN = "<!-- BEGIN generated: docs/scripts/benchmark_doc.py from contouring benchmark's report.md -->"
END = "<!-- END generated -->"


def splice(page: str, report: str) -> str:
    """``page`` with the text between :data:`BEGIN` and :data:`END` replaced by ``report``
    (its first line, the title, left out)."""
    if BEGIN not in page or END not in page:
        raise SystemExit(f"docs/benchmark.md has no {BEGIN!r} ... {END!r} markers")
    head, rest = page.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    body = report.split("\n", 1)[1].strip() if report.startswith("# ") else report.strip()
    return f"{head}{BEGIN}\n\n{body}\n\n{END}{tail}"


def main(argv: list[str]) -> None:
    if len(argv) != 1:
        raise SystemExit("usage: benchmark_doc.py DIR (the --out of contouring benchmark)")
    out = Path(argv[0])
    report = (out / "report.md").read_text(encoding="utf-8")
    page = DOCS / "benchmark.md"
    page.write_text(splice(page.read_text(encoding="utf-8"), report), encoding="utf-8")
    for png in sorted((out / "img").glob("*.png")):
        shutil.copyfile(png, DOCS / "img" / png.name)
    print(f"wrote {page} and {len(list((out / 'img').glob('*.png')))} figures to {DOCS / 'img'}")


if __name__ == "__main__":
    main(sys.argv[1:])
