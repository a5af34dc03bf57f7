"""Picking a block for a role the same way everywhere: CLI, sweep file, Python (issue 17)."""

from __future__ import annotations

import json

import pytest
from click.testing import CliRunner

from components.catalogue import for_role
from components.roles import CONTOUR
from orchestration.cli import main
from orchestration.sweep import SweepError, parse_sweep
from orchestration.system import NO_BLOCK, PAPER_BLOCKS

BASE = {"sweep": {"name": "t", "backend": "direct"}, "base": [{"experiment": "circle"}]}


def _run(*args):
    return CliRunner().invoke(main, list(args))


@pytest.mark.parametrize("block", [*for_role(CONTOUR), NO_BLOCK])
def test_run_takes_the_contour_block_and_records_it(circle_reference_csv, tmp_path, block):
    ref = circle_reference_csv(0.02)
    out = tmp_path / "run.csv"
    result = _run("run", "--reference", str(ref), "--backend", "direct", "--quiet",
                  "--contour", block, "--out", str(out))
    assert result.exit_code == 0, result.output
    sidecar = json.loads((tmp_path / "run.csv.json").read_text())
    assert sidecar["blocks"][CONTOUR] == (None if block == NO_BLOCK else block)
    kinds = {name: p["kind"] for name, p in sidecar["parameters"].items()}
    assert (CONTOUR in kinds) == (block != NO_BLOCK)


def test_a_block_of_another_role_is_refused_by_the_cli(circle_reference_csv):
    result = _run("run", "--reference", str(circle_reference_csv(0.02)), "--backend", "direct",
                  "--contour", "XYStage")
    assert result.exit_code == 2 and "XYStage" in result.output  # not one of the choices


def test_no_contour_and_contour_none_contradict(circle_reference_csv):
    result = _run("run", "--reference", str(circle_reference_csv(0.02)), "--backend", "direct",
                  "--no-contour", "--contour", NO_BLOCK)
    assert result.exit_code == 2 and "--no-contour" in result.output


def test_contour_with_ssp_is_refused_as_every_system_option(tmp_path):
    ssp = tmp_path / "x.ssp"
    ssp.write_bytes(b"")
    result = _run("run", "--ssp", str(ssp), "--contour", NO_BLOCK)
    assert result.exit_code == 2 and "--contour" in result.output and "--ssp" in result.output


def test_a_sweep_axis_over_contour_blocks():
    blocks = list(for_role(CONTOUR))
    sweep = parse_sweep({**BASE, "sweep": {**BASE["sweep"], "contour": blocks}})
    contour_runs = [p for p in sweep.points if p.controller == "acceleration+contour"]
    assert sorted(p.contour for p in contour_runs) == sorted(blocks)
    # the acceleration-only run is one, whatever the blocks: the paper's block, switched off
    assert [p.contour for p in sweep.points if p.controller == "acceleration"] == [None]
    assert "contour" in sweep.columns
    plain = parse_sweep(BASE)
    assert "contour" not in plain.columns and {p.contour for p in plain.points} == {None}


def test_a_sweep_names_a_block_that_does_not_fit():
    with pytest.raises(SweepError, match=r"\[sweep\] contour: .*AccelerationDOB cannot fill"):
        parse_sweep({**BASE, "sweep": {**BASE["sweep"], "contour": "AccelerationDOB"}})
    with pytest.raises(SweepError, match="none"):
        parse_sweep({**BASE, "sweep": {**BASE["sweep"], "contour": NO_BLOCK}})


def test_the_sweep_default_keeps_the_paper_block():
    assert PAPER_BLOCKS[CONTOUR] in for_role(CONTOUR)


def test_a_sweep_varies_a_parameter_of_the_block_it_names():
    # Kd is the cross-coupled block's, not the paper's: checked against the named block
    block = "CrossCoupledContour"
    sweep = parse_sweep({**BASE, "sweep": {**BASE["sweep"], "contour": block},
                         "parameters": {"Contour.Kp": 1000.0},
                         "vary": {"kd": {"parameters": ["Contour.Kd"], "factors": [0.5, 2.0]}}})
    runs = [p for p in sweep.points if p.controller == "acceleration+contour"]
    from components.catalogue import default_parameters

    nominal_kd = default_parameters(block)["Kd"]
    assert sorted(p.parameters["Contour.Kd"] for p in runs) == [0.5 * nominal_kd, 2.0 * nominal_kd]
    assert all(p.parameters["Contour.Kp"] == 1000.0 for p in runs)
    # the acceleration-only run keeps the paper's block, without the named block's values
    (accel,) = [p for p in sweep.points if p.controller == "acceleration"]
    assert not any(k.startswith("Contour.") for k in accel.parameters)
    with pytest.raises(SweepError, match=r"Contour.k1.*CrossCoupledContour"):
        parse_sweep({**BASE, "sweep": {**BASE["sweep"], "contour": block},
                     "vary": {"Contour.k1": [1.0, 2.0]}})
