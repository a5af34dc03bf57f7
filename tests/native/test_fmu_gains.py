"""Tuned start values in a native FMU (`fmus build --native --gains`): declared in the model
description in their exact text, compiled into the binary (the instance starts at them), the
origin in resources/, the token not the default FMU's; and the CLI's refusals."""

from __future__ import annotations

import zipfile

import pytest
from fmpy import read_model_description

from fmus.native.build import build_native_fmus
from orchestration.engines.fmu_check import fmu_problems
from orchestration.tuning.gains import SHIPPED_DIR

pytestmark = pytest.mark.integration

GAINS = {"k1": 120.44190101799776, "C11": 2757.3295258187673}


def test_a_tuned_native_fmu_starts_at_its_gains(tmp_path, native2_dir):
    built = build_native_fmus(tmp_path, names=["SlidingModeContour"],
                              start_values={"SlidingModeContour": GAINS},
                              origin={"gains": "SlidingModeContour.toml"})
    fmu = built["SlidingModeContour"]
    md = read_model_description(str(fmu))
    starts = {v.name: v.start for v in md.modelVariables}
    assert float(starts["k1"]) == GAINS["k1"] and float(starts["C11"]) == GAINS["C11"]
    assert fmu_problems(fmu) == []  # the instance holds what is declared: the gains
    with zipfile.ZipFile(fmu) as zf:
        assert b"SlidingModeContour.toml" in zf.read("resources/start_values.json")
        assert repr(GAINS["k1"]).encode() in zf.read("sources/model.c")
    default = read_model_description(str(native2_dir / "SlidingModeContour.fmu"))
    assert md.guid != default.guid


def test_the_cli_refuses_native_gains_without_out(refused):
    gains = SHIPPED_DIR / "SlidingModeContour.toml"
    refused(["fmus", "build", "--native", "--gains", gains], code=2, names=["--gains", "--out"])
