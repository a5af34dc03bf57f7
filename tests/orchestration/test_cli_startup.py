"""The command line imports a sub-command only when it runs (issue 13, item 1).

No timing here (benchmarks/ measures it): these tests check what is imported and that the
lazy listing says what the commands themselves say.
"""

from __future__ import annotations

import subprocess
import sys

import click
import pytest
from click.testing import CliRunner

from orchestration.cli import COMMANDS, load_command, main

HEAVY = ("numpy", "pandas", "cv2", "scipy", "fmpy", "ruckig", "matplotlib", "pyarrow",
         "pydantic", "dask", "distributed", "lxml", "pythonfmu", "pythonfmu3")


def _imported_by(*args: str) -> set[str]:
    """Top-level modules imported by ``contouring ARGS`` in a fresh interpreter."""
    code = ("import sys\nfrom orchestration.cli import main\n"
            f"try:\n    main({list(args)!r})\nexcept SystemExit:\n    pass\n"
            "print(' '.join(sorted({m.partition('.')[0] for m in sys.modules})))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    return set(out.split("\n")[-2].split())


def test_help_imports_no_heavy_module():
    loaded = _imported_by("--help")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)
    assert "orchestration.cli.run" not in loaded


@pytest.mark.parametrize("command", [*COMMANDS, "fmus container", "fmus build"])
def test_every_commands_help_imports_no_heavy_module(command):
    """Each command imports what its work needs when it runs: its --help (the options, the
    choices of readings, plants, engines) needs none of it (issue 17, item 7)."""
    loaded = _imported_by(*command.split(), "--help")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_lazy_listing_is_each_commands_own_help():
    for name, (_, _, short) in COMMANDS.items():
        command = load_command(name)
        assert command.name == name
        assert command.help.split("\n\n")[0].replace("\n", " ").strip() == short


def test_help_lists_every_command_like_an_eager_group():
    eager = click.Group("contouring", help=main.help,
                        params=main.params, context_settings=main.context_settings)
    for name in COMMANDS:
        eager.add_command(load_command(name))
    lazy_out = CliRunner().invoke(main, ["--help"], prog_name="contouring").output
    eager_out = CliRunner().invoke(eager, ["--help"], prog_name="contouring").output
    assert lazy_out == eager_out
    assert CliRunner().invoke(main, ["nonsense"]).exit_code == 2


def test_fmus_group_keeps_its_container_command():
    result = CliRunner().invoke(main, ["fmus", "container", "--help"])
    assert result.exit_code == 0, result.output
