"""README's drawing lines work as written (issue 30): the example drawings ship under
examples/drawings/ and every `contouring trajectory examples/drawings/...` line runs."""

import re
import shlex
from pathlib import Path

import pytest
from click.testing import CliRunner

from orchestration.cli import main

ROOT = Path(__file__).resolve().parents[2]
LINES = [line.split("#")[0].split() for line in (ROOT / "README.md").read_text().splitlines()
         if re.match(r"contouring trajectory examples/drawings/\S+\.(svg|dxf|csv) ", line)]


def test_readme_names_the_three_drawings():
    assert {Path(words[2]).name for words in LINES} >= {"drawing.svg", "drawing.dxf", "points.csv"}


@pytest.mark.parametrize("words", LINES, ids=[w[2] for w in LINES])
def test_readme_drawing_line_runs(tmp_path, monkeypatch, words):
    monkeypatch.chdir(ROOT)
    args = words[1:]
    args[args.index("--out") + 1] = str(tmp_path / "ref.csv")
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 0, f"{shlex.join(words)}: {result.output}"
    assert (tmp_path / "ref.csv").is_file() and (tmp_path / "ref.csv.json").is_file()
