"""``contouring trajectory part.ngc`` end to end and ``contouring shapes --gcode``."""

import hashlib
import json

import numpy as np
import pytest
from click.testing import CliRunner

from orchestration.cli import main
from trajectory.table import ReferenceTable

PROGRAM = """%
(a 2 mm square at 10 mm/s, corners stopped, then a full circle)
G21 G90 G17 G61
G0 X0 Y0
G1 X2 F600
G1 Y2
G1 X0
G1 Y0
G3 X0 Y0 I1 J0
M2
%
"""


def invoke(*args):
    return CliRunner().invoke(main, list(map(str, args)))


def test_a_program_to_a_reference_whose_sidecar_records_it(tmp_path):
    part = tmp_path / "part.ngc"
    part.write_text(PROGRAM)
    out = tmp_path / "ref.csv"
    result = invoke("trajectory", part, "--out", out)
    assert result.exit_code == 0, result.output
    table = ReferenceTable.read_csv(out)
    meta = json.loads((tmp_path / "ref.csv.json").read_text())["program"]
    assert meta["file"] == str(part)
    assert meta["sha256"] == hashlib.sha256(part.read_bytes()).hexdigest()
    assert meta["corners"] == {"stop": 5, "blend": 0}  # 4 inside + the end back to the start
    q = table.data[["q_ref.x", "q_ref.y"]].to_numpy()
    v = np.hypot(table.data["v_ref.x"], table.data["v_ref.y"]).to_numpy()
    # the program's own coordinates (not centred), at rest at its ends, never above F600
    np.testing.assert_allclose(q[[0, -1]], [[0, 0], [0, 0]], atol=1e-15)
    assert v.max() <= 0.01 * (1 + 1e-12)
    assert table.path_length == pytest.approx((8 + 2 * np.pi) * 1e-3, rel=1e-9)
    assert "circle" not in table.metadata  # four lines and a circle are not a circle


def test_cli_refusals_name_the_line(tmp_path):
    part = tmp_path / "bad.nc"
    part.write_text("G21\nG0 X0 Y0\nG19 G1 Y1 F60\n")
    result = invoke("trajectory", part, "--out", tmp_path / "r.csv")
    assert result.exit_code == 1
    assert f"{part}: line 3: 'G19 G1 Y1 F60': G19 selects the YZ plane" in result.output
    assert not (tmp_path / "r.csv").exists() and "Traceback" not in result.output
    result = invoke("trajectory", part, "--size-mm", 5, "--out", tmp_path / "r.csv")
    assert result.exit_code == 2 and "--size-mm does not apply to a G-code program" in result.output
    drawing = tmp_path / "d.svg"
    drawing.write_text('<svg xmlns="http://www.w3.org/2000/svg"><path d="M0 0 L1 0 L1 1 Z"/></svg>')
    result = invoke("trajectory", drawing, "--rapids", "skip", "--out", tmp_path / "r.csv")
    assert result.exit_code == 2 and "--rapids applies to G-code programs only" in result.output


def test_shapes_writes_the_part_as_gcode_that_reads_back(tmp_path):
    from trajectory.gcode import read_gcode
    from trajectory.standard import standard_path

    out = tmp_path / "cds.ngc"
    result = invoke("shapes", "--gcode", "circle-diamond-square", "--feed-mm-s", 12,
                    "--blend-mm", 0.01, "--out", out)
    assert result.exit_code == 0, result.output
    text = out.read_text()
    assert "G64 P0.01" in text and "F720" in text and text.count("G3 ") == 1
    program = read_gcode(out)
    path, _ = standard_path("circle-diamond-square")
    s = np.linspace(0, path.length, 4001)
    np.testing.assert_allclose(program.path.evaluate(s)[0], path.evaluate(s)[0], atol=1e-9, rtol=0)
    assert {j.tolerance for j in program.junctions[:-1]} == {1e-5}
    result = invoke("shapes", "--gcode", "ellipse", "--out", tmp_path / "e.ngc")
    assert result.exit_code == 2 and "lines and circular arcs only" in result.output
    assert not (tmp_path / "e.ngc").exists()


def test_a_part_beyond_the_travel_gets_a_note(tmp_path):
    part = tmp_path / "far.ngc"
    part.write_text("G21 G0 X20 Y0\nG1 X21 F600\nM2\n")
    result = CliRunner().invoke(main, ["trajectory", str(part), "--out", str(tmp_path / "r.csv")])
    assert result.exit_code == 0, result.output
    assert "note: the program's x spans 20 .. 21 mm, beyond the stage's travel +/-12.5 mm" in \
        result.output


def test_a_planner_refusal_names_what_a_program_can_change(tmp_path):
    """--feed-mm-s and --size-mm do not apply to a program: a refusal of the planner names
    its F words and its size, and the flags that do apply (here 10 mm at F0.06, 1 um/s:
    the cruise alone is 1e4 s, 1e8 samples > 2e6)."""
    part = tmp_path / "slow.nc"
    part.write_text("G21\nG1 X0 Y0 F0.06\nG1 X10\n")
    result = invoke("trajectory", part, "--out", tmp_path / "r.csv")
    assert result.exit_code == 1 and "Traceback" not in result.output
    assert "and feed (F) 0.001 mm/s" in result.output
    assert "raise --axis-accel, --axis-jerk, feed (F) or --sample-time-s, or lower size or --laps" \
        in result.output
    assert "--feed-mm-s" not in result.output and "--size-mm" not in result.output
