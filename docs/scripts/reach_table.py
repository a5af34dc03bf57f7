"""The equal-reach table of ``docs/tuning.md`` (Changes 6), generated from the catalogue::

    .venv/bin/python docs/scripts/reach_table.py          # print it
    .venv/bin/python docs/scripts/reach_table.py --write  # replace it in docs/tuning.md
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from orchestration.tuning.reach import reach_markdown

DOC = Path(__file__).resolve().parents[1] / "tuning.md"
MARKS = ("<!-- reach-table -->", "<!-- /reach-table -->")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="replace the table in tuning.md")
    table = reach_markdown()
    if not parser.parse_args().write:
        print(table)
        return
    text = DOC.read_text(encoding="utf-8")
    pattern = re.escape(MARKS[0]) + ".*?" + re.escape(MARKS[1])
    DOC.write_text(re.sub(pattern, lambda _: f"{MARKS[0]}\n{table}\n{MARKS[1]}", text,
                          flags=re.S), encoding="utf-8")


if __name__ == "__main__":
    main()
