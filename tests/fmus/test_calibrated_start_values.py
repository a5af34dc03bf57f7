"""The built XYStage FMU starts as the calibrated stage of `contouring paper`."""

import pytest
from fmpy import read_model_description

from components.stage import CALIBRATED_FRICTION_SCALE, NOMINAL_FC, NOMINAL_FS

pytestmark = pytest.mark.integration


def test_xystage_start_values_are_the_calibrated_friction(fmu_dir):
    md = read_model_description(str(fmu_dir / "XYStage.fmu"))
    start = {v.name: v.start for v in md.modelVariables}
    for axis in ("x", "y"):
        assert float(start[f"Fc.{axis}"]) == pytest.approx(NOMINAL_FC * CALIBRATED_FRICTION_SCALE)
        assert float(start[f"Fs.{axis}"]) == pytest.approx(NOMINAL_FS * CALIBRATED_FRICTION_SCALE)
    outputs = {v.name: v.unit for v in md.modelVariables if v.causality == "output"}
    assert outputs["i_applied.x"] == "A" and outputs["i_applied.y"] == "A"
