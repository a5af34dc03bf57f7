"""The G-code reader: one program per feature (tests/trajectory/gcode/), each checked
against its length, arc centres and feeds worked out by hand; the refusals by line."""

import math
from pathlib import Path

import numpy as np
import pytest

from trajectory.corners import CornerPolicy
from trajectory.gcode import DEFAULT_BLEND_TOLERANCE, DEFAULT_RAPID_FEED, GcodeError, read_gcode
from trajectory.path import Arc, Line

HERE = Path(__file__).parent / "gcode"
MM = 1e-3


def program(name, **kwargs):
    return read_gcode(HERE / name, **kwargs)


def test_lines_rapids_and_feeds():
    p = program("lines.ngc")
    # the first G0 positions the tool at (0, 0); then 10 + 5 mm at F600, a 10 mm rapid,
    # 5 mm at F300
    assert p.path.length == pytest.approx(30 * MM, rel=1e-15)
    assert p.feeds == pytest.approx((10 * MM, 10 * MM, DEFAULT_RAPID_FEED, 5 * MM), rel=1e-15)
    assert p.rapid == (False, False, True, False)
    assert p.lines == (4, 5, 6, 7)
    assert p.path.closed  # it ends at its start
    assert len(p.junctions) == 4  # three inside and the end back to the start


def test_skip_refuses_a_rapid_between_feed_moves():
    with pytest.raises(GcodeError, match=r"line 7: .*G0 of line 6 .*left out by rapids skip"):
        program("lines.ngc", rapids="skip")


def test_arcs_with_incremental_centres():
    p = program("arcs_ij.ngc")
    a, b = p.path.segments
    assert isinstance(a, Arc) and isinstance(b, Arc)
    assert a.center == pytest.approx((0.0, 0.0), abs=1e-18) and a.radius == pytest.approx(10 * MM)
    assert a.sweep == pytest.approx(math.pi / 2)  # G3: counter-clockwise quarter
    assert b.center == pytest.approx((0.0, 20 * MM)) and b.sweep == pytest.approx(-math.pi / 2)
    assert p.path.length == pytest.approx(2 * 5 * math.pi * MM, rel=1e-14)
    assert p.feeds == pytest.approx((20 * MM, 20 * MM))  # F1200 mm/min, modal
    end = p.path.evaluate(np.array([p.path.length]))[0][0]
    np.testing.assert_allclose(end, [-10 * MM, 20 * MM], atol=1e-15)
    assert not p.path.closed and len(p.junctions) == 1


def test_arc_with_absolute_centre():
    (a,) = program("arcs_absolute_centre.ngc").path.segments
    assert a.center == pytest.approx((0.0, 0.0), abs=1e-18) and a.sweep == pytest.approx(math.pi / 2)


def test_r_arcs_of_both_signs():
    short, line, long = program("arcs_r.ngc").path.segments
    r = 5 * math.sqrt(2) * MM
    assert short.center == pytest.approx((5 * MM, 5 * MM)) and short.radius == pytest.approx(r)
    assert short.sweep == pytest.approx(math.pi / 2)  # R > 0: the 90 degree arc
    assert long.center == pytest.approx((5 * MM, -5 * MM))
    assert long.sweep == pytest.approx(1.5 * math.pi)  # R < 0: the 270 degree arc
    assert isinstance(line, Line) and line.length == pytest.approx(10 * MM)


def test_full_circle_and_its_circle_metadata():
    from trajectory.exact import nominal_circle

    p = program("full_circle.ngc")
    (a,) = p.path.segments
    assert a.sweep == 2 * math.pi and a.radius == pytest.approx(5 * MM)
    assert p.path.length == pytest.approx(10 * math.pi * MM)
    assert p.path.closed and p.junctions == (CornerPolicy("stop"),)
    circle = nominal_circle(p.path)
    assert circle["radius_m"] == pytest.approx(5 * MM)
    np.testing.assert_allclose(circle["centre_m"], [0.0, 0.0], atol=1e-18)


def test_inch_units_and_their_feed():
    p = program("inch.ngc")
    first, second = p.path.segments
    assert first.length == pytest.approx(25.4 * MM)
    assert p.feeds[0] == pytest.approx(10 * 25.4 * MM / 60)  # F10 in/min
    assert p.feeds[1] == p.feeds[0]  # the feed read under G20 stays 4.23 mm/s after G21
    assert second.b == pytest.approx((25.4 * MM, 10 * MM))
    assert p.units == "in, mm"


def test_incremental_moves():
    p = program("incremental.ngc")
    a, b, c = p.path.segments
    assert a.a == pytest.approx((1 * MM, 1 * MM)) and a.b == pytest.approx((3 * MM, 1 * MM))
    assert b.b == pytest.approx((3 * MM, 4 * MM))
    assert c.b == (0.0, 0.0)
    assert p.path.length == pytest.approx((2 + 3 + 5) * MM)
    assert p.feeds == pytest.approx((1 * MM,) * 3)  # F60 mm/min


def test_corner_modes_and_feeds_per_segment():
    p = program("corners.ngc")
    assert p.feeds == pytest.approx((10 * MM, 20 * MM, 20 * MM, 20 * MM))
    assert p.junctions == (CornerPolicy("blend", 0.02 * MM), CornerPolicy("blend", DEFAULT_BLEND_TOLERANCE),
                           CornerPolicy("stop"), CornerPolicy("stop"))
    assert p.junctions[0].tolerance == pytest.approx(2e-5)


def test_dwell_is_a_stop_with_its_time():
    p = program("dwell.ngc")
    assert p.dwells == {0: 0.5}
    assert p.junctions == (CornerPolicy("stop"), CornerPolicy("blend", 1e-5))


def test_syntax_comments_line_numbers_percent_and_end():
    p = program("syntax.ngc")
    (a,) = p.path.segments
    assert a.b == pytest.approx((10 * MM, 0.0)) and p.feeds == pytest.approx((10 * MM,))
    assert p.lines == (5,) and p.where(0).startswith("line 5: N30 G01")
    assert len(p.sha256) == 64


@pytest.mark.parametrize("text, line, words", [
    ("G21\nG18 G1 X1 F60\n", 2, "G18 selects the XZ plane"),
    ("G21\nG0 X0 Y0\nG1 X1 A5 F60\n", 3, "unsupported word A5"),
    ("G21\nG41 G1 X1 F60\n", 2, "unsupported G41"),
    ("G21\nG0 X0 Y0\nG1 X1\n", 3, "before any F word"),
    ("G21 F60\nG0 X10 Y0\nG3 X0 Y10 I-10 J0.01\n", 3, "radii differ by 0.01"),
    ("G21 F60\nG0 X0 Y0\nG2 X10 Y0 R4\n", 3, "less than half the chord"),
    ("G21 F60\nG0 X0 Y0\nG2 X0 Y0 R4\n", 3, "full circle takes I, J"),
    ("G21 F60\nG0 X0 Y0\nG2 X5 Y0 I0 J0\n", 3, "zero radius"),
    ("G21 F60\nG0 X0 Y0\nG1 X5 (open comment\n", 3, "not closed"),
    ("G21 F60\nG0 G1 X5\n", 2, "two motion codes"),
    ("G21 F60\nG1 X5 G4\n", 2, "G4 needs P"),
    ("G21\nX5\n", 2, "without a motion mode"),
    ("G21 F60 G1\nX1 X2\n", 2, "X given twice"),
    ("G21\nG1 X0 Y0 F1e9\n", 2, "'F1E9' is a number in exponent notation"),
    ("G21 F60\nG2 X0 Y0 I-2.5E-3 J0\n", 2, "'I-2.5E-3' is a number in exponent notation"),
    ("G21 F60\nG1 X1 E5\n", 2, "unsupported word E5"),  # a word E, apart: not an exponent
])
def test_refusals_name_the_line_and_its_text(tmp_path, text, line, words):
    file = tmp_path / "bad.ngc"
    file.write_text(text)
    with pytest.raises(GcodeError) as info:
        read_gcode(file)
    message = str(info.value)
    assert "\n" not in message
    bad = text.splitlines()[line - 1]
    assert message.startswith(f"{file}: line {line}: {bad!r}:") and words in message


def test_z_is_ignored_and_a_z_move_is_a_stop(tmp_path):
    file = tmp_path / "z.ngc"
    file.write_text("G21 G64 P0.01 G0 X0 Y0 Z5\nG1 Z-1 F60\nG1 X5\nG1 Z2\nG1 Y5\nG1 X0\nM2\n")
    with pytest.warns(UserWarning, match="Z words ignored"):
        p = read_gcode(file)
    assert p.path.length == pytest.approx(15 * MM)
    assert p.junctions == (CornerPolicy("stop"), CornerPolicy("blend", 1e-5))


def test_skip_leaves_out_the_rapids_before_and_after_the_cut(tmp_path):
    file = tmp_path / "approach.nc"
    file.write_text("G21\nG0 X0 Y0\nG0 X5 Y5\nG1 X10 F600\nG0 X0 Y0\nM2\n")
    kept = read_gcode(file)
    assert kept.rapid == (True, False, True)
    assert kept.path.length == pytest.approx((math.hypot(5, 5) + 5 + math.hypot(10, 5)) * MM)
    (cut,) = read_gcode(file, rapids="skip").path.segments
    assert cut.a == pytest.approx((5 * MM, 5 * MM)) and cut.b == pytest.approx((10 * MM, 5 * MM))


@pytest.mark.parametrize("spec", ["circle-diamond-square", "square:side=8",
                                  "circle-diamond-square:side=30,diamond=20,radius=6",
                                  "diamond", "star", "circle:radius=3,direction=cw"])
def test_a_part_written_as_gcode_reads_back_to_the_same_path(tmp_path, spec):
    """The writer applies the path's rotation, centring and direction; read back, every
    point along the path is where it was to 1e-9 m."""
    from trajectory.gcode_write import gcode_text
    from trajectory.standard import standard_path

    path, direction = standard_path(spec)
    if direction == "cw":
        path = path.reversed()
    file = tmp_path / "part.ngc"
    file.write_text(gcode_text(path, 0.02, name=spec))
    back = read_gcode(file)
    assert back.feeds == pytest.approx((0.02,) * len(path.segments), rel=1e-6)
    assert len(back.path.segments) == len(path.segments)
    assert back.path.length == pytest.approx(path.length, abs=1e-9)
    s = np.linspace(0.0, path.length, 2001)
    np.testing.assert_allclose(back.path.evaluate(s)[0], path.evaluate(s)[0], atol=1e-9, rtol=0)


def test_laps_repeat_a_closed_program_and_refuse_an_open_one():
    from trajectory.errors import TrajectoryParameterError
    from trajectory.program import repeated

    p = program("dwell.ngc")  # open: (0,0) -> (10,0) -> (10,10) -> (0,10)
    with pytest.raises(TrajectoryParameterError, match="laps must be 1"):
        repeated(p, 2)
    square = program("corners.ngc")  # closed: 4 segments, 4 junctions (the last: end -> start)
    twice = repeated(square, 2)
    assert twice.path.length == pytest.approx(2 * square.path.length)
    assert twice.junctions == square.junctions * 2 and twice.feeds == square.feeds * 2
    circles = repeated(program("full_circle.ngc"), 3)
    assert len(circles.path.segments) == 3 and circles.path.length == pytest.approx(30 * math.pi * MM)


def test_a_long_bad_line_is_refused_without_backtracking(tmp_path):
    """200 words of 8 digits then a stray character: an ambiguous number pattern would try
    8^200 splits before giving up; this one reads it once."""
    file = tmp_path / "long.ngc"
    file.write_text("G21\n" + "X11111111 " * 200 + "!\n")
    with pytest.raises(GcodeError, match=r"line 2: .*cannot read '!'"):
        read_gcode(file)
