"""The layout headers of the native core, generated from the catalogue (fmus/native/layout.py)."""

from __future__ import annotations

import dataclasses
import subprocess

import pytest

from components.catalogue import spec, variables
from components.dob import DOBAxisParams
from components.stage import AxisParams
from fmus.native.core import CFLAGS, compiler
from fmus.native.layout import STATES, header, held_outputs, layout, write_headers


def test_parameters_follow_the_model_description_order_with_their_kinds_and_ranges():
    lay = layout("XYStage")
    names = [p.name for p in lay.parameters]
    n_axis = len(dataclasses.fields(AxisParams))  # 17 per axis, x then y, then the shared
    assert names[:3] == ["M.x", "Kt.x", "i_max.x"]
    assert names[n_axis] == "M.y"
    assert names[2 * n_axis:] == ["velocity_mode", "velocity_cutoff", "n_substeps"]
    by = {p.name: p for p in lay.parameters}
    assert (by["M.x"].lo, by["M.x"].lo_open) == (0.0, True)  # positive: > 0
    assert (by["Fc.x"].lo, by["Fc.x"].lo_open) == (0.0, False)  # nonnegative: >= 0
    assert (by["friction.x"].kind, by["friction.x"].start, by["friction.x"].hi) == ("BOOLEAN", 1.0, 1.0)
    assert (by["n_substeps"].kind, by["n_substeps"].lo, by["n_substeps"].start) == ("INTEGER", 1.0, 4.0)
    assert by["velocity_mode"].choices == ("filtered", "ideal")
    assert (by["velocity_mode"].start, by["velocity_mode"].hi) == (0.0, 1.0)
    assert by["M.y"].start == 0.9  # the y axis's own default (Table 1)


def test_a_fixed_step_block_ends_with_its_sample_period_and_a_free_text_gets_no_slot():
    dob = layout("AccelerationDOB")
    n_axis = len(dataclasses.fields(DOBAxisParams))
    assert [p.name for p in dob.parameters][2 * n_axis:] == [
        "g", "feedback", "discretization", "dob", "sample_period"]
    assert dob.parameters[-1].start == 1e-4
    assert [p.name for p in dob.parameters] == [
        v.name for v in variables(spec("AccelerationDOB"))
        if v.causality == "parameter"]


def test_the_state_tables_hold_the_outputs_where_the_header_says():
    assert held_outputs(layout("SlidingModeContour")) == 3  # after has_frame, n.x, n.y
    assert held_outputs(layout("TaskFrameContour")) == 5    # and the two integrators
    assert held_outputs(layout("XYStage")) is None
    assert [n for n, _, _ in STATES["XYStage"]][:7] == ["q.x", "v.x", "a.x", "z.x", "q_meas.x",
                                                        "v_meas.x", "q.y"]
    text = header(layout("XYStage"))
    assert "#define XYStage_P_M_y 17\n" in text
    assert "#define XYStage_E_velocity_mode_ideal 1\n" in text
    assert "#define XYStage_X_v_meas_y 11\n" in text
    assert "#define SlidingModeContour_X_HELD_Y 3 " in header(layout("SlidingModeContour"))


@pytest.mark.skipif(compiler() is None, reason="no C compiler found")
def test_every_header_compiles_alone_with_the_core_flags(tmp_path):
    for path in write_headers(tmp_path):
        source = tmp_path / f"use_{path.stem}.c"
        source.write_text(f'#include "{path.name}"\nint main(void) {{ return 0; }}\n')
        done = subprocess.run([compiler(), *CFLAGS, "-c", str(source), "-o", str(source) + ".o"],
                              capture_output=True, text=True, check=False, cwd=tmp_path)
        assert done.returncode == 0, done.stderr
