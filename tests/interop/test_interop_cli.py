"""``contouring export-ssp``, ``run --ssp [--engine libcosim]`` and ``fmus container``."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from orchestration.cli import main
from orchestration.results import Results

pytestmark = pytest.mark.integration


def test_export_run_and_container_from_the_command_line(circle_csv, tmp_path):
    runner = CliRunner()
    ssp = tmp_path / "system.ssp"
    result = runner.invoke(main, ["export-ssp", "--reference", str(circle_csv), "--out", str(ssp),
                                  "--no-contour", "--set", "Plant.M.x=0.32"])
    assert result.exit_code == 0, result.output
    outs = {}
    for engine in ("master", "libcosim"):
        pytest.importorskip("libcosimpy") if engine == "libcosim" else None
        out = tmp_path / f"{engine}.csv"
        result = runner.invoke(main, ["run", "--ssp", str(ssp), "--engine", engine, "--order",
                                      "jacobi", "--out", str(out), "--quiet"])
        assert result.exit_code == 0, result.output
        outs[engine] = Results.read_csv(out)
        meta = json.loads(out.with_name(out.name + ".json").read_text())
        assert meta["engine"] == engine and meta["parameters"]["Plant"]["M.x"] == 0.32
        assert meta["parameters"]["Contour"]["enabled"] is False
    assert list(outs["master"].df.columns) == list(outs["libcosim"].df.columns)
    box = tmp_path / "ContouringLoop.fmu"
    result = runner.invoke(main, ["fmus", "container", "--reference", str(circle_csv),
                                  "--out", str(box)])
    assert result.exit_code == 0, result.output
    assert box.is_file()
    box3 = tmp_path / "ContouringLoop3.fmu"
    result = runner.invoke(main, ["fmus", "container", "--reference", str(circle_csv),
                                  "--out", str(box3), "--fmi-version", "3"])
    assert result.exit_code == 0, result.output
    assert "container FMU (FMI 3.0)" in result.output and box3.is_file()


@pytest.mark.parametrize("args, message", [
    (["run"], "exactly one of --reference and --ssp"),
    (["run", "--ssp", "x.ssp", "--no-contour"], "--no-contour cannot be combined with --ssp"),
    (["run", "--ssp", "x.ssp", "--engine", "libcosim", "--order", "gauss-seidel"], "Jacobi"),
    (["export-ssp", "--reference", "missing.csv", "--out", "x.ssp"], "does not exist"),
])
def test_user_mistakes_are_click_errors(args, message):
    result = CliRunner().invoke(main, args)
    assert result.exit_code != 0
    assert message in result.output
    assert "Traceback" not in result.output
