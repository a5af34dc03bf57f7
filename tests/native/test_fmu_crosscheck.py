"""The native FMUs in the FMI Cross-Check layout pass fmpy's check of an exported FMU's
folder (file sizes, the model description, the options, inputs and reference CSVs)."""

from __future__ import annotations

import numpy as np
import pytest
from fmpy.cross_check.validate_vendor_repo import read_csv, validate_test_fmu

from fmus.native.crosscheck import write_cross_check

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("version", [2, 3])
def test_the_cross_check_layout_passes_fmpys_rules(version, native_dirs, tmp_path):
    names = ("XYStage", "TrajectoryReference")
    folders = write_cross_check(tmp_path, {n: native_dirs[version] / f"{n}.fmu" for n in names},
                                version, "0.1.0")
    platform = "linux64" if version == 2 else "x86_64-linux"
    assert [f.relative_to(tmp_path).as_posix() for f in folders] == [
        f"fmus/{version}.0/cs/{platform}/contouring-fmus/0.1.0/{n}" for n in names]
    for folder in folders:
        assert validate_test_fmu(str(folder)) == []
    stage = read_csv(str(folders[0] / "XYStage_ref.csv"))
    assert stage.dtype.names[:3] == ("time", "q.x", "q.y")
    np.testing.assert_allclose(np.diff(stage["time"]), 1e-4, rtol=1e-9)
    assert np.abs(stage["q_true.x"]).max() > 1e-6  # the inputs moved the stage
    assert (folders[0] / "XYStage_in.csv").is_file()
    assert not (folders[1] / "TrajectoryReference_in.csv").exists()
